//! The viewer's end of a relay connection: handshake, then messages in and
//! view changes out, and the state of the frame being received.

use anyhow::{bail, Context, Result};
use protocol::assemble::FrameAssembler;
use protocol::connection::{FrameReader, FrameWriter};
use protocol::relay_checks;
use protocol::{
    ErrorCode, ErrorMessage, FrameDone, Hello, Message, Progress, ProtocolError, View, ViewChange,
    Welcome, PROTOCOL_VERSION,
};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncWrite};
use tokio::net::{TcpStream, UnixStream};

type Reader = Box<dyn AsyncRead + Unpin + Send>;
type Writer = Box<dyn AsyncWrite + Unpin + Send>;

pub struct Connection {
    pub reader: FrameReader<Reader>,
    pub writer: FrameWriter<Writer>,
    pub welcome: Welcome,
}

/// The relay turned the connection down, saying why.
#[derive(Debug)]
pub struct Refused(pub ErrorMessage);

impl Refused {
    /// Whether a later try may get through: the relay was full (of viewers,
    /// or of connections in their handshake) or our hello came too late.
    /// A wrong token or protocol version stays wrong.
    pub fn may_pass_later(&self) -> bool {
        matches!(self.0.code, ErrorCode::Busy | ErrorCode::HandshakeTimeout)
    }
}

impl Refused {
    /// What the user can do about a refusal no retry gets past.
    pub fn advice(&self) -> &'static str {
        match self.0.code {
            ErrorCode::BadToken => "check the token: the relay writes it to the `token` file of its state directory (pass it with --token-file); not retrying",
            ErrorCode::VersionMismatch => "update the viewer or the relay so that both are the same release; not retrying",
            _ => "not retrying",
        }
    }
}

impl std::fmt::Display for Refused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "the relay refused the connection: {}", self.0.message)
    }
}

impl std::error::Error for Refused {}

/// The relay sent a message that cannot be right (a field out of range, or
/// inconsistent with the frame): the connection is closed, and, as with a
/// refusal, retrying cannot help.
#[derive(Debug)]
pub struct BadMessage(pub String);

impl std::fmt::Display for BadMessage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "the relay sent a bad message: {}", self.0)
    }
}

impl std::error::Error for BadMessage {}

fn bad(problem: String) -> anyhow::Error {
    BadMessage(problem).into()
}

/// Opens `HOST:PORT`, or the Unix socket of `unix:PATH`.
async fn open(address: &str) -> Result<(Reader, Writer)> {
    if let Some(path) = address.strip_prefix("unix:") {
        let stream = UnixStream::connect(path)
            .await
            .with_context(|| format!("cannot reach the relay's socket {path}"))?;
        let (reader, writer) = stream.into_split();
        return Ok((Box::new(reader), Box::new(writer)));
    }
    let stream = TcpStream::connect(address)
        .await
        .with_context(|| format!("cannot reach the relay at {address}"))?;
    stream.set_nodelay(true)?;
    let (reader, writer) = stream.into_split();
    Ok((Box::new(reader), Box::new(writer)))
}

/// Connects to `address` (`host:port` or `unix:path`) and authenticates
/// with `token`, within `timeout`. A refusal by the relay comes back as an
/// error quoting it.
pub async fn connect(address: &str, token: &str, timeout: Duration) -> Result<Connection> {
    let attempt = async {
        let (reader, writer) = open(address).await?;
        let (mut reader, mut writer) = (FrameReader::new(reader), FrameWriter::new(writer));
        writer.write_magic().await?;
        let hello = Hello {
            protocol_version: PROTOCOL_VERSION,
            token: token.to_string(),
            client: format!("sparsecast-viewer {}", env!("CARGO_PKG_VERSION")),
        };
        writer.send(&Message::Hello(hello)).await?;
        let answer = reader.read_message().await;
        // Another kind of server (an sshd behind a wrong port, a web server)
        // answers with its own greeting, or closes on ours.
        if let Some(other) = foreign_server(reader.unparsed()) {
            return Err(bad(format!(
                "{address} is {other}, not a sparsecast relay: connect to the relay's address (its `endpoint` file), or to a port forwarded to it"
            )));
        }
        let answer = match answer {
            // A cut connection may be worth another try; garbage is not.
            Err(error @ (ProtocolError::Io(_) | ProtocolError::Truncated)) => {
                return Err(error.into())
            }
            Err(error) => return Err(bad(format!("the answer to the hello: {error}"))),
            Ok(answer) => answer,
        };
        match answer {
            Some(Message::Welcome(mut welcome)) => {
                relay_checks::check_welcome(&welcome).map_err(bad)?;
                clean_welcome(&mut welcome);
                Ok(Connection {
                    reader,
                    writer,
                    welcome,
                })
            }
            Some(Message::Error(error)) => Err(Refused(ErrorMessage {
                message: crate::relay_text(&error.message),
                ..error
            })
            .into()),
            Some(other) => Err(bad(format!(
                "the answer to the hello is {}, not a welcome",
                other.kind_name()
            ))),
            None => bail!("the relay closed the connection during the handshake"),
        }
    };
    tokio::time::timeout(timeout, attempt).await.with_context(|| {
        format!("no answer from {address} within {timeout:?}: a sparsecast relay answers at once; is this the relay's address, or another kind of server waiting for its own protocol?")
    })?
}

