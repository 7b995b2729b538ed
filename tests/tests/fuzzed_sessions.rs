//! A seeded fuzzer of mutated sessions against the relay, with the real
//! MPI job behind it: after each round the job is alive, a good client gets
//! the same frame as before, the relay's memory stayed within its bound,
//! and SIGTERM stops the job cleanly (issue 16). Figures in BENCHMARKS.md.
//!
//! Runs a whole job, so it takes the harness's one job slot.

mod common;

use common::after_attack::{
    assert_still_serves, assert_stops_cleanly, baseline, relay_rss_kib, start_job, view_change,
};
use common::{hello, read_until_closed, view, Rng};
use protocol::{Message, Rendering, PROTOCOL_VERSION};
use sparsecast_tests::one_job_at_a_time;
use std::io::Write;
use std::net::TcpStream;
use std::time::{Duration, Instant};

/// A valid session: magic, hello, then a few view changes, some with the
/// scene files' renderings.
fn valid_session(rng: &mut Rng, token: &str) -> Vec<u8> {
    let renderings: Vec<Rendering> = ["blobs-volume", "blobs-iso", "marschner-lobb-volume"]
        .iter()
        .map(|name| {
            let path = format!("{}/../scenes/{name}.toml", env!("CARGO_MANIFEST_DIR"));
            let text = std::fs::read_to_string(path).unwrap();
            let table: toml::Table = text.parse().unwrap();
            let shading = table["shading"].clone().try_into().unwrap();
            Rendering {
                shading,
                tolerance: 0.0,
                ..Rendering::default()
            }
        })
        .collect();
    let mut bytes = hello(PROTOCOL_VERSION, token);
    for _ in 0..1 + rng.below(4) {
        let side = 8 + rng.below(120) as u32;
        let eye = [2.0 + rng.below(100) as f64 * 0.01, 1.5, 2.5];
        let rendering = match rng.below(3) {
            0 => None,
            _ => Some(renderings[rng.below(renderings.len())].clone()),
        };
        bytes.extend(view_change(view(eye, side), rendering));
    }
    bytes
}

/// `session` mutated: bytes flipped, inserted, deleted or overwritten
/// with extreme values, ranges duplicated, the end cut off.
fn mutated(rng: &mut Rng, mut session: Vec<u8>) -> Vec<u8> {
    for _ in 0..1 + rng.below(6) {
        let at = rng.below(session.len().max(1));
        match rng.below(7) {
            0 => session[at] ^= 1 << rng.below(8),
            1 => session.insert(at, rng.next() as u8),
            2 if session.len() > 1 => drop(session.remove(at)),
            3 => {
                let end = (at + 1 + rng.below(64)).min(session.len());
                let copy = session[at..end].to_vec();
                session.splice(at..at, copy);
            }
            4 => {
                let extreme: &[u8] = [
                    &b"1e308"[..],
                    b"-0",
                    b"null",
                    b"\"\"",
                    b"[]",
                    b"\xff\xff\xff\xff",
                    b"99999999999999999999",
                ][rng.below(7)];
                let end = (at + extreme.len()).min(session.len());
                session.splice(at..end, extreme.iter().copied());
            }
            5 => session.truncate(at.max(1)),
            _ => {
                // A digit changed: sizes, epochs and coordinates move.
                if session[at].is_ascii_digit() {
                    session[at] = b'0' + rng.below(10) as u8;
                }
            }
        }
    }
    session
}

/// A new connection to `address`. At a thousand sessions a second the
/// client's ports come round again while the relay still holds their last
/// connection in TIME_WAIT, and loopback answers such a SYN with a reset:
/// that is the test's own doing, so it waits a moment and tries again.
fn connect_again(address: &str, retries: &mut u64) -> TcpStream {
    let mut last_error = None;
    for _ in 0..200 {
        match TcpStream::connect(address) {
            Ok(stream) => return stream,
            Err(error) => {
                *retries += 1;
                last_error = Some(error);
                std::thread::sleep(Duration::from_millis(20));
            }
        }
    }
    panic!("200 connections in a row to the relay at {address} failed: {last_error:?}");
}

/// The fuzzer's pace: TIME_WAIT keeps a loopback port for 60 s, and
/// Linux has about 28 000 of them.
const MAX_SESSIONS_PER_SECOND: f64 = 400.0;

