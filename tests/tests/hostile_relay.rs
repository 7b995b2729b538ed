//! A hostile relay (or whatever answers at the end of a tunnel) against
//! the real viewer binary, headless: a fake relay on loopback that speaks
//! the protocol's frames. A frame start larger than the viewer's own pixel
//! budget is refused by name before anything is allocated for it (peak
//! memory measured); a relay that never stops starting frames does not
//! hold the viewer past `--timeout`; and a relay's long error full of
//! terminal escape sequences is printed bounded and with no control
//! character left.

mod common;

use bytes::BytesMut;
use common::Rng;
use protocol::frame::encode_frame;
use protocol::order::Selector;
use protocol::{
    ErrorCode, ErrorMessage, FrameStart, Message, Rendering, View, Welcome, PROTOCOL_VERSION,
};
use sparsecast_tests::{bin, Scratch};
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

/// Bytes of one message as framed on the wire.
fn framed(message: &Message) -> Vec<u8> {
    let mut out = BytesMut::new();
    encode_frame(message, &mut out).expect("a frame within the limit");
    out.to_vec()
}

/// Reads a client's magic and its hello frame (whatever it holds).
fn read_hello(stream: &mut TcpStream) -> std::io::Result<()> {
    let mut magic = [0u8; 8];
    stream.read_exact(&mut magic)?;
    let mut len = [0u8; 4];
    stream.read_exact(&mut len)?;
    let mut body = vec![0u8; (u32::from_be_bytes(len) as usize).min(1 << 20)];
    stream.read_exact(&mut body)
}

/// A fake relay on a loopback port: each connection's hello is read, then
/// `answer` speaks to it (on its own thread, which ends when the viewer
/// goes: a write fails). The listener lives as long as the test process.
fn fake_relay(
    answer: impl Fn(&mut TcpStream) -> std::io::Result<()> + Clone + Send + 'static,
) -> String {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let address = listener.local_addr().unwrap().to_string();
    std::thread::spawn(move || {
        for stream in listener.incoming().flatten() {
            let answer = answer.clone();
            std::thread::spawn(move || {
                let mut stream = stream;
                let _ = read_hello(&mut stream).and_then(|()| answer(&mut stream));
            });
        }
    });
    address
}

fn welcome(relay_version: &str) -> Message {
    Message::Welcome(Welcome {
        protocol_version: PROTOCOL_VERSION,
        relay_version: relay_version.into(),
        render_ranks: 2,
        dataset: None,
    })
}

