//! The server: accept loop, connection limit, graceful shutdown. It listens
//! on loopback TCP or on a Unix socket (mode 0600, in the 0700 state
//! directory) unless told otherwise: the intended way in from a workstation
//! is an ssh tunnel (`-L PORT:HOST:PORT` or `-L PORT:/path/to/socket`), and a
//! token alone is no reason to expose a shared front end's port to its whole
//! network.

use crate::budget::FrameBudget;
use crate::frame_store::FrameStore;
use crate::handshakes::{HandshakeLimits, Handshakes};
use crate::requests::Requests;
use protocol::order::{Selector, Slots};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncWrite};
use tokio::net::{TcpListener, UnixListener};
use tokio::sync::Semaphore;

#[derive(Clone, Debug)]
pub struct ServerConfig {
    /// Told to every viewer in its welcome.
    pub dataset: protocol::DatasetFacts,
    pub token: String,
    /// Authenticated connections beyond this are told so and closed.
    pub max_clients: usize,
    /// Connections not yet authenticated: bounded apart from viewers.
    pub handshakes: HandshakeLimits,
    /// A connection that has not authenticated by then is closed.
    pub handshake_timeout: Duration,
    /// What one frame may cost.
    pub budget: FrameBudget,
    /// Fault injection for tests: a connection's task panics.
    pub panic_on_connect: bool,
}

/// What every connection task needs.
pub struct Shared {
    pub config: ServerConfig,
    pub store: Arc<FrameStore>,
    pub requests: Arc<Requests>,
    pub handshakes: Arc<Handshakes>,
    pub viewer_slots: Arc<Semaphore>,
    resolver: Resolver,
    shutting_down: AtomicBool,
}

impl Shared {
    pub fn new(config: ServerConfig, store: Arc<FrameStore>, requests: Arc<Requests>) -> Self {
        Self {
            handshakes: Handshakes::new(config.handshakes),
            viewer_slots: Arc::new(Semaphore::new(config.max_clients)),
            resolver: Resolver::new(),
            config,
            store,
            requests,
            shutting_down: AtomicBool::new(false),
        }
    }

    pub fn shutting_down(&self) -> bool {
        self.shutting_down.load(Ordering::Relaxed)
    }

    /// The assignment of a `width x height` frame (see [`Resolver`]).
    pub async fn resolve_slots(&self, width: u32, height: u32) -> Slots {
        let ranks = self.store.lock().slots.ranks;
        self.resolver.resolve(width, height, ranks).await
    }
}

/// Images up to this many pixels have their order resolved at once, beside
/// any other resolution: it takes them a fraction of a second (512² about
/// 0.3 s on one core), far less than a large size's (4096², 64 times more).
const RESOLVED_AT_ONCE_PIXELS: u64 = 512 * 512;

/// Resolves the default selector of new image sizes, on blocking threads:
/// never on the MPI thread, which must keep taking batches, and never on an
/// async worker. Resolving costs O(pixels) of time and memory, so sizes over
/// [`RESOLVED_AT_ONCE_PIXELS`] take turns, one at a time and in the order
/// they came (each client has at most one change waiting:
/// `requests::ClientChanges`), while small ones never queue behind them.
pub struct Resolver {
    large_turn: Semaphore,
}

impl Resolver {
    pub fn new() -> Self {
        Self {
            large_turn: Semaphore::new(1),
        }
    }

    pub async fn resolve(&self, width: u32, height: u32, ranks: u32) -> Slots {
        let large = width as u64 * height as u64 > RESOLVED_AT_ONCE_PIXELS;
        let _turn = match large {
            true => Some(self.large_turn.acquire().await.expect("never closed")),
            false => None,
        };
        let resolve = move || Slots::new(width, height, ranks, Selector::Best);
        tokio::task::spawn_blocking(resolve)
            .await
            .expect("resolving the order does not panic (panic = abort)")
    }
}

impl Default for Resolver {
    fn default() -> Self {
        Self::new()
    }
}

/// The address part of a peer (`IP:PORT` or `unix socket`): what the
/// per-peer handshake limit counts by.
fn peer_address(peer: &str) -> &str {
    peer.rsplit_once(':')
        .map_or(peer, |(address, _port)| address)
}

/// Where viewers connect.
pub enum Listener {
    Tcp(TcpListener),
    /// Removed from the file system when dropped.
    Unix {
        listener: UnixListener,
        path: PathBuf,
    },
}

type Reader = Box<dyn AsyncRead + Unpin + Send>;
type Writer = Box<dyn AsyncWrite + Unpin + Send>;