/// Mutated valid sessions for `SPARSECAST_FUZZ_SECS` (default 30) seconds
/// from seed `SPARSECAST_FUZZ_SEED` (default 16). The job must stay alive
/// throughout and serve a correct frame after, with the relay's memory
/// bounded. Its figures go to BENCHMARKS.md (`cargo test --release -p
/// tests --test hostile_clients fuzz -- --nocapture`).
#[tokio::test(flavor = "current_thread")]
async fn fuzzed_sessions_never_end_the_job() {
    let _alone = one_job_at_a_time();
    let seconds: u64 = std::env::var("SPARSECAST_FUZZ_SECS").map_or(30, |s| s.parse().unwrap());
    let seed: u64 = std::env::var("SPARSECAST_FUZZ_SEED").map_or(16, |s| s.parse().unwrap());
    let mut rng = Rng(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1);
    let started = Instant::now();
    let mut figures = FuzzFigures::default();
    // In rounds of one job each: the harness ends any job after
    // JOB_LIMIT_SECS, and each round ends with a clean stop.
    while started.elapsed() < Duration::from_secs(seconds) {
        let left = Duration::from_secs(seconds).saturating_sub(started.elapsed());
        fuzz_one_job(&mut rng, left.min(ROUND), &mut figures).await;
        figures.jobs += 1;
    }
    let FuzzFigures {
        jobs,
        sessions,
        frames,
        peak_rss_kib,
        reconnects,
        refusals,
    } = &figures;
    eprintln!(
        "fuzz: seed {seed}, {sessions} sessions in {:.1} min over {jobs} jobs, {frames} frames started, 0 job deaths, relay peak RSS {peak_rss_kib} KiB, {reconnects} connects retried; refusals {refusals:?}",
        started.elapsed().as_secs_f64() / 60.0,
    );
    assert!(*sessions >= 50, "only {sessions} sessions");
    assert!(*frames >= 10, "the mutations never got a view through");
}

/// Longest fuzzing round on one job.
const ROUND: Duration = Duration::from_secs(90);

#[derive(Default)]
struct FuzzFigures {
    jobs: u64,
    sessions: u64,
    /// Frames the sessions' view changes started.
    frames: u64,
    peak_rss_kib: u64,
    reconnects: u64,
    refusals: std::collections::BTreeMap<String, u64>,
}

/// One job fuzzed for `length`, then checked and stopped cleanly.
async fn fuzz_one_job(rng: &mut Rng, length: Duration, figures: &mut FuzzFigures) {
    // Small frames, so that the views the mutations make stay cheap.
    let mut job = start_job(&[
        "--max-pixels",
        "65536",
        "--max-frame-samples",
        "100000000",
        "--handshake-timeout",
        "2",
    ]);
    let baseline = baseline(&job).await;
    let token = job.token();
    let started = Instant::now();
    let (mut sessions, mut newest_epoch, mut peak) = (0u64, 0u64, 0u64);
    while started.elapsed() < length {
        // Loopback recycles a client port only after its TIME_WAIT: at more
        // than a few hundred sessions a second the ports run out, however
        // well the relay does.
        if sessions as f64 > MAX_SESSIONS_PER_SECOND * started.elapsed().as_secs_f64() {
            std::thread::sleep(Duration::from_millis(1));
            continue;
        }
        let valid = valid_session(rng, &token);
        let session = mutated(rng, valid);
        let mut stream = connect_again(&job.address, &mut figures.reconnects);
        let _ = stream.write_all(&session);
        let _ = stream.shutdown(std::net::Shutdown::Write);
        for message in read_until_closed(stream) {
            match message {
                Message::FrameStart(start) => newest_epoch = newest_epoch.max(start.epoch),
                Message::Error(error) => {
                    *figures
                        .refusals
                        .entry(format!("{:?}", error.code))
                        .or_default() += 1
                }
                _ => {}
            }
        }
        sessions += 1;
        if sessions % 25 == 0 {
            peak = peak.max(relay_rss_kib(&job));
            assert!(
                job.wait_for_exit(Duration::ZERO).is_err(),
                "session {sessions} ended the job; stderr:\n{}",
                job.stderr()
            );
        }
    }
    assert_still_serves(&mut job, &baseline, peak).await;
    figures.sessions += sessions;
    figures.frames += newest_epoch;
    figures.peak_rss_kib = figures.peak_rss_kib.max(peak.max(relay_rss_kib(&job)));
    assert_stops_cleanly(&mut job);
}
