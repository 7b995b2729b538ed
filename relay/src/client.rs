//! One viewer connection: the handshake, then two halves in one task: a
//! reader that takes view changes, and a writer that streams the frame from
//! the shared store at whatever pace the viewer reads.

use crate::frame_store::ClientCursor;
use crate::server::Shared;
use crate::ToCluster;
use protocol::connection::{FrameReader, FrameWriter};
use protocol::{ErrorCode, ErrorMessage, Message, ProtocolError, Welcome, PROTOCOL_VERSION};
use std::sync::Arc;
use tokio::io::{AsyncRead, AsyncWrite};

/// Most pixel bytes queued for one viewer before its socket accepts them:
/// a slow viewer costs the relay this much, not a frame per viewer.
const WRITE_BUDGET: usize = 256 * 1024;

/// Why a connection ended badly; sent to the peer when possible.
struct Refusal(ErrorCode, String);

impl From<ProtocolError> for Refusal {
    fn from(error: ProtocolError) -> Self {
        let code = match error {
            ProtocolError::BadMagic => ErrorCode::BadMagic,
            _ => ErrorCode::Malformed,
        };
        Refusal(code, error.to_string())
    }
}

pub async fn handle<R, W>(reader: R, writer: W, shared: Arc<Shared>, peer: String)
where
    R: AsyncRead + Unpin,
    W: AsyncWrite + Unpin,
{
    let mut reader = FrameReader::new(reader);
    let mut writer = FrameWriter::new(writer);
    let handshake = tokio::time::timeout(
        shared.config.handshake_timeout,
        handshake(&mut reader, &shared),
    );
    let outcome = match handshake.await {
        Err(_) => Err(Refusal(
            ErrorCode::HandshakeTimeout,
            format!(
                "no valid hello within {:?}",
                shared.config.handshake_timeout
            ),
        )),
        Ok(Err(refusal)) => Err(refusal),
        Ok(Ok(())) => {
            tracing::info!(%peer, "viewer connected");
            let welcome = Message::Welcome(Welcome {
                protocol_version: PROTOCOL_VERSION,
                relay_version: env!("CARGO_PKG_VERSION").into(),
                render_ranks: shared.store.lock().slots.ranks,
                dataset: Some(shared.config.dataset.clone()),
            });
            match writer.send(&welcome).await {
                Ok(()) => serve(&mut reader, &mut writer, &shared).await,
                Err(_) => Ok(()),
            }
        }
    };
    if let Err(Refusal(code, message)) = outcome {
        tracing::warn!(%peer, ?code, "closing connection: {message}");
        // Best effort: the peer may be gone already.
        let _ = writer
            .send(&Message::Error(ErrorMessage { code, message }))
            .await;
    } else {
        tracing::info!(%peer, "viewer disconnected");
    }
}

async fn handshake<R: AsyncRead + Unpin>(
    reader: &mut FrameReader<R>,
    shared: &Shared,
) -> Result<(), Refusal> {
    reader.read_magic().await?;
    let hello = match reader.read_message().await? {
        Some(Message::Hello(hello)) => hello,
        Some(other) => {
            return Err(Refusal(
                ErrorCode::Unexpected,
                format!("expected hello, got {}", kind_name(&other)),
            ))
        }
        None => return Err(Refusal(ErrorCode::Malformed, "closed before hello".into())),
    };
    if hello.protocol_version != PROTOCOL_VERSION {
        return Err(Refusal(
            ErrorCode::VersionMismatch,
            format!(
                "client speaks protocol version {} but this relay (sparsecast {}) speaks version {}: update the {}",
                hello.protocol_version,
                env!("CARGO_PKG_VERSION"),
                PROTOCOL_VERSION,
                if hello.protocol_version < PROTOCOL_VERSION { "viewer" } else { "relay" }
            ),
        ));
    }
    if !crate::auth::token_matches(&shared.config.token, &hello.token) {
        return Err(Refusal(ErrorCode::BadToken, "wrong token".into()));
    }
    Ok(())
}

fn kind_name(message: &Message) -> &'static str {
    match message {
        Message::Hello(_) => "hello",
        Message::Welcome(_) => "welcome",
        Message::ViewChange(_) => "view change",
        Message::FrameStart(_) => "frame start",
        Message::Pixels(_) => "pixels",
        Message::Progress(_) => "progress",
        Message::FrameDone(_) => "frame done",
        Message::Error(_) => "error",
    }
}

async fn serve<R, W>(
    reader: &mut FrameReader<R>,
    writer: &mut FrameWriter<W>,
    shared: &Shared,
) -> Result<(), Refusal>
where
    R: AsyncRead + Unpin,
    W: AsyncWrite + Unpin,
{
    tokio::select! {
        result = read_requests(reader, shared) => result,
        _ = stream_frames(writer, shared) => Ok(()),
    }
}

async fn read_requests<R: AsyncRead + Unpin>(
    reader: &mut FrameReader<R>,
    shared: &Shared,
) -> Result<(), Refusal> {
    while let Some(message) = reader.read_message().await? {
        match message {
            Message::ViewChange(change) => {
                change.view.validate().map_err(|e| {
                    Refusal(ErrorCode::BadView, format!("view change refused: {e}"))
                })?;
                // Checked here, so that no rank ever sees a rendering it
                // cannot do (a rank that fails ends the whole job).
                if let Some(rendering) = &change.rendering {
                    rendering.validate().map_err(|e| {
                        Refusal(ErrorCode::BadView, format!("rendering refused: {e}"))
                    })?;
                }
                // The cluster loop only stops taking requests at shutdown.
                let _ = shared.to_cluster.send(ToCluster::ViewChange {
                    view: change.view,
                    rendering: change.rendering,
                });
            }
            other => {
                return Err(Refusal(
                    ErrorCode::Unexpected,
                    format!("a viewer may not send {}", kind_name(&other)),
                ))
            }
        }
    }
    Ok(())
}

/// Ends when the viewer stops reading (write error) or the relay shuts down.
async fn stream_frames<W: AsyncWrite + Unpin>(writer: &mut FrameWriter<W>, shared: &Shared) {
    let mut changes = shared.store.subscribe();
    let mut cursor = ClientCursor::default();
    let mut messages = Vec::new();
    loop {
        let more = cursor.collect(&shared.store.lock(), WRITE_BUDGET, &mut messages);
        for message in messages.drain(..) {
            writer.queue(&message);
        }
        if writer.flush().await.is_err() {
            return;
        }
        if !more && (changes.changed().await.is_err() || shared.shutting_down()) {
            return;
        }
    }
}
