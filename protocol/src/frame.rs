//! Byte encoding of [`Message`]s. A frame is a big-endian `u32` body length,
//! then the body: one kind byte and the payload. Lengths above
//! [`MAX_FRAME_LEN`] are refused before anything is allocated, so a hostile
//! peer cannot make us reserve memory. A client's stream opens with [`MAGIC`]
//! so that a stray program (a browser, a port scanner) gets a clear answer.

use crate::message::*;
use bytes::{BufMut, BytesMut};
use thiserror::Error;

/// The 8 bytes a client sends before its first frame.
pub const MAGIC: &[u8; 8] = b"SPRSCAST";

/// Largest frame body: 1 MiB, a pixel batch of 262139 RGBA8 pixels.
pub const MAX_FRAME_LEN: usize = 1 << 20;

/// Pixel batch payload header: epoch u64, rank u32, first slot u32, count u32.
const PIXEL_HEADER_LEN: usize = 20;

/// Largest RGBA8 pixel count one batch can carry within [`MAX_FRAME_LEN`].
pub const MAX_BATCH_PIXELS: usize = max_batch_pixels(PixelFormat::Rgba8);

/// Largest pixel count of `format` one batch can carry.
pub const fn max_batch_pixels(format: PixelFormat) -> usize {
    (MAX_FRAME_LEN - 1 - PIXEL_HEADER_LEN) / format.bytes_per_pixel()
}

mod kind {
    pub const HELLO: u8 = 1;
    pub const WELCOME: u8 = 2;
    pub const VIEW_CHANGE: u8 = 3;
    pub const FRAME_START: u8 = 4;
    pub const PIXELS: u8 = 5;
    pub const PROGRESS: u8 = 6;
    pub const FRAME_DONE: u8 = 7;
    pub const ERROR: u8 = 8;
    pub const PIXELS_FLOAT: u8 = 9;
    pub const PIXELS_VALUE: u8 = 10;
}

