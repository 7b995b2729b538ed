//! The server: accept loop, connection limit, graceful shutdown. It listens
//! on loopback TCP or on a Unix socket (mode 0600, in the 0700 state
//! directory) unless told otherwise: the intended way in from a workstation
//! is an ssh tunnel (`-L PORT:HOST:PORT` or `-L PORT:/path/to/socket`), and a
//! token alone is no reason to expose a shared front end's port to its whole
//! network.

use crate::frame_store::FrameStore;
use crate::ToCluster;
use protocol::{ErrorCode, ErrorMessage, Message};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncWrite};
use tokio::net::{TcpListener, UnixListener};
use tokio::sync::Semaphore;

#[derive(Clone, Debug)]
pub struct ServerConfig {
    /// Told to every viewer in its welcome.
    pub dataset: protocol::DatasetFacts,
    pub token: String,
    /// Connections beyond this are told so and closed.
    pub max_clients: usize,
    /// A connection that has not authenticated by then is closed.
    pub handshake_timeout: Duration,
}

/// What every connection task needs.
pub struct Shared {
    pub config: ServerConfig,
    pub store: Arc<FrameStore>,
    pub to_cluster: mpsc::Sender<ToCluster>,
    shutting_down: AtomicBool,
}

impl Shared {
    pub fn new(
        config: ServerConfig,
        store: Arc<FrameStore>,
        to_cluster: mpsc::Sender<ToCluster>,
    ) -> Self {
        Self {
            config,
            store,
            to_cluster,
            shutting_down: AtomicBool::new(false),
        }
    }

    pub fn shutting_down(&self) -> bool {
        self.shutting_down.load(Ordering::Relaxed)
    }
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

/// Serves until SIGINT or SIGTERM, then asks the cluster loop to stop the
/// render ranks and wakes every connection so that it closes.
pub async fn serve(listener: Listener, shared: Arc<Shared>) -> std::io::Result<()> {
    use tokio::signal::unix::{signal, SignalKind};
    let mut interrupt = signal(SignalKind::interrupt())?;
    let mut terminate = signal(SignalKind::terminate())?;
    let slots = Arc::new(Semaphore::new(shared.config.max_clients));
    loop {
        let (reader, mut writer, peer) = tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok(connection) => connection,
                // Out of file descriptors and the like: keep serving the others.
                Err(error) => {
                    tracing::warn!("accept failed: {error}");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
            _ = interrupt.recv() => break,
            _ = terminate.recv() => break,
        };
        let shared = shared.clone();
        let permit = slots.clone().try_acquire_owned();
        tokio::spawn(async move {
            let Ok(_permit) = permit else {
                let mut writer = protocol::connection::FrameWriter::new(&mut writer);
                let message = format!(
                    "the relay serves at most {} viewers at once",
                    shared.config.max_clients
                );
                let _ = writer
                    .send(&Message::Error(ErrorMessage {
                        code: ErrorCode::Unexpected,
                        message,
                    }))
                    .await;
                return;
            };
            crate::client::handle(reader, writer, shared, peer).await;
        });
    }
    tracing::info!("shutting down");
    shared.shutting_down.store(true, Ordering::Relaxed);
    let _ = shared.to_cluster.send(ToCluster::Shutdown);
    shared.store.close();
    Ok(())
}
