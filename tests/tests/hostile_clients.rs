//! The relay against attackers, over real sockets, with the real MPI job
//! behind it: each attack of issue 16 as its own test, and a seeded fuzzer
//! of mutated sessions. After each, the job is alive, a good client gets a
//! correct frame (the same image as before the attack), and the relay's
//! memory stayed within [`RSS_BOUND_KIB`] of where it started.
//!
//! Every test runs a whole job and some check wall-clock bounds, so each
//! takes the harness's one job slot for its whole run.

mod common;

use bytes::BytesMut;
use common::{hello, last_refusal, next, read_until_closed, receive_frame, view, TIMEOUT};
use protocol::frame::{encode_frame, MAGIC};
use protocol::rendering::{ControlPoint, Method, Mode};
use protocol::{ErrorCode, Message, Rendering, View, ViewChange, PROTOCOL_VERSION};
use sparsecast_tests::{digest, one_job_at_a_time, Job, JobSpec};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};
use viewer::client::{connect, Connection, Reception, Update};

/// How much the relay's resident memory may grow under any attack here.
const RSS_BOUND_KIB: u64 = 64 * 1024;

/// The relay's resident memory in KiB, from /proc.
fn relay_rss_kib(job: &Job) -> u64 {
    let pid = std::fs::read_to_string(job.dir.join("relay.pid")).unwrap();
    let status = std::fs::read_to_string(format!("/proc/{}/status", pid.trim())).unwrap();
    let line = status.lines().find(|l| l.starts_with("VmRSS:")).unwrap();
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

/// One frame: the length prefix, `kind`, then `payload`.
fn frame(kind: u8, payload: &[u8]) -> Vec<u8> {
    let mut bytes = ((payload.len() + 1) as u32).to_be_bytes().to_vec();
    bytes.push(kind);
    bytes.extend_from_slice(payload);
    bytes
}

fn encoded(message: &Message) -> Vec<u8> {
    let mut bytes = BytesMut::new();
    encode_frame(message, &mut bytes).unwrap();
    bytes.to_vec()
}

fn view_change(view: View, rendering: Option<Rendering>) -> Vec<u8> {
    encoded(&Message::ViewChange(ViewChange { view, rendering }))
}

/// A job of two render ranks on the built-in scene (a frame in a fraction
/// of a second), with `relay_args`.
fn start_job(relay_args: &'static [&'static str]) -> Job {
    Job::start(&JobSpec {
        render_ranks: 2,
        relay_args,
        ..Default::default()
    })
    .unwrap()
}

/// What a good client sees before any attack: the first view and the
/// digest of its complete frame.
struct Baseline {
    view: View,
    rendering: Rendering,
    digest: String,
    rss_kib: u64,
}

async fn baseline(job: &Job) -> Baseline {
    let mut good = connect(&job.address, &job.token(), TIMEOUT).await.unwrap();
    let mut reception = Reception::new(&good.welcome);
    let image = receive_frame(&mut good, &mut reception, 0).await;
    let start = &reception.frame.as_ref().unwrap().start;
    Baseline {
        view: start.view,
        rendering: start.rendering.clone(),
        digest: digest(&image),
        rss_kib: relay_rss_kib(job),
    }
}

/// The newest epoch a connection has been told of, from its first messages.
async fn current_epoch(connection: &mut Connection, reception: &mut Reception) -> u64 {
    loop {
        let message = next(connection).await;
        if let Update::NewFrame = reception.apply(message).unwrap() {
            return reception.frame.as_ref().unwrap().epoch();
        }
    }
}

/// After an attack: the job is alive, a new client asking for the first
/// view and rendering again gets the same image, and the relay stayed
/// within its memory bound.
async fn assert_still_serves(job: &mut Job, baseline: &Baseline, peak_rss_kib: u64) {
    assert!(
        job.wait_for_exit(Duration::ZERO).is_err(),
        "the job died; its stderr:\n{}",
        job.stderr()
    );
    let mut good = connect(&job.address, &job.token(), TIMEOUT).await.unwrap();
    let mut reception = Reception::new(&good.welcome);
    let epoch = current_epoch(&mut good, &mut reception).await;
    let first = ViewChange {
        view: baseline.view,
        rendering: Some(baseline.rendering.clone()),
    };
    good.send_change(first).await.unwrap();
    let image = receive_frame(&mut good, &mut reception, epoch + 1).await;
    assert_eq!(
        digest(&image),
        baseline.digest,
        "the frame after the attack"
    );
    let peak = peak_rss_kib.max(relay_rss_kib(job));
    assert!(
        peak < baseline.rss_kib + RSS_BOUND_KIB,
        "relay memory grew from {} KiB to {peak} KiB",
        baseline.rss_kib
    );
}