#[derive(Debug, Error)]
pub enum ProtocolError {
    #[error("not a sparsecast peer: the stream does not start with the magic bytes {MAGIC:?}")]
    BadMagic,
    #[error("frame of {len} bytes exceeds the limit of {max} bytes")]
    TooLarge { len: usize, max: usize },
    #[error("empty frame (no message kind)")]
    Empty,
    #[error("unknown message kind {0}")]
    UnknownKind(u8),
    #[error("malformed {kind} message: {reason}")]
    Malformed { kind: &'static str, reason: String },
    #[error("connection closed in the middle of a frame")]
    Truncated,
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

fn json<T: serde::Serialize>(kind: u8, value: &T, out: &mut BytesMut) {
    out.put_u8(kind);
    // Serializing our own plain structs to a Vec cannot fail.
    serde_json::to_writer(out.writer(), value).expect("control messages serialize");
}

/// Appends the body (kind and payload, no length prefix) of `message`.
pub fn encode_body(message: &Message, out: &mut BytesMut) {
    match message {
        Message::Hello(m) => json(kind::HELLO, m, out),
        Message::Welcome(m) => json(kind::WELCOME, m, out),
        Message::ViewChange(m) => json(kind::VIEW_CHANGE, m, out),
        Message::FrameStart(m) => json(kind::FRAME_START, m, out),
        Message::Progress(m) => json(kind::PROGRESS, m, out),
        Message::FrameDone(m) => json(kind::FRAME_DONE, m, out),
        Message::Error(m) => json(kind::ERROR, m, out),
        Message::Pixels(batch) => encode_pixels_body(batch, out),
    }
}

/// The body of `Message::Pixels(batch)`, without moving the batch into a message.
pub fn encode_pixels_body(batch: &PixelBatch, out: &mut BytesMut) {
    out.put_u8(match batch.format {
        PixelFormat::Rgba8 => kind::PIXELS,
        PixelFormat::Rgba8Float => kind::PIXELS_FLOAT,
        PixelFormat::Value => kind::PIXELS_VALUE,
    });
    out.put_u64_le(batch.epoch);
    out.put_u32_le(batch.rank);
    out.put_u32_le(batch.first_slot);
    out.put_u32_le(batch.count());
    out.put_slice(&batch.rgba);
}

/// Appends the whole frame (length prefix and body) of `message`. A body
/// over [`MAX_FRAME_LEN`] is taken back out and refused: a message built
/// from a peer's input must never take its builder down (pixel batches are
/// split at [`MAX_BATCH_PIXELS`], and control messages are far smaller).
pub fn encode_frame(message: &Message, out: &mut BytesMut) -> Result<(), ProtocolError> {
    let start = out.len();
    out.put_u32(0);
    encode_body(message, out);
    let len = out.len() - start - 4;
    if len > MAX_FRAME_LEN {
        out.truncate(start);
        return Err(ProtocolError::TooLarge {
            len,
            max: MAX_FRAME_LEN,
        });
    }
    out[start..start + 4].copy_from_slice(&(len as u32).to_be_bytes());
    Ok(())
}

/// Longest text a refusal quotes from a peer's input, in bytes: the reply
/// to a hostile frame stays small whatever the frame held.
pub const MAX_QUOTE_LEN: usize = 160;

/// `text` cut to at most `max` bytes (on a character boundary), marked
/// with an ellipsis and the length it had when it was cut.
pub fn truncated(text: &str, max: usize) -> String {
    if text.len() <= max {
        return text.to_string();
    }
    let mut end = max;
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}... ({} bytes in all)", &text[..end], text.len())
}

fn parse_json<'a, T: serde::Deserialize<'a>>(
    kind: &'static str,
    payload: &'a [u8],
) -> Result<T, ProtocolError> {
    // serde quotes the offending input in its message: bound what we repeat.
    serde_json::from_slice(payload).map_err(|e| ProtocolError::Malformed {
        kind,
        reason: truncated(&e.to_string(), MAX_QUOTE_LEN),
    })
}

fn parse_pixels(payload: &[u8], format: PixelFormat) -> Result<PixelBatch, ProtocolError> {
    let malformed = |reason: String| ProtocolError::Malformed {
        kind: "pixel batch",
        reason,
    };
    if payload.len() < PIXEL_HEADER_LEN {
        return Err(malformed(format!(
            "{} bytes is shorter than its header",
            payload.len()
        )));
    }
    let u32_at = |at: usize| u32::from_le_bytes(payload[at..at + 4].try_into().unwrap());
    let epoch = u64::from_le_bytes(payload[0..8].try_into().unwrap());
    let count = u32_at(16) as usize;
    let rgba = &payload[PIXEL_HEADER_LEN..];
    if rgba.len() != count * format.bytes_per_pixel() {
        return Err(malformed(format!(
            "header says {count} pixels of {} bytes but {} bytes follow",
            format.bytes_per_pixel(),
            rgba.len()
        )));
    }
    Ok(PixelBatch {
        epoch,
        rank: u32_at(8),
        first_slot: u32_at(12),
        format,
        rgba: rgba.to_vec(),
    })
}

/// Decodes one frame body (kind byte and payload). Never panics.
pub fn decode_body(body: &[u8]) -> Result<Message, ProtocolError> {
    let (&kind, payload) = body.split_first().ok_or(ProtocolError::Empty)?;
    Ok(match kind {
        kind::HELLO => Message::Hello(parse_json("hello", payload)?),
        kind::WELCOME => Message::Welcome(parse_json("welcome", payload)?),
        kind::VIEW_CHANGE => Message::ViewChange(parse_json("view change", payload)?),
        kind::FRAME_START => Message::FrameStart(parse_json("frame start", payload)?),
        kind::PIXELS => Message::Pixels(parse_pixels(payload, PixelFormat::Rgba8)?),
        kind::PIXELS_FLOAT => Message::Pixels(parse_pixels(payload, PixelFormat::Rgba8Float)?),
        kind::PIXELS_VALUE => Message::Pixels(parse_pixels(payload, PixelFormat::Value)?),
        kind::PROGRESS => Message::Progress(parse_json("progress", payload)?),
        kind::FRAME_DONE => Message::FrameDone(parse_json("frame done", payload)?),
        kind::ERROR => Message::Error(parse_json("error", payload)?),
        other => return Err(ProtocolError::UnknownKind(other)),
    })
}

/// Splits one frame off the front of `buffer` if it holds a whole one.
/// `Ok(None)` means "need more bytes"; an oversize length is an error at once.
pub fn parse_frame(buffer: &[u8]) -> Result<Option<(Message, usize)>, ProtocolError> {
    let Some(prefix) = buffer.get(..4) else {
        return Ok(None);
    };
    let len = u32::from_be_bytes(prefix.try_into().unwrap()) as usize;
    if len > MAX_FRAME_LEN {
        return Err(ProtocolError::TooLarge {
            len,
            max: MAX_FRAME_LEN,
        });
    }
    match buffer.get(4..4 + len) {
        Some(body) => Ok(Some((decode_body(body)?, 4 + len))),
        None => Ok(None),
    }
}

#[cfg(test)]
mod tests;
