//! One viewer connection: the handshake, then two halves in one task: a
//! reader that takes view changes, and a writer that streams the frame from
//! the shared store at whatever pace the viewer reads.

use crate::frame_store::ClientCursor;
use crate::handshakes::Ticket;
use crate::requests::ClientChanges;
use crate::server::Shared;
use protocol::connection::{FrameReader, FrameWriter};
use protocol::message::ViewChange;
use protocol::{ErrorCode, ErrorMessage, Message, ProtocolError, Welcome, PROTOCOL_VERSION};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncWrite};
use tokio::sync::Notify;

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

/// How long a refusal may take to write: a peer that does not read gets
/// its connection closed without one.
const REFUSAL_WRITE_LIMIT: Duration = Duration::from_secs(1);

/// Serves one connection, from its first byte to its close. `ticket` is its
/// place among the pending handshakes, given up once it has authenticated
/// (or been evicted by newer connections); only then does it take a
/// viewer slot.
pub async fn handle<R, W>(reader: R, writer: W, shared: Arc<Shared>, peer: String, ticket: Ticket)
where
    R: AsyncRead + Unpin,
    W: AsyncWrite + Unpin,
{
    if shared.config.panic_on_connect {
        panic!("injected fault: the relay's connection task for {peer} panics, as asked");
    }
    let mut reader = FrameReader::new(reader);
    let mut writer = FrameWriter::new(writer);
    let outcome = match authenticate(&mut reader, &shared, ticket).await {
        Err(refusal) => Err(refusal),
        Ok(()) => match shared.viewer_slots.clone().try_acquire_owned() {
            Err(_) => Err(Refusal(
                ErrorCode::Busy,
                format!(
                    "the relay serves at most {} viewers at once: try again later",
                    shared.config.max_clients
                ),
            )),
            Ok(_slot) => {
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
        },
    };
    if let Err(Refusal(code, message)) = outcome {
        // Bounded before it is logged or sent: it may quote the peer.
        let error = ErrorMessage::new(code, &message);
        tracing::warn!(%peer, ?code, "closing connection: {}", error.message);
        // Best effort: the peer may be gone already, or not reading.
        let refusal = Message::Error(error);
        let _ = tokio::time::timeout(REFUSAL_WRITE_LIMIT, writer.send(&refusal)).await;
    } else {
        tracing::info!(%peer, "viewer disconnected");
    }
}

/// The handshake, within its deadline, unless newer connections evict it.
async fn authenticate<R: AsyncRead + Unpin>(
    reader: &mut FrameReader<R>,
    shared: &Shared,
    mut ticket: Ticket,
) -> Result<(), Refusal> {
    let limit = shared.config.handshake_timeout;
    tokio::select! {
        result = tokio::time::timeout(limit, handshake(reader, shared)) => match result {
            Err(_) => Err(Refusal(
                ErrorCode::HandshakeTimeout,
                format!("no valid hello within {limit:?}"),
            )),
            Ok(result) => result,
        },
        _ = &mut ticket.evicted => Err(Refusal(
            ErrorCode::Busy,
            "too many connections are in their handshake and this was the oldest: try again".into(),
        )),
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
                format!("expected hello, got {}", other.kind_name()),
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

/// Reads the viewer's messages and hands its view changes on, in two
/// halves: one reads and checks each change and leaves it, the newest
/// replacing an older one, in the client's own slot (`ClientChanges`); the
/// other takes it from there, checks the frame's cost, resolves its order
/// (the slow part for a new size) and submits it. So a client that sends
/// many new sizes waits for one resolution at a time, its own newest, and
/// never queues the others behind its older ones. Ends on the first refusal,
/// or once the viewer has closed and its last change is submitted.
async fn read_requests<R: AsyncRead + Unpin>(
    reader: &mut FrameReader<R>,
    shared: &Shared,
) -> Result<(), Refusal> {
    let changes = ClientChanges::default();
    let (arrived, closed) = (Notify::new(), AtomicBool::new(false));
    let reading = async {
        let read = read_changes(reader, shared, &changes, &arrived).await;
        closed.store(true, Ordering::Release);
        arrived.notify_one();
        read
    };
    let submitting = async {
        loop {
            match changes.take() {
                Some(change) => submit(change, shared).await?,
                None if closed.load(Ordering::Acquire) => return Ok(()),
                None => arrived.notified().await,
            }
        }
    };
    tokio::try_join!(reading, submitting).map(|_| ())
}

fn refused(what: &str, why: String) -> Refusal {
    Refusal(ErrorCode::BadView, format!("{what} refused: {why}"))
}

/// The reading half of [`read_requests`].
async fn read_changes<R: AsyncRead + Unpin>(
    reader: &mut FrameReader<R>,
    shared: &Shared,
    changes: &ClientChanges,
    arrived: &Notify,
) -> Result<(), Refusal> {
    while let Some(message) = reader.read_message().await? {
        match message {
            Message::ViewChange(change) => {
                // Checked here, so that no rank ever sees a view or a
                // rendering it cannot do (a rank that fails ends the whole
                // job), nor a frame over the relay's budget.
                let view = &change.view;
                view.validate().map_err(|e| refused("view change", e))?;
                shared
                    .config
                    .budget
                    .check_size(view)
                    .map_err(|e| refused("view change", e))?;
                if let Some(rendering) = &change.rendering {
                    let dimensions = shared.config.dataset.dimensions as usize;
                    (rendering.validate_for(dimensions)).map_err(|e| refused("rendering", e))?;
                }
                changes.put(change);
                arrived.notify_one();
            }
            other => {
                return Err(Refusal(
                    ErrorCode::Unexpected,
                    format!("a viewer may not send {}", other.kind_name()),
                ))
            }
        }
    }
    Ok(())
}

/// The submitting half of [`read_requests`]: the frame's cost is checked
/// before its order is resolved (a frame over budget is refused at once),
/// and again as it is submitted, against the rendering it will then have.
async fn submit(change: ViewChange, shared: &Shared) -> Result<(), Refusal> {
    let budget = shared.config.budget;
    let rendering = match &change.rendering {
        Some(rendering) => rendering.clone(),
        None => shared.requests.newest_rendering(),
    };
    let view = change.view;
    budget
        .check(&view, &rendering)
        .map_err(|e| refused("frame", e))?;
    let slots = shared.resolve_slots(view.width, view.height).await;
    shared
        .requests
        .submit(view, change.rendering, slots, |view, rendering| {
            budget.check(view, rendering)
        })
        .map_err(|e| refused("frame", e))
}

/// Ends when the viewer stops reading (write error) or the relay shuts down.
async fn stream_frames<W: AsyncWrite + Unpin>(writer: &mut FrameWriter<W>, shared: &Shared) {
    let mut changes = shared.store.subscribe();
    let mut cursor = ClientCursor::default();
    let mut messages = Vec::new();
    loop {
        let more = cursor.collect(&shared.store.lock(), WRITE_BUDGET, &mut messages);
        for message in messages.drain(..) {
            // Our own messages, pixel batches split to fit: never too large.
            if writer.queue(&message).is_err() {
                return;
            }
        }
        if writer.flush().await.is_err() {
            return;
        }
        if !more && (changes.changed().await.is_err() || shared.shutting_down()) {
            return;
        }
    }
}
