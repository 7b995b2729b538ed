//! The TCP server: accept loop, connection limit, graceful shutdown. It
//! binds loopback unless told otherwise: the intended way in from a
//! workstation is an ssh tunnel, and a token alone is no reason to expose a
//! shared front end's port to its whole network.

use crate::frame_store::FrameStore;
use crate::ToCluster;
use protocol::{ErrorCode, ErrorMessage, Message};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;
use tokio::net::TcpListener;
use tokio::sync::Semaphore;

#[derive(Clone, Debug)]
pub struct ServerConfig {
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

/// Serves until SIGINT or SIGTERM, then asks the cluster loop to stop the
/// render ranks and wakes every connection so that it closes.
pub async fn serve(listener: TcpListener, shared: Arc<Shared>) -> std::io::Result<()> {
    use tokio::signal::unix::{signal, SignalKind};
    let mut interrupt = signal(SignalKind::interrupt())?;
    let mut terminate = signal(SignalKind::terminate())?;
    let slots = Arc::new(Semaphore::new(shared.config.max_clients));
    loop {
        let (stream, peer) = tokio::select! {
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
        let _ = stream.set_nodelay(true);
        let shared = shared.clone();
        let permit = slots.clone().try_acquire_owned();
        tokio::spawn(async move {
            let (reader, mut writer) = stream.into_split();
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
            crate::client::handle(reader, writer, shared, peer.to_string()).await;
        });
    }
    tracing::info!("shutting down");
    shared.shutting_down.store(true, Ordering::Relaxed);
    let _ = shared.to_cluster.send(ToCluster::Shutdown);
    shared.store.close();
    Ok(())
}