fn frame_start(epoch: u64, width: u32, height: u32) -> Message {
    let camera = r#"{"eye": [2, 1.5, 2.5], "target": [0.5, 0.5, 0.5], "up": [0, 1, 0], "vertical_fov_deg": 30}"#;
    let view = format!(r#"{{"camera": {camera}, "width": {width}, "height": {height}}}"#);
    Message::FrameStart(FrameStart {
        epoch,
        view: serde_json::from_str::<View>(&view).expect(&view),
        rendering: Rendering::default(),
        render_ranks: 2,
        selector: Selector::Tiles,
    })
}

/// What the headless viewer did against `address` with `extra` arguments,
/// its peak resident memory in KiB (`/usr/bin/time`) and how long it ran;
/// bounded by `timeout -k` at 60 s.
fn viewer(address: &str, extra: &[&str], scratch: &Scratch) -> (Output, u64, Duration) {
    let rss = scratch.path("rss.txt");
    let started = Instant::now();
    let output = Command::new("/usr/bin/time")
        .args(["-f", "%M", "-o"])
        .arg(&rss)
        .args(["timeout", "-k", "5", "60"])
        .arg(bin("viewer"))
        .args(["--headless", "--connect", address, "--token", "t", "-o"])
        .arg(scratch.path("never.png"))
        .args(extra)
        .output()
        .expect("running the viewer under /usr/bin/time (apt-get install time)");
    let elapsed = started.elapsed();
    let rss = std::fs::read_to_string(&rss).unwrap();
    let kib = rss.lines().last().unwrap().trim().parse().expect(&rss);
    (output, kib, elapsed)
}

/// A fake relay that starts one frame of `width` x `height` and then says
/// nothing more (the viewer must end on its own).
fn one_frame_relay(width: u32, height: u32) -> String {
    fake_relay(move |stream| {
        stream.write_all(&framed(&welcome("fake")))?;
        stream.write_all(&framed(&frame_start(1, width, height)))?;
        std::thread::sleep(Duration::from_secs(60));
        Ok(())
    })
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// One frame start of 16384², the protocol's largest (5.25 GB and 32 s of
/// the viewer before): refused by name, at once, in a few tens of MB; and
/// `--max-pixels` lowers the budget below a frame of 64 x 48.
#[test]
fn a_frame_start_over_the_viewers_budget_is_refused_by_name_before_allocating() {
    let scratch = Scratch::new();
    let (output, kib, elapsed) = viewer(
        &one_frame_relay(16384, 16384),
        &["--timeout", "40"],
        &scratch,
    );
    let said = stderr(&output);
    assert_eq!(output.status.code(), Some(1), "{said}");
    assert!(
        said.contains("frame start: image size 16384x16384 is 268435456 pixels")
            && said.contains("over this viewer's limit of 16777216 (--max-pixels)"),
        "{said}"
    );
    assert!(elapsed < Duration::from_secs(10), "{elapsed:?}: {said}");
    println!("peak RSS refusing a 16384² frame start: {} MiB", kib / 1024);
    assert!(kib < 64 * 1024, "peak RSS {kib} KiB: {said}");

    let small = one_frame_relay(64, 48);
    let (output, _, _) = viewer(&small, &["--max-pixels", "3000"], &scratch);
    let said = stderr(&output);
    assert!(
        said.contains("64x48 is 3072 pixels, over this viewer's limit of 3000"),
        "{said}"
    );
}

/// A relay that starts frame after frame and completes none: the viewer
/// never idles, yet `--timeout 3` ends it after 3 s (before, it ran until
/// killed).
#[test]
fn a_flood_of_frame_starts_cannot_hold_the_viewer_past_its_timeout() {
    let scratch = Scratch::new();
    let flood = fake_relay(|stream| {
        stream.write_all(&framed(&welcome("fake")))?;
        for epoch in (1u64..).step_by(64) {
            let starts: Vec<u8> = (epoch..epoch + 64)
                .flat_map(|e| framed(&frame_start(e, 256, 256)))
                .collect();
            stream.write_all(&starts)?;
        }
        Ok(())
    });
    let (output, _, elapsed) = viewer(&flood, &["--timeout", "3"], &scratch);
    let said = stderr(&output);
    assert_eq!(output.status.code(), Some(1), "{elapsed:?}: {said}");
    assert!(
        said.contains("timed out after 3s without a complete frame"),
        "{said}"
    );
    assert!(elapsed < Duration::from_secs(10), "{elapsed:?}: {said}");
    assert!(!scratch.path("never.png").exists());
}

/// 450 000 characters of colour codes, title changes, bells and carriage
/// returns, as the reason of a refusal (retried: the relay says it is
/// busy) and as an error after the welcome, with a relay version of the
/// same kind: everything the viewer prints is a few KB, and holds no
/// control character (each is written out as `\u{..}`).
#[test]
fn a_relays_long_error_with_escape_codes_is_printed_bounded_and_clean() {
    const NASTY: &str = "\x1b[31mRED\x1b]0;owned\x07\r\x1b[2J\u{202e}";
    fn nasty() -> String {
        NASTY.repeat(450_000 / NASTY.len())
    }
    let busy = fake_relay(|stream| {
        let error = ErrorMessage {
            code: ErrorCode::Busy,
            message: nasty(),
        };
        stream.write_all(&framed(&Message::Error(error)))
    });
    let mid_stream = fake_relay(|stream| {
        let version: String = nasty().chars().take(20_000).collect();
        stream.write_all(&framed(&welcome(&version)))?;
        let error = ErrorMessage {
            code: ErrorCode::Unexpected,
            message: nasty(),
        };
        stream.write_all(&framed(&Message::Error(error)))?;
        std::thread::sleep(Duration::from_secs(60));
        Ok(())
    });
    let scratch = Scratch::new();
    for (relay, timeout) in [(busy, "4"), (mid_stream, "20")] {
        let (output, _, elapsed) = viewer(&relay, &["--timeout", timeout], &scratch);
        let printed = [output.stdout.as_slice(), output.stderr.as_slice()].concat();
        let text = String::from_utf8_lossy(&printed);
        assert_eq!(output.status.code(), Some(1), "{elapsed:?}");
        assert!(printed.len() < 64 * 1024, "{} bytes printed", printed.len());
        let control = text.chars().find(|&c| c.is_control() && c != '\n');
        assert_eq!(control, None, "a control character printed");
        assert!(
            !text.contains('\u{202e}'),
            "a bidirectional override printed"
        );
        assert!(
            text.contains("\\u{1b}[31mRED"),
            "{}",
            &text[..text.len().min(600)]
        );
        assert!(
            text.contains("bytes more"),
            "{}",
            &text[..text.len().min(600)]
        );
    }
}

/// What a relay sends for one whole 32 x 24 frame of 2 ranks, after the
/// welcome: the start, each rank's pixels in batches, progress, done.
fn a_whole_frame() -> Vec<u8> {
    use protocol::{FrameDone, PixelBatch, PixelFormat, Progress};
    let (width, height) = (32u32, 24u32);
    let mut bytes = framed(&frame_start(1, width, height));
    let share = width * height / 2;
    for rank in 0..2u32 {
        for first_slot in (0..share).step_by(128) {
            let count = 128.min(share - first_slot) as usize;
            let rgba = (0..count * 4)
                .map(|i| (i * 7 + rank as usize) as u8)
                .collect();
            let batch = PixelBatch {
                epoch: 1,
                rank,
                first_slot,
                format: PixelFormat::Rgba8,
                rgba,
            };
            bytes.extend(framed(&Message::Pixels(batch)));
        }
    }
    let pixels = u64::from(width * height);
    bytes.extend(framed(&Message::Progress(Progress {
        epoch: 1,
        done: pixels,
        total: pixels,
        rank_done: vec![pixels / 2; 2],
        rays_per_second: 1e5,
    })));
    bytes.extend(framed(&Message::FrameDone(FrameDone {
        epoch: 1,
        pixels,
        elapsed_ms: 10,
    })));
    bytes
}

/// `stream` with a few of the mutations a broken or hostile relay makes:
/// bytes flipped, cut, repeated, or replaced by large numbers (lengths,
/// sizes, slots and counts).
fn mutated(rng: &mut Rng, mut stream: Vec<u8>) -> Vec<u8> {
    for _ in 0..1 + rng.below(4) {
        let at = rng.below(stream.len());
        match rng.below(5) {
            0 => stream[at] ^= 1 << rng.below(8),
            1 => stream.truncate(at),
            2 => {
                let end = (at + 1 + rng.below(64)).min(stream.len());
                let piece = stream[at..end].to_vec();
                for _ in 0..1 + rng.below(1000) {
                    stream.splice(at..at, piece.iter().copied());
                }
            }
            3 => {
                let large = [u32::MAX, 1 << 31, 1 << 24, 16385 * 16385].map(u32::to_be_bytes);
                let word = large[rng.below(large.len())];
                let end = (at + 4).min(stream.len());
                stream.splice(at..end, word);
            }
            _ => stream[at] = rng.next() as u8,
        }
        if stream.is_empty() {
            break;
        }
    }
    stream
}

/// The fuzzer's other side: 32 seeded relays, each sending a mutated
/// stream of one whole frame (the welcome kept, so that the mutations
/// reach the frame's messages), to the real headless viewer. Each run ends
/// with success (a frame that still decodes) or one named error, within
/// its `--timeout`, in little memory, printing a bounded text; never a
/// panic or a signal.
#[test]
fn mutated_relay_streams_end_the_viewer_cleanly_in_bounded_memory() {
    let scratch = Scratch::new();
    let frame = a_whole_frame();
    let (mut complete, mut refused, mut peak) = (0, 0, 0);
    let mut reasons = std::collections::BTreeSet::new();
    for seed in 1..=32u64 {
        let mut rng = Rng(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15));
        let stream = mutated(&mut rng, frame.clone());
        let relay = fake_relay(move |socket| {
            socket.write_all(&framed(&welcome("fuzzed")))?;
            socket.write_all(&stream)?;
            std::thread::sleep(Duration::from_secs(5));
            Ok(())
        });
        let (output, kib, elapsed) = viewer(&relay, &["--timeout", "1.5", "--force"], &scratch);
        let said = stderr(&output);
        match output.status.code() {
            Some(0) => complete += 1,
            Some(1) => {
                refused += 1;
                let last = said.lines().last().unwrap_or("").to_string();
                reasons.insert(last.chars().take(90).collect::<String>());
            }
            other => panic!("seed {seed}: exit {other:?} after {elapsed:?}: {said}"),
        }
        assert!(!said.contains("panicked"), "seed {seed}: {said}");
        assert!(
            said.len() < 64 * 1024,
            "seed {seed}: {} bytes said",
            said.len()
        );
        assert!(
            elapsed < Duration::from_secs(10),
            "seed {seed}: {elapsed:?}: {said}"
        );
        assert!(kib < 96 * 1024, "seed {seed}: peak RSS {kib} KiB: {said}");
        peak = peak.max(kib);
    }
    println!(
        "32 mutated relay streams: {complete} frames complete, {refused} refused by name; \
         viewer peak RSS {} MiB; the refusals:\n{}",
        peak / 1024,
        reasons.into_iter().collect::<Vec<_>>().join("\n")
    );
    assert!(
        refused > 0,
        "no mutation was refused: the fuzzer mutates nothing"
    );
}