/// Stops the job with SIGTERM: every rank finalizes, mpirun exits 0.
fn assert_stops_cleanly(job: &mut Job) {
    common::assert_stops_cleanly(job, "-TERM");
}

/// Issue 16: a Hello whose `protocol_version` is 270000 escaped quotes
/// made a refusal over the frame limit, and the relay's encoder panicked,
/// which ends the MPI job. Before authenticating.
#[tokio::test(flavor = "current_thread")]
async fn a_hello_whose_quoted_refusal_would_exceed_a_frame_is_refused_small() {
    let _alone = one_job_at_a_time();
    let mut job = start_job(&[]);
    let baseline = baseline(&job).await;
    let quotes = "\\\"".repeat(270_000);
    let hostile = format!(r#"{{"protocol_version":"{quotes}","token":"","client":""}}"#);
    let bytes = [&MAGIC[..], &frame(1, hostile.as_bytes())].concat();
    assert!(bytes.len() > 540_000);
    let (code, message) = last_refusal(&job.address, &bytes);
    assert_eq!(code, ErrorCode::Malformed);
    assert!(
        message.len() <= protocol::ErrorMessage::MAX_LEN,
        "{}",
        message.len()
    );
    assert_still_serves(&mut job, &baseline, 0).await;
    assert_stops_cleanly(&mut job);
}

/// Issue 16: after the handshake, a view change whose width is a string of
/// a million digits did the same.
#[tokio::test(flavor = "current_thread")]
async fn an_authenticated_frame_of_a_million_digits_is_refused_small() {
    let _alone = one_job_at_a_time();
    let mut job = start_job(&[]);
    let baseline = baseline(&job).await;
    let digits = "9".repeat(1_000_000);
    let json = serde_json::to_string(&baseline.view).unwrap();
    let hostile = json.replacen("\"width\":256", &format!("\"width\":\"{digits}\""), 1);
    assert!(hostile.len() > 1_000_000 && hostile.len() < protocol::MAX_FRAME_LEN);
    let payload = format!(r#"{{"view":{hostile}}}"#);
    let bytes = [
        hello(PROTOCOL_VERSION, &job.token()),
        frame(3, payload.as_bytes()),
    ]
    .concat();
    let (code, message) = last_refusal(&job.address, &bytes);
    assert_eq!(code, ErrorCode::Malformed);
    assert!(
        message.len() <= protocol::ErrorMessage::MAX_LEN,
        "{}",
        message.len()
    );
    assert_still_serves(&mut job, &baseline, 0).await;
    assert_stops_cleanly(&mut job);
}

/// Issue 16: 64 idle connections, re-opened every 5 s, locked every viewer
/// out: a viewer's place was taken at accept. Now connections in their
/// handshake are bounded apart, the oldest evicted for a new one.
#[tokio::test(flavor = "current_thread")]
async fn idle_connections_reopened_do_not_lock_viewers_out() {
    let _alone = one_job_at_a_time();
    let mut job = start_job(&["--handshake-timeout", "5"]);
    let baseline = baseline(&job).await;
    let address = job.address.clone();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    // As in the issue: 64 idle connections, those closed re-opened every 5 s.
    let flood = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let mut idle: Vec<TcpStream> = Vec::new();
            let mut opened = 0;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                idle.retain(|stream| {
                    stream.set_nonblocking(true).unwrap();
                    let read = (&*stream).read(&mut [0u8; 1]);
                    matches!(read, Err(e) if e.kind() == std::io::ErrorKind::WouldBlock)
                });
                while idle.len() < 64 {
                    match TcpStream::connect(&address) {
                        Ok(stream) => idle.push(stream),
                        Err(_) => break,
                    }
                    opened += 1;
                }
                for _ in 0..50 {
                    if stop.load(std::sync::atomic::Ordering::Relaxed) {
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(100));
                }
            }
            opened
        })
    };
    std::thread::sleep(Duration::from_secs(1));
    // Viewers come and go while the flood holds its connections, across
    // two of its re-openings.
    for _ in 0..12 {
        std::thread::sleep(Duration::from_millis(700));
        let started = Instant::now();
        let good = connect(&job.address, &job.token(), TIMEOUT).await;
        assert!(good.is_ok(), "{:?}", good.err());
        assert!(
            started.elapsed() < Duration::from_secs(2),
            "{:?}",
            started.elapsed()
        );
    }
    assert_still_serves(&mut job, &baseline, 0).await;
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let opened = flood.join().unwrap();
    assert!(
        opened >= 128,
        "the flood re-opened its connections: {opened}"
    );
    assert_stops_cleanly(&mut job);
}

