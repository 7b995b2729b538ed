//! Frames on an async byte stream, in the manner of mini-redis's
//! `Connection`: a read buffer that grows only up to one frame, and a writer
//! that encodes into a reused buffer. Reading and writing are separate types
//! so that a server can read a client's requests while another task streams
//! pixels to it.

use crate::frame::{encode_frame, parse_frame, ProtocolError, MAGIC, MAX_FRAME_LEN};
use crate::message::Message;
use bytes::{Buf, BytesMut};
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};

pub struct FrameReader<R> {
    stream: R,
    buffer: BytesMut,
    bytes_read: u64,
}

impl<R: AsyncRead + Unpin> FrameReader<R> {
    pub fn new(stream: R) -> Self {
        Self {
            stream,
            buffer: BytesMut::with_capacity(8 * 1024),
            bytes_read: 0,
        }
    }

    /// Bytes taken off the stream so far (for wire-cost figures).
    pub fn bytes_read(&self) -> u64 {
        self.bytes_read
    }

    /// Bytes of the messages returned so far (what was read, less what is
    /// still buffered): where in the stream the last message ended.
    pub fn bytes_consumed(&self) -> u64 {
        self.bytes_read - self.buffer.len() as u64
    }

    async fn fill(&mut self) -> std::io::Result<usize> {
        let read = self.stream.read_buf(&mut self.buffer).await?;
        self.bytes_read += read as u64;
        Ok(read)
    }

    /// What was read but not yet taken as a message: after an error, the
    /// bytes that could not be one (to tell what the peer is instead).
    pub fn unparsed(&self) -> &[u8] {
        &self.buffer
    }

    /// Reads and checks the client's opening magic.
    pub async fn read_magic(&mut self) -> Result<(), ProtocolError> {
        while self.buffer.len() < MAGIC.len() {
            if self.fill().await? == 0 {
                return Err(ProtocolError::Truncated);
            }
            if !MAGIC.starts_with(&self.buffer[..self.buffer.len().min(MAGIC.len())]) {
                return Err(ProtocolError::BadMagic);
            }
        }
        self.buffer.advance(MAGIC.len());
        Ok(())
    }

    /// The next message, or `None` when the peer closed between frames.
    pub async fn read_message(&mut self) -> Result<Option<Message>, ProtocolError> {
        loop {
            if let Some((message, used)) = parse_frame(&self.buffer)? {
                self.buffer.advance(used);
                return Ok(Some(message));
            }
            // parse_frame has checked the length prefix, so the buffer never
            // grows past one maximal frame.
            self.buffer.reserve((4 + MAX_FRAME_LEN).min(64 * 1024));
            if self.fill().await? == 0 {
                return match self.buffer.is_empty() {
                    true => Ok(None),
                    false => Err(ProtocolError::Truncated),
                };
            }
        }
    }
}

pub struct FrameWriter<W> {
    stream: W,
    buffer: BytesMut,
}

impl<W: AsyncWrite + Unpin> FrameWriter<W> {
    pub fn new(stream: W) -> Self {
        Self {
            stream,
            buffer: BytesMut::with_capacity(64 * 1024),
        }
    }

    pub async fn write_magic(&mut self) -> std::io::Result<()> {
        self.stream.write_all(MAGIC).await
    }

    /// Queues a message; nothing is sent before [`FrameWriter::flush`].
    /// A message too large for one frame is refused and nothing is queued.
    pub fn queue(&mut self, message: &Message) -> Result<(), ProtocolError> {
        encode_frame(message, &mut self.buffer)
    }

    pub fn queued_bytes(&self) -> usize {
        self.buffer.len()
    }

    pub async fn flush(&mut self) -> std::io::Result<()> {
        self.stream.write_all(&self.buffer).await?;
        self.buffer.clear();
        self.stream.flush().await
    }

    pub async fn send(&mut self, message: &Message) -> Result<(), ProtocolError> {
        self.queue(message)?;
        Ok(self.flush().await?)
    }
}
