//! The viewer's end of a relay connection: handshake, then messages in and
//! view changes out, and the state of the frame being received.

use anyhow::{bail, Context, Result};
use protocol::assemble::FrameAssembler;
use protocol::connection::{FrameReader, FrameWriter};
use protocol::{FrameDone, Hello, Message, Progress, View, ViewChange, Welcome, PROTOCOL_VERSION};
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

/// The relay turned the connection down (wrong token, protocol version):
/// unlike a lost connection, retrying cannot help.
#[derive(Debug)]
pub struct Refused(pub String);

impl std::fmt::Display for Refused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "the relay refused the connection: {}", self.0)
    }
}

impl std::error::Error for Refused {}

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
        match reader.read_message().await? {
            Some(Message::Welcome(welcome)) => Ok(Connection {
                reader,
                writer,
                welcome,
            }),
            Some(Message::Error(error)) => Err(Refused(error.message).into()),
            Some(other) => bail!("the relay answered the hello with {other:?}"),
            None => bail!("the relay closed the connection during the handshake"),
        }
    };
    tokio::time::timeout(timeout, attempt)
        .await
        .with_context(|| format!("no answer from the relay at {address} within {timeout:?}"))?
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
#[derive(Default)]
pub struct Reception {
    pub frame: Option<FrameAssembler>,
    pub done: Option<FrameDone>,
    /// The newest progress report of the current frame.
    pub progress: Option<Progress>,
}

impl Reception {
    pub fn apply(&mut self, message: Message) -> Result<Update> {
        Ok(match message {
            Message::FrameStart(start) => {
                self.frame = Some(FrameAssembler::new(start));
                self.done = None;
                self.progress = None;
                Update::NewFrame
            }
            Message::Pixels(batch) => {
                let frame = self
                    .frame
                    .as_mut()
                    .context("pixels arrived before any frame start")?;
                frame.apply(&batch).map_err(anyhow::Error::msg)?;
                Update::Pixels
            }
            Message::FrameDone(done) => match &self.frame {
                Some(frame) if frame.epoch() == done.epoch => {
                    if !frame.is_complete() {
                        bail!(
                            "the relay says frame {} is done but {} of {} pixels arrived",
                            done.epoch,
                            frame.done,
                            frame.total()
                        );
                    }
                    self.done = Some(done.clone());
                    Update::Done(done)
                }
                _ => Update::Nothing,
            },
            Message::Error(error) => bail!("the relay reports: {}", error.message),
            Message::Progress(progress) => {
                if self
                    .frame
                    .as_ref()
                    .is_some_and(|f| f.epoch() == progress.epoch)
                {
                    self.progress = Some(progress);
                    Update::Progress
                } else {
                    Update::Nothing
                }
            }
            other => bail!("unexpected message from the relay: {other:?}"),
        })
    }
}