/// Issue 16: views `View::validate` passed and every rank failed on, which
/// aborted the job: `up` along the viewing direction, zero or 1e-300, an
/// eye 1e300 away. Each is now refused by name.
#[tokio::test(flavor = "current_thread")]
async fn views_no_rank_can_render_are_refused_by_name() {
    let _alone = one_job_at_a_time();
    let mut job = start_job(&[]);
    let baseline = baseline(&job).await;
    let eye = [2.0, 1.5, 2.5];
    let along = [0.5 - eye[0], 0.5 - eye[1], 0.5 - eye[2]];
    let cases: [(&str, [f64; 3], [f64; 3], &str); 4] = [
        ("up along the viewing direction", eye, along, "parallel"),
        ("up zero", eye, [0.0; 3], "up vector"),
        ("up 1e-300", eye, [0.0, 1e-300, 0.0], "up vector"),
        (
            "eye 1e300 away",
            [1e300, 1e300, 1e300],
            [0.0, 1.0, 0.0],
            "beyond",
        ),
    ];
    for (name, eye, up, words) in cases {
        let mut bad = view(eye, 64);
        bad.camera.up = up;
        let bytes = [
            hello(PROTOCOL_VERSION, &job.token()),
            view_change(bad, None),
        ]
        .concat();
        let (code, message) = last_refusal(&job.address, &bytes);
        assert_eq!(code, ErrorCode::BadView, "{name}: {message}");
        assert!(message.contains(words), "{name}: {message}");
    }
    assert_still_serves(&mut job, &baseline, 0).await;
    assert_stops_cleanly(&mut job);
}

/// Issue 16: one client sending view changes as fast as it can grew the
/// relay to 3.6 GB (an unbounded queue), a good viewer then timed out and
/// SIGTERM took 89 s. Now only the newest pending change counts.
#[tokio::test(flavor = "current_thread")]
async fn a_flood_of_view_changes_leaves_the_relay_small_and_serving() {
    let _alone = one_job_at_a_time();
    let mut job = start_job(&[]);
    let baseline = baseline(&job).await;
    // A burst of 1000 changes of eight sizes, over and over.
    let burst: Vec<u8> = (0..1000u32)
        .flat_map(|k| {
            let eye = [2.0, 1.5, 2.5 + k as f64 * 1e-3];
            view_change(view(eye, 32 + (k % 8) * 32), None)
        })
        .collect();
    let mut flood = TcpStream::connect(&job.address).unwrap();
    flood
        .write_all(&hello(PROTOCOL_VERSION, &job.token()))
        .unwrap();
    let writer = {
        let mut flood = flood.try_clone().unwrap();
        std::thread::spawn(move || {
            let deadline = Instant::now() + Duration::from_secs(10);
            let mut sent = 0u64;
            while Instant::now() < deadline && flood.write_all(&burst).is_ok() {
                sent += 1000;
            }
            sent
        })
    };
    // The relay's answers are read and dropped, so it never stalls on us.
    let reader = {
        let mut flood = flood.try_clone().unwrap();
        std::thread::spawn(move || {
            let _ = flood.set_read_timeout(Some(Duration::from_secs(15)));
            std::io::copy(&mut flood, &mut std::io::sink()).unwrap_or(0)
        })
    };
    let mut peak = 0;
    while !writer.is_finished() {
        peak = peak.max(relay_rss_kib(&job));
        std::thread::sleep(Duration::from_millis(100));
    }
    let sent = writer.join().unwrap();
    assert!(sent >= 20_000, "only {sent} view changes sent in 10 s");
    eprintln!(
        "{sent} view changes in 10 s; relay RSS {} KiB before, {peak} KiB at most",
        baseline.rss_kib
    );
    let _ = flood.shutdown(std::net::Shutdown::Both);
    let _ = reader.join();
    assert_still_serves(&mut job, &baseline, peak).await;
    assert_stops_cleanly(&mut job);
}

