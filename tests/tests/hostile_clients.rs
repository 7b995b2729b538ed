//! The relay against attackers, over real sockets, with the real MPI job
//! behind it: each attack of issue 16 as its own test (the fuzzer is in
//! `fuzzed_sessions.rs`). After each, the job is alive, a good client gets a
//! correct frame (the same image as before the attack), and the relay's
//! memory stayed within its bound (`common::after_attack`).
//!
//! Every test runs a whole job and some check wall-clock bounds, so each
//! takes the harness's one job slot for its whole run.

mod common;

use common::after_attack::{
    after_hello, assert_refused, assert_still_serves, assert_stops_cleanly, assert_survived,
    baseline, frame, relay_rss_kib, start_job, view_change,
};
use common::{hello, view, TIMEOUT};
use protocol::frame::MAGIC;
use protocol::rendering::{ControlPoint, Method, Mode};
use protocol::{ErrorCode, Rendering, View, PROTOCOL_VERSION};
use sparsecast_tests::one_job_at_a_time;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use viewer::client::connect;

/// Issue 16: a Hello whose `protocol_version` is 270000 escaped quotes
/// made a refusal over the frame limit, and the relay's encoder panicked,
/// which ends the MPI job. Before authenticating.
#[tokio::test(flavor = "current_thread")]
async fn a_hello_whose_quoted_refusal_would_exceed_a_frame_is_refused_small() {
    let _alone = one_job_at_a_time();
    let job = start_job(&[]);
    let baseline = baseline(&job).await;
    let quotes = "\\\"".repeat(270_000);
    let hostile = format!(r#"{{"protocol_version":"{quotes}","token":"","client":""}}"#);
    let bytes = [&MAGIC[..], &frame(1, hostile.as_bytes())].concat();
    assert!(bytes.len() > 540_000);
    assert_refused(&job, &bytes, ErrorCode::Malformed, &[]);
    assert_survived(job, &baseline, 0).await;
}

/// Issue 16: after the handshake, a view change whose width is a string of
/// a million digits did the same.
#[tokio::test(flavor = "current_thread")]
async fn an_authenticated_frame_of_a_million_digits_is_refused_small() {
    let _alone = one_job_at_a_time();
    let job = start_job(&[]);
    let baseline = baseline(&job).await;
    let digits = "9".repeat(1_000_000);
    let json = serde_json::to_string(&baseline.view).unwrap();
    let hostile = json.replacen("\"width\":256", &format!("\"width\":\"{digits}\""), 1);
    assert!(hostile.len() > 1_000_000 && hostile.len() < protocol::MAX_FRAME_LEN);
    let payload = format!(r#"{{"view":{hostile}}}"#);
    let bytes = after_hello(&job, &frame(3, payload.as_bytes()));
    assert_refused(&job, &bytes, ErrorCode::Malformed, &[]);
    assert_survived(job, &baseline, 0).await;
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
    let stop = Arc::new(AtomicBool::new(false));
    let opened = Arc::new(AtomicUsize::new(0));
    // As in the issue: 64 idle connections, each one the relay closes
    // re-opened (it closes them after the 5 s handshake timeout, so they
    // come back every 5 s). Looking every 100 ms keeps the flood from
    // missing a closing by a hair and waiting another round.
    let flood = {
        let (stop, opened) = (stop.clone(), opened.clone());
        std::thread::spawn(move || {
            let mut idle: Vec<TcpStream> = Vec::new();
            while !stop.load(Ordering::Relaxed) {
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
                    opened.fetch_add(1, Ordering::Relaxed);
                }
                std::thread::sleep(Duration::from_millis(100));
            }
        })
    };
    std::thread::sleep(Duration::from_secs(1));
    // Viewers come and go while the flood holds its connections, until it
    // has re-opened all of them at least once (a loaded machine may take
    // longer than 12 viewers' time for that).
    let (mut viewers, mut first_tries) = (0, 0);
    while viewers < 12 || opened.load(Ordering::Relaxed) < 128 {
        assert!(
            viewers < 40,
            "the flood re-opened only {} connections in 40 viewers' time",
            opened.load(Ordering::Relaxed)
        );
        std::thread::sleep(Duration::from_millis(700));
        let (waited, tries) = connect_as_the_viewer_does(&job.address, &job.token()).await;
        assert!(waited < Duration::from_secs(2), "{waited:?}, {tries} tries");
        first_tries += usize::from(tries == 1);
        viewers += 1;
    }
    // A connection can lose its place to a burst of the flood's that
    // arrives before the relay has read its hello (seen once in CI); the
    // viewer then tries again. Locked out, no first try would succeed.
    assert!(
        2 * first_tries >= viewers,
        "only {first_tries} of {viewers} viewers got in at their first try"
    );
    assert_still_serves(&mut job, &baseline, 0).await;
    stop.store(true, Ordering::Relaxed);
    flood.join().unwrap();
    assert_stops_cleanly(&mut job);
}

/// Connects as the window and the headless viewer do: a refusal that may
/// pass later, or a cut connection, is tried again after 250 ms, doubling.
/// Returns the time it took and the number of tries.
async fn connect_as_the_viewer_does(address: &str, token: &str) -> (Duration, u32) {
    let (started, mut backoff) = (Instant::now(), Duration::from_millis(250));
    for tries in 1.. {
        let error = match connect(address, token, TIMEOUT).await {
            Ok(_) => return (started.elapsed(), tries),
            Err(error) => error,
        };
        let may_pass = match error.downcast_ref::<viewer::client::Refused>() {
            Some(refused) => refused.may_pass_later(),
            None => !error.is::<viewer::client::BadMessage>(),
        };
        assert!(may_pass && tries < 8, "try {tries}: {error:#}");
        tokio::time::sleep(backoff).await;
        backoff *= 2;
    }
    unreachable!("the loop returns or fails")
}

/// Issue 16: views `View::validate` passed and every rank failed on, which
/// aborted the job: `up` along the viewing direction, zero or 1e-300, an
/// eye 1e300 away. Each is now refused by name.
#[tokio::test(flavor = "current_thread")]
async fn views_no_rank_can_render_are_refused_by_name() {
    let _alone = one_job_at_a_time();
    let job = start_job(&[]);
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
        let message = assert_refused(
            &job,
            &after_hello(&job, &view_change(bad, None)),
            ErrorCode::BadView,
            &[words],
        );
        eprintln!("{name}: {message}");
    }
    assert_survived(job, &baseline, 0).await;
}