impl Listener {
    /// Binds a Unix socket at `path` that only this user may connect to.
    pub fn bind_unix(path: PathBuf) -> std::io::Result<Self> {
        use std::os::unix::fs::{FileTypeExt, PermissionsExt};
        // A socket left by a killed relay would make bind fail; anything
        // else at that path is not ours to delete.
        if std::fs::symlink_metadata(&path).is_ok_and(|m| m.file_type().is_socket()) {
            std::fs::remove_file(&path)?;
        }
        let listener = UnixListener::bind(&path)?;
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600))?;
        Ok(Listener::Unix { listener, path })
    }

    /// What a viewer passes to `--connect`: `HOST:PORT` or `unix:PATH`.
    pub fn endpoint(&self) -> std::io::Result<String> {
        Ok(match self {
            Listener::Tcp(listener) => listener.local_addr()?.to_string(),
            Listener::Unix { path, .. } => format!("unix:{}", path.display()),
        })
    }

    async fn accept(&self) -> std::io::Result<(Reader, Writer, String)> {
        match self {
            Listener::Tcp(listener) => {
                let (stream, peer) = listener.accept().await?;
                let _ = stream.set_nodelay(true);
                let (reader, writer) = stream.into_split();
                Ok((Box::new(reader), Box::new(writer), peer.to_string()))
            }
            Listener::Unix { listener, .. } => {
                let (stream, _) = listener.accept().await?;
                let (reader, writer) = stream.into_split();
                Ok((Box::new(reader), Box::new(writer), "unix socket".into()))
            }
        }
    }
}

impl Drop for Listener {
    fn drop(&mut self) {
        if let Listener::Unix { path, .. } = self {
            let _ = std::fs::remove_file(path);
        }
    }
}

/// Why the server stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// SIGINT or SIGTERM.
    Signal,
    /// `owner_gone` completed: whoever started the job is gone.
    OwnerGone,
}

/// Serves until SIGINT, SIGTERM or `owner_gone` completes, then asks the
/// cluster loop to stop the render ranks and wakes every connection so
/// that it closes.
pub async fn serve(
    listener: Listener,
    shared: Arc<Shared>,
    owner_gone: impl std::future::Future<Output = ()>,
) -> std::io::Result<Stop> {
    use tokio::signal::unix::{signal, SignalKind};
    let mut interrupt = signal(SignalKind::interrupt())?;
    let mut terminate = signal(SignalKind::terminate())?;
    let mut owner_gone = std::pin::pin!(owner_gone);
    let stop = loop {
        let (reader, writer, peer) = tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok(connection) => connection,
                // Out of file descriptors and the like: keep serving the others.
                Err(error) => {
                    tracing::warn!("accept failed: {error}");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
            _ = interrupt.recv() => break Stop::Signal,
            _ = terminate.recv() => break Stop::Signal,
            () = &mut owner_gone => break Stop::OwnerGone,
        };
        // Its place among the pending handshakes is taken here, at accept,
        // so that a flood evicts its own oldest connections.
        let ticket = shared.handshakes.enter(peer_address(&peer));
        let shared = shared.clone();
        tokio::spawn(crate::client::handle(reader, writer, shared, peer, ticket));
    };
    match stop {
        Stop::Signal => tracing::info!("shutting down"),
        Stop::OwnerGone => {
            tracing::info!("the job's owner is gone (standard input ended): shutting down")
        }
    }
    shared.shutting_down.store(true, Ordering::Relaxed);
    shared.requests.shutdown();
    shared.store.close();
    Ok(stop)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Instant;

    /// Two large new sizes resolving (one, the other waiting its turn): a
    /// small new size is resolved meanwhile, not after them.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_small_size_is_resolved_while_large_ones_take_their_turns() {
        let resolver = Arc::new(Resolver::new());
        let start = Instant::now();
        let large: Vec<_> = [1537, 1538]
            .into_iter()
            .map(|height| {
                let resolver = resolver.clone();
                tokio::spawn(async move { resolver.resolve(1536, height, 3).await })
            })
            .collect();
        tokio::time::sleep(Duration::from_millis(100)).await;
        let small = resolver.resolve(64, 63, 3).await;
        let small_done = start.elapsed();
        assert_eq!(small.pixels, 64 * 63);
        let mut large_done = Duration::ZERO;
        for resolution in large {
            assert_eq!(resolution.await.unwrap().ranks, 3);
            large_done = start.elapsed();
        }
        assert!(
            small_done * 4 < large_done,
            "the small size took {small_done:?}, the two large ones {large_done:?}"
        );
    }
}