/// Issue 16: the largest image the relay allowed (16384²) was not safe to
/// serve (8192² took 2.2 GB per process and blocked the MPI thread 95 s).
/// Now the relay's `--max-pixels` (default 4096²) refuses it by name, and
/// a stop while the largest allowed size is being set up is clean.
#[tokio::test(flavor = "current_thread")]
async fn images_over_the_relay_limit_are_refused_and_a_stop_at_the_largest_is_clean() {
    let _alone = one_job_at_a_time();
    let mut job = start_job(&[]);
    let baseline = baseline(&job).await;
    for side in [8192, 16384] {
        let bytes = [
            hello(PROTOCOL_VERSION, &job.token()),
            view_change(view([2.0, 1.5, 2.5], side), None),
        ]
        .concat();
        let (code, message) = last_refusal(&job.address, &bytes);
        assert_eq!(code, ErrorCode::BadView, "{message}");
        assert!(message.contains("--max-pixels"), "{message}");
    }
    assert_still_serves(&mut job, &baseline, 0).await;
    // 4096² is allowed: its order is being resolved (seconds) when the
    // stop comes, and the ranks may be building theirs.
    let mut big = connect(&job.address, &job.token(), TIMEOUT).await.unwrap();
    big.send_view(view([2.0, 1.5, 2.5], 4096)).await.unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    assert_stops_cleanly(&mut job);
}

/// Issue 16: nothing bounded one frame's cost: 256 control points, step
/// 1e-5, sampled, saturation 1 at 2048² runs about 11 hours, for every
/// viewer. Now refused by the relay's budget, by name.
#[tokio::test(flavor = "current_thread")]
async fn a_frame_over_the_cost_budget_is_refused_by_name() {
    let _alone = one_job_at_a_time();
    let mut job = start_job(&[]);
    let baseline = baseline(&job).await;
    let mut rendering = Rendering::default();
    rendering.shading.mode = Mode::Volume;
    rendering.shading.method = Method::Sampled;
    rendering.shading.step = 1e-5;
    rendering.shading.saturation = 1.0;
    rendering.shading.transfer = (0..256)
        .map(|k| ControlPoint {
            value: k as f64 / 255.0,
            color: [0.5; 3],
            density: 1.0,
        })
        .collect();
    rendering.validate().expect("every rank could render it");
    let cases = [
        (2048, 1e-5, "--max-ray-samples"),
        (2048, 1e-4, "--max-frame-samples"),
    ];
    for (side, step, flag) in cases {
        rendering.shading.step = step;
        let change = view_change(view([2.0, 1.5, 2.5], side), Some(rendering.clone()));
        let (code, message) = last_refusal(
            &job.address,
            &[hello(PROTOCOL_VERSION, &job.token()), change].concat(),
        );
        assert_eq!(code, ErrorCode::BadView, "{message}");
        assert!(message.contains(flag), "{message}");
    }
    assert_still_serves(&mut job, &baseline, 0).await;
    assert_stops_cleanly(&mut job);
}

