//! Helpers shared by the relay tests: raw exchanges and frame reception
//! over real sockets.
#![allow(dead_code)] // each test crate uses its own subset

pub mod after_attack;

use bytes::BytesMut;
use protocol::frame::{encode_frame, parse_frame, MAGIC};
use protocol::{Camera, ErrorCode, Hello, Message, View};
use sparsecast_tests::{Image, Scratch};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::Duration;
use viewer::client::{Reception, Update};

pub const TIMEOUT: Duration = Duration::from_secs(60);

/// Sends `bytes` raw, closes the write side and returns every message
/// until the relay closes.
pub fn exchange(address: &str, bytes: &[u8]) -> Vec<Message> {
    let mut stream = TcpStream::connect(address).unwrap();
    stream.write_all(bytes).unwrap();
    stream.shutdown(std::net::Shutdown::Write).unwrap();
    read_until_closed(stream)
}

/// Every message on `stream` until the relay closes it (at most 20 s). A
/// relay that refuses a client while more of its bytes are unread closes
/// with a reset (the kernel's answer to unread data): that is a close too.
pub fn read_until_closed(mut stream: TcpStream) -> Vec<Message> {
    stream
        .set_read_timeout(Some(Duration::from_secs(20)))
        .unwrap();
    let mut received = Vec::new();
    let mut chunk = [0u8; 64 * 1024];
    loop {
        match stream.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => received.extend_from_slice(&chunk[..n]),
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => break,
            Err(e) => panic!("the relay should close the connection: {e}"),
        }
    }
    let mut messages = Vec::new();
    let mut rest = &received[..];
    while let Ok(Some((message, used))) = parse_frame(rest) {
        messages.push(message);
        rest = &rest[used..];
    }
    messages
}

pub fn hello(version: u32, token: &str) -> Vec<u8> {
    let mut bytes = BytesMut::from(&MAGIC[..]);
    let hello = Hello {
        protocol_version: version,
        token: token.into(),
        client: "test".into(),
    };
    encode_frame(&Message::Hello(hello), &mut bytes).expect("a hello fits a frame");
    bytes.to_vec()
}

/// The relay's last word after `bytes` (sent raw, then the write side
/// closed): the refusal that closed the connection.
pub fn last_refusal(address: &str, bytes: &[u8]) -> (ErrorCode, String) {
    let messages = exchange(address, bytes);
    refusal(&messages[messages.len().saturating_sub(1)..])
}

/// SIGTERM or SIGINT (`signal`, as for `kill`) to the relay ends the job
/// cleanly within 10 s: every rank finalizes and mpirun exits 0.
pub fn assert_stops_cleanly(job: &mut sparsecast_tests::Job, signal: &str) {
    let started = std::time::Instant::now();
    let status = job.stop_with(signal).unwrap();
    assert!(status.success(), "{signal}: {status}\n{}", job.stderr());
    assert!(
        job.stdout().contains("sparsecast relay: stopped"),
        "{}",
        job.stdout()
    );
    assert!(
        started.elapsed() < Duration::from_secs(10),
        "{signal}: {:?}",
        started.elapsed()
    );
}

pub fn refusal(messages: &[Message]) -> (ErrorCode, String) {
    match messages {
        [Message::Error(error)] => (error.code, error.message.clone()),
        other => panic!("expected one error message, got {other:?}"),
    }
}

/// The next message, within [`TIMEOUT`].
pub async fn next(connection: &mut viewer::client::Connection) -> Message {
    let read = tokio::time::timeout(TIMEOUT, connection.reader.read_message());
    read.await
        .expect("no message in time")
        .expect("a valid message")
        .expect("the relay closed the connection")
}

/// Reads until a frame of epoch `min_epoch` or later is complete.
pub async fn receive_frame(
    connection: &mut viewer::client::Connection,
    reception: &mut Reception,
    min_epoch: u64,
) -> Image {
    loop {
        let message = next(connection).await;
        if let Update::Done(_) = reception.apply(message).unwrap() {
            let frame = reception.frame.as_ref().unwrap();
            if frame.epoch() >= min_epoch {
                let view = frame.start.view;
                return Image {
                    width: view.width,
                    height: view.height,
                    rgba: frame.rgba.clone(),
                };
            }
        }
    }
}

/// The default scene at `level` and `side` x `side` pixels: a frame that
/// takes seconds, so that something can happen in the middle of it.
pub fn slow_scene(scratch: &Scratch, level: u32, side: u32) -> String {
    let scene = include_str!("../../../scenes/blobs.toml")
        .replace("level = 6", &format!("level = {level}"))
        .replace("width = 256", &format!("width = {side}"))
        .replace("height = 256", &format!("height = {side}"))
        // Exact: the frame is slow and its snapshot is the full interpolant's.
        .replace("display_tolerance = 0.5", "display_tolerance = 0.0");
    assert!(scene.contains("display_tolerance = 0.0"));
    let path = scratch.path("slow.toml");
    std::fs::write(&path, scene).unwrap();
    path.to_str().unwrap().to_string()
}

/// A view from `eye` of `side` x `side` pixels; its field of view (28°)
/// differs from the scenes' (26°), so asking for it always starts a frame.
pub fn view(eye: [f64; 3], side: u32) -> View {
    View {
        camera: Camera {
            eye,
            target: [0.5, 0.5, 0.5],
            up: [0.0, 1.0, 0.0],
            vertical_fov_deg: 28.0,
            orthographic_height: None,
        },
        width: side,
        height: side,
        pixel_format: Default::default(),
    }
}

/// Writes `view` as JSON for `viewer --view`; returns the path.
pub fn view_file(scratch: &Scratch, name: &str, view: &View) -> String {
    let path = scratch.path(name);
    std::fs::write(&path, serde_json::to_string(view).unwrap()).unwrap();
    path.to_str().unwrap().to_string()
}

/// A small deterministic generator (xorshift*), so that a failing fuzz run
/// is replayed by its seed.
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    /// Below `n` (0 for an `n` of 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}