/// Issue 16: one client sending view changes as fast as it can grew the
/// relay to 3.6 GB (an unbounded queue), a good viewer then timed out and
/// SIGTERM took 89 s. Now only the newest pending change counts.
#[tokio::test(flavor = "current_thread")]
async fn a_flood_of_view_changes_leaves_the_relay_small_and_serving() {
    let _alone = one_job_at_a_time();
    let job = start_job(&[]);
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
    // The relay closes once it has read, and handled, all we sent.
    let _ = flood.shutdown(std::net::Shutdown::Write);
    let _ = reader.join();
    assert_survived(job, &baseline, peak).await;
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
        let change = view_change(view([2.0, 1.5, 2.5], side), None);
        let bytes = after_hello(&job, &change);
        assert_refused(&job, &bytes, ErrorCode::BadView, &["--max-pixels"]);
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
    let job = start_job(&[]);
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
        assert_refused(
            &job,
            &after_hello(&job, &change),
            ErrorCode::BadView,
            &[flag],
        );
    }
    assert_survived(job, &baseline, 0).await;
}

/// Issue 16: 50 unauthenticated 400 KB Hellos added 19.5 MB to the relay's
/// log, which quoted them.
#[tokio::test(flavor = "current_thread")]
async fn hostile_input_is_not_copied_into_the_log() {
    let _alone = one_job_at_a_time();
    let job = start_job(&[]);
    let baseline = baseline(&job).await;
    let log_before = job.stderr().len();
    let filler = "A".repeat(400_000);
    let hostile = format!(r#"{{"protocol_version":"{filler}","token":"","client":""}}"#);
    let bytes = [&MAGIC[..], &frame(1, hostile.as_bytes())].concat();
    for _ in 0..50 {
        assert_refused(&job, &bytes, ErrorCode::Malformed, &[]);
    }
    let grown = job.stderr().len() - log_before;
    assert!(
        grown < 50 * 1024,
        "the log grew by {grown} bytes for 50 refusals"
    );
    assert_survived(job, &baseline, 0).await;
}

/// The relay prints where its token is, not the token (job logs are read
/// by more people than the token should be).
#[tokio::test(flavor = "current_thread")]
async fn the_token_stays_out_of_the_job_log() {
    let _alone = one_job_at_a_time();
    let mut job = start_job(&[]);
    let token = job.token();
    // The relay writes its endpoint file before it has printed everything
    // it prints at start: wait for the line that names the token's file.
    let deadline = Instant::now() + Duration::from_secs(20);
    while !job.stdout().contains("token in ") && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(job.stdout().contains("token in "), "{}", job.stdout());
    assert!(!job.stdout().contains(&token) && !job.stderr().contains(&token));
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
    let window = ["--connect", "127.0.0.1:1", "--token", "x"];
    for mode in ["sideways", "", "XRAY", "x ray", "iso\n"] {
        let said = run("viewer", &[&window[..], &["--mode", mode]].concat());
        assert!(
            said.contains("the modes are xray, mip, volume, iso"),
            "{mode:?}: {said}"
        );
    }
    // Headless formats exclude each other; --received-only is headless's.
    let both_formats = [&headless[..], &["--float", "--values"]].concat();
    assert!(run("viewer", &both_formats).contains("cannot be used with"));
    let windowed_holes = [&window[..], &["--received-only"]].concat();
    assert!(run("viewer", &windowed_holes).contains("--headless"));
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
            "--max-handshakes-per-peer",
            "0",
            "--max-handshakes-per-peer must be at least 1",
        ),
        ("--max-clients", "0", "--max-clients must be at least 1"),
        (
            "--max-ray-samples",
            "0",
            "--max-ray-samples must be at least 1",
        ),
        ("--max-pixels", "-1", "unexpected argument '-1'"),
        ("--max-pixels", "1e99", "invalid value '1e99'"),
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

/// Issue 31: two clients asking for new 4096-wide sizes made a third
/// viewer's 64² change wait 45 s: every new size's order was resolved one
/// at a time, in one queue. Now a client's newest change replaces its own
/// older waiting one, and small sizes never queue behind large ones: the
/// small client's frame starts within seconds (a 4096² resolution alone
/// takes longer than the bound here).
#[tokio::test(flavor = "current_thread")]
async fn a_small_new_size_starts_within_seconds_while_two_clients_ask_for_large_ones() {
    let _alone = one_job_at_a_time();
    let mut job = start_job(&[]);
    let baseline = baseline(&job).await;
    let mut small = connect(&job.address, &job.token(), TIMEOUT).await.unwrap();
    // Each large client sends new 4096-wide sizes, one after another.
    let large: Vec<TcpStream> = (0..2u32)
        .map(|client| {
            let mut stream = TcpStream::connect(&job.address).unwrap();
            let mut bytes = hello(PROTOCOL_VERSION, &job.token());
            for k in 0..4 {
                let mut view = baseline.view;
                (view.width, view.height) = (4096, 4000 - 10 * client - k);
                bytes.extend(view_change(view, None));
            }
            stream.write_all(&bytes).unwrap();
            stream
        })
        .collect();
    // Their first resolutions are under way.
    tokio::time::sleep(Duration::from_millis(500)).await;
    let mut wanted = baseline.view;
    (wanted.width, wanted.height) = (64, 64);
    let asked = Instant::now();
    small.send_view(wanted).await.unwrap();
    let epoch = frame_of(&mut small, wanted, Duration::from_secs(30)).await;
    let waited = asked.elapsed();
    eprintln!("the 64² frame started {waited:?} after it was asked for");
    assert!(
        waited < Duration::from_secs(4),
        "the 64² frame started {waited:?} after it was asked for"
    );
    // A malformed frame ends each large client at once, its waiting sizes
    // with it (closing would still submit its last one).
    for mut stream in large {
        let _ = stream.write_all(&frame(250, b"end"));
    }
    // Still serving (a 4096² resolution is allowed its memory, so not
    // assert_still_serves): the small view again, to its end.
    small.send_view(wanted).await.unwrap();
    let again = frame_of(&mut small, wanted, TIMEOUT).await;
    assert!(again > epoch);
    loop {
        match common::next(&mut small).await {
            protocol::Message::FrameDone(done) if done.epoch == again => break,
            protocol::Message::FrameStart(start) => panic!("replaced by {:?}", start.view),
            _ => {}
        }
    }
    assert_stops_cleanly(&mut job);
}

/// Reads until a frame of `view` starts (within `limit`): its epoch.
async fn frame_of(connection: &mut viewer::client::Connection, view: View, limit: Duration) -> u64 {
    let start = Instant::now();
    loop {
        if let protocol::Message::FrameStart(frame) = common::next(connection).await {
            if frame.view == view {
                return frame.epoch;
            }
        }
        assert!(
            start.elapsed() < limit,
            "no frame of {view:?} within {limit:?}"
        );
    }
}

/// Issue 31: a too-costly sampled frame of a new size was refused only
/// after its pixel order was resolved (28 s at 4096²). The budget is
/// checked first: refused at once, by name.
#[tokio::test(flavor = "current_thread")]
async fn a_too_costly_frame_of_a_new_size_is_refused_before_its_order_is_resolved() {
    let _alone = one_job_at_a_time();
    let job = start_job(&[]);
    let baseline = baseline(&job).await;
    let mut rendering = Rendering::default();
    rendering.shading.method = Method::Sampled;
    rendering.shading.step = 1e-4;
    let mut view = baseline.view;
    (view.width, view.height) = (4096, 4093);
    let asked = Instant::now();
    let change = view_change(view, Some(rendering));
    let refusal = assert_refused(
        &job,
        &after_hello(&job, &change),
        ErrorCode::BadView,
        &["--max-frame-samples"],
    );
    let waited = asked.elapsed();
    eprintln!("refused after {waited:?}");
    assert!(
        waited < Duration::from_secs(2),
        "refused after {waited:?}: {refusal}"
    );
    assert_survived(job, &baseline, 0).await;
}