/// The welcome's texts, which the viewer prints and shows, as
/// [`crate::relay_text`] makes them: bounded, no control characters.
fn clean_welcome(welcome: &mut Welcome) {
    welcome.relay_version = crate::relay_text(&welcome.relay_version);
    if let Some(facts) = &mut welcome.dataset {
        for text in [&mut facts.description, &mut facts.basis, &mut facts.storage] {
            *text = crate::relay_text(text);
        }
    }
}

/// What the first bytes of an answer say the server is, if it is a kind
/// we know and not a relay (whose frames start with a little-endian
/// length, never with text like these).
pub fn foreign_server(answer: &[u8]) -> Option<String> {
    let line = answer.split(|&b| b == b'\n').next().unwrap_or_default();
    let line = String::from_utf8_lossy(&line[..line.len().min(80)]);
    let line = line.trim_end();
    if answer.starts_with(b"SSH-") {
        Some(format!("an SSH server (it says {line:?})"))
    } else if answer.starts_with(b"HTTP/") {
        Some(format!("an HTTP server (it says {line:?})"))
    } else if answer.starts_with(b"<") {
        Some("a web server (it sent HTML)".into())
    } else if answer.starts_with(b"220 ")
        || answer.starts_with(b"+OK")
        || answer.starts_with(b"* OK")
    {
        Some(format!("a mail server (it says {line:?})"))
    } else {
        None
    }
}

impl Connection {
    /// Asks for `view`, rendered as now.
    pub async fn send_view(&mut self, view: View) -> Result<()> {
        self.send_change(ViewChange {
            view,
            rendering: None,
        })
        .await
    }

    pub async fn send_change(&mut self, change: ViewChange) -> Result<()> {
        self.writer.send(&Message::ViewChange(change)).await?;
        Ok(())
    }
}

/// What a message changed, for the front ends to react to.
#[derive(Debug, PartialEq)]
pub enum Update {
    NewFrame,
    Pixels,
    Done(FrameDone),
    /// A progress report of the current frame (in `Reception::progress`).
    Progress,
    Nothing,
}

/// The frame being received. Pixels of any other epoch than the newest
/// frame start are dropped by the assembler: a stale pixel is never shown.
///
/// Nothing the relay sends is trusted: every message is checked (see
/// [`protocol::relay_checks`]) before anything is allocated or indexed by
/// it, and a bad one is an error naming the message and the field (a
/// [`BadMessage`]), after which the connection must be closed.
pub struct Reception {
    pub frame: Option<FrameAssembler>,
    pub done: Option<FrameDone>,
    /// The newest progress report of the current frame.
    pub progress: Option<Progress>,
    /// The welcome's rank count, once known: every frame start must agree.
    render_ranks: Option<u32>,
    /// The epoch of the newest frame start on this connection (`None`
    /// before the first): epochs only grow, and every other message of a
    /// frame follows its start.
    newest_epoch: Option<u64>,
    /// The largest frame start taken, in pixels (`--max-pixels`): a larger
    /// one is refused by name before anything is allocated for it.
    max_pixels: u64,
}