/// Issue 16: 50 unauthenticated 400 KB Hellos added 19.5 MB to the relay's
/// log, which quoted them.
#[tokio::test(flavor = "current_thread")]
async fn hostile_input_is_not_copied_into_the_log() {
    let _alone = one_job_at_a_time();
    let mut job = start_job(&[]);
    let baseline = baseline(&job).await;
    let log_before = job.stderr().len();
    let filler = "A".repeat(400_000);
    let hostile = format!(r#"{{"protocol_version":"{filler}","token":"","client":""}}"#);
    let bytes = [&MAGIC[..], &frame(1, hostile.as_bytes())].concat();
    for _ in 0..50 {
        let (code, _) = last_refusal(&job.address, &bytes);
        assert_eq!(code, ErrorCode::Malformed);
    }
    let grown = job.stderr().len() - log_before;
    assert!(
        grown < 50 * 1024,
        "the log grew by {grown} bytes for 50 refusals"
    );
    assert_still_serves(&mut job, &baseline, 0).await;
    assert_stops_cleanly(&mut job);
}

/// The relay prints where its token is, not the token (job logs are read
/// by more people than the token should be).
#[tokio::test(flavor = "current_thread")]
async fn the_token_stays_out_of_the_job_log() {
    let _alone = one_job_at_a_time();
    let mut job = start_job(&[]);
    let token = job.token();
    assert!(!job.stdout().contains(&token) && !job.stderr().contains(&token));
    assert!(job.stdout().contains("token in "), "{}", job.stdout());
    assert_stops_cleanly(&mut job);
}

/// A small deterministic generator (xorshift*), so that a failing fuzz run
/// is replayed by its seed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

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

/// A viewer turned away because the relay is full (`busy`) says why and
/// tries again, and gets in once a place is free; it does not give up as
/// it does on a wrong token.
#[tokio::test(flavor = "current_thread")]
async fn a_viewer_refused_as_busy_retries_until_a_place_is_free() {
    let _alone = one_job_at_a_time();
    let mut job = start_job(&["--max-clients", "1"]);
    let holder = connect(&job.address, &job.token(), TIMEOUT).await.unwrap();
    let scratch = sparsecast_tests::Scratch::new();
    let output = scratch.path("frame.png");
    let viewer = sparsecast_tests::headless_command(&job, &["--timeout", "60"], &output, 90)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(2));
    drop(holder);
    let result = viewer.wait_with_output().unwrap();
    let said = String::from_utf8_lossy(&result.stdout);
    assert!(result.status.success(), "{said}");
    assert!(
        said.contains("at most 1 viewers") && said.contains("retrying"),
        "{said}"
    );
    assert!(sparsecast_tests::read_png(&output).is_ok());
    assert_stops_cleanly(&mut job);
}

/// Command-line values are input too: each bad one is refused by name
/// (exit 2 for the relay's, before MPI starts), never a panic.
#[test]
fn hostile_command_line_values_are_refused_by_name() {
    let run = |binary: &str, args: &[&str]| {
        let output = std::process::Command::new("timeout")
            .args(["-k", "5", "30"])
            .arg(sparsecast_tests::bin(binary))
            .args(args)
            .output()
            .unwrap();
        let said = String::from_utf8_lossy(&output.stderr).into_owned();
        assert!(!output.status.success(), "{binary} {args:?} was accepted");
        assert!(!said.contains("panicked"), "{binary} {args:?}: {said}");
        said
    };
    let headless = [
        "--headless",
        "--connect",
        "127.0.0.1:1",
        "--token",
        "x",
        "-o",
        "x.png",
    ];
    for timeout in ["1e300", "NaN", "0", "inf"] {
        let said = run("viewer", &[&headless[..], &["--timeout", timeout]].concat());
        assert!(said.contains("--timeout must be"), "{timeout}: {said}");
    }
    for (flag, value, words) in [
        ("--max-pixels", "0", "--max-pixels must be at least 1"),
        (
            "--max-pixels",
            "268435457",
            "over the protocol's largest image",
        ),
        (
            "--max-handshakes",
            "0",
            "--max-handshakes must be at least 1",
        ),
        (
            "--max-frame-samples",
            "0",
            "--max-frame-samples must be at least 1",
        ),
        (
            "--handshake-timeout",
            "1e300",
            "--handshake-timeout must be in",
        ),
    ] {
        let said = run("relay", &[flag, value]);
        assert!(said.contains(words), "{flag} {value}: {said}");
    }
}

/// A panic on one of the relay's async threads (not the MPI thread, which
/// alone may call MPI) still ends the whole job at once: the process
/// aborts, and mpirun ends the job when a rank dies by a signal.
#[test]
fn a_panic_off_the_relays_mpi_thread_ends_the_job_at_once() {
    let _alone = one_job_at_a_time();
    let mut job = start_job(&["--panic-on-connect"]);
    let started = Instant::now();
    let _ = TcpStream::connect(&job.address).unwrap();
    let status = job.wait_for_exit(Duration::from_secs(20)).unwrap();
    assert!(!status.success(), "{status}");
    assert!(
        started.elapsed() < Duration::from_secs(10),
        "{:?}",
        started.elapsed()
    );
    let said = job.stderr();
    assert!(said.contains("injected fault"), "{said}");
    assert!(said.contains("aborting the whole MPI job"), "{said}");
}