impl Default for Reception {
    fn default() -> Self {
        Self {
            frame: None,
            done: None,
            progress: None,
            render_ranks: None,
            newest_epoch: None,
            max_pixels: crate::viewport::MAX_PIXELS,
        }
    }
}

impl Reception {
    /// A reception for the connection that `welcome` opened.
    pub fn new(welcome: &Welcome) -> Self {
        let mut reception = Self::default();
        reception.connected(welcome.render_ranks);
        reception
    }

    /// The most pixels a frame start may ask for.
    pub fn max_pixels(&self) -> u64 {
        self.max_pixels
    }

    /// Refuses frame starts of more than `max_pixels` pixels from now on
    /// (the default: [`crate::viewport::MAX_PIXELS`], the relay's own
    /// default budget).
    pub fn with_max_pixels(mut self, max_pixels: u64) -> Self {
        self.max_pixels = max_pixels;
        self
    }

    /// A new connection, of a relay with `render_ranks` render ranks (as
    /// its checked welcome says): the frame shown stays until the
    /// connection's first frame start replaces it, which may have any epoch
    /// (the relay may have restarted).
    pub fn connected(&mut self, render_ranks: u32) {
        self.render_ranks = Some(render_ranks);
        self.newest_epoch = None;
    }

    /// The current frame, if a frame start arrived on this connection;
    /// `message` names what came without one.
    fn current(&mut self, message: &str) -> Result<&mut FrameAssembler> {
        match (self.newest_epoch, self.frame.as_mut()) {
            (Some(_), Some(frame)) => Ok(frame),
            _ => Err(bad(format!("{message} arrived before any frame start"))),
        }
    }

    pub fn apply(&mut self, message: Message) -> Result<Update> {
        Ok(match message {
            Message::FrameStart(start) => {
                relay_checks::check_frame_start(&start).map_err(bad)?;
                let pixels = start.view.pixels();
                if pixels > self.max_pixels {
                    return Err(bad(format!(
                        "frame start: image size {}x{} is {pixels} pixels, over this viewer's limit of {} (--max-pixels)",
                        start.view.width, start.view.height, self.max_pixels
                    )));
                }
                if let Some(ranks) = self.render_ranks {
                    if start.render_ranks != ranks {
                        return Err(bad(format!(
                            "frame start: render_ranks {} but the welcome said {ranks}",
                            start.render_ranks
                        )));
                    }
                }
                if let Some(newest) = self.newest_epoch {
                    if start.epoch <= newest {
                        return Err(bad(format!(
                            "frame start: epoch {} after epoch {newest}, but epochs only grow",
                            start.epoch
                        )));
                    }
                }
                let epoch = start.epoch;
                self.frame = Some(FrameAssembler::try_new(start).map_err(bad)?);
                self.newest_epoch = Some(epoch);
                self.done = None;
                self.progress = None;
                Update::NewFrame
            }
            Message::Pixels(batch) => {
                self.current("pixels")?.apply(&batch).map_err(bad)?;
                Update::Pixels
            }
            Message::FrameDone(done) => {
                let frame = self.current("frame done")?;
                if !relay_checks::check_epoch("frame done", done.epoch, frame.epoch())
                    .map_err(bad)?
                {
                    return Ok(Update::Nothing);
                }
                relay_checks::check_frame_done(&done, frame.total()).map_err(bad)?;
                if !frame.is_complete() {
                    return Err(bad(format!(
                        "frame done: frame {} is done, the relay says, but {} of {} pixels arrived",
                        done.epoch,
                        frame.done,
                        frame.total()
                    )));
                }
                self.done = Some(done.clone());
                Update::Done(done)
            }
            Message::Error(error) => {
                bail!("the relay reports: {}", crate::relay_text(&error.message))
            }
            Message::Progress(progress) => {
                let frame = self.current("progress")?;
                if !relay_checks::check_epoch("progress", progress.epoch, frame.epoch())
                    .map_err(bad)?
                {
                    return Ok(Update::Nothing);
                }
                relay_checks::check_progress(&progress, frame.slots()).map_err(bad)?;
                self.progress = Some(progress);
                Update::Progress
            }
            other => return Err(bad(format!("unexpected {}", other.kind_name()))),
        })
    }
}

#[cfg(test)]
pub(crate) mod tests;
