//! The relay under pressure, real parts only: a crowd of connections, a
//! viewer killed and restarted again and again, a storm of view changes.
//!
//! Each test runs a whole job (relay, ranks, viewers) on the machine's few
//! cores and checks timings, so each takes the harness's one job slot
//! ([`one_job_at_a_time`]): side by side, the slow-client test's fast viewer
//! took 11 s on CI instead of 0.8 s.

mod common;

use common::after_attack::relay_rss_kib;
use common::{next, receive_frame, slow_scene, view, view_file, TIMEOUT};
use protocol::{Message, View};
use sparsecast_tests::{one_job_at_a_time, read_png, Image, Job, JobSpec, Scratch};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::os::unix::process::CommandExt;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use viewer::client::{connect, Reception};

#[tokio::test(flavor = "current_thread")]
async fn two_hundred_connections_at_once_leave_the_good_client_served() {
    let _alone = one_job_at_a_time();
    let mut job = Job::start(&JobSpec::default()).unwrap();
    let mut good = connect(&job.address, &job.token(), TIMEOUT).await.unwrap();
    // Half never finish the handshake, half send garbage; 64 viewers at most.
    let crowd: Vec<TcpStream> = (0..200)
        .map(|i| {
            let mut stream = TcpStream::connect(&job.address).unwrap();
            if i % 2 == 1 {
                let _ = stream.write_all(b"\x00\xffnot a sparsecast peer at all");
            }
            stream
        })
        .collect();
    let frame = receive_frame(&mut good, &mut Reception::default(), 0).await;
    assert_eq!((frame.width, frame.height), (256, 256));
    // The relay closes every one of them: at once (garbage, over the limit)
    // or when the 5 s handshake timeout runs out.
    let started = Instant::now();
    for (i, mut stream) in crowd.into_iter().enumerate() {
        stream
            .set_read_timeout(Some(Duration::from_secs(20)))
            .unwrap();
        let mut rest = Vec::new();
        stream
            .read_to_end(&mut rest)
            .unwrap_or_else(|e| panic!("connection {i} still open after the timeout: {e}"));
    }
    assert!(started.elapsed() < Duration::from_secs(20));
    // And the relay still takes new viewers.
    let mut late = connect(&job.address, &job.token(), TIMEOUT).await.unwrap();
    assert_eq!(
        receive_frame(&mut late, &mut Reception::default(), 0).await,
        frame
    );
    assert!(job.stop().unwrap().success(), "{}", job.stderr());
}

/// Runs the headless viewer binary, bounded by `timeout -k` in a process
/// group of its own; with `kill_mid_frame` the group is SIGKILLed at the
/// viewer's first progress line between 10 % and 100 %, and the function
/// returns whether that happened before the frame completed.
fn viewer_run(job: &Job, args: &[&str], output: &std::path::Path, kill_mid_frame: bool) -> bool {
    let mut child = spawn_viewer(job, args, output);
    let stdout = BufReader::new(child.stdout.take().unwrap());
    let mut killed_mid_frame = false;
    for line in stdout.lines() {
        let line = line.unwrap();
        let percent = line
            .strip_prefix("progress")
            .and_then(|rest| rest.trim().split('%').next())
            .and_then(|p| p.trim().parse::<f64>().ok());
        if kill_mid_frame && percent.is_some_and(|p| (10.0..100.0).contains(&p)) {
            // SIGKILL to `timeout` and the viewer: no goodbye to the relay.
            let group = format!("-{}", child.id());
            Command::new("kill")
                .args(["-KILL", "--", &group])
                .status()
                .unwrap();
            killed_mid_frame = true;
            break;
        }
    }
    let status = child.wait().unwrap();
    assert!(
        kill_mid_frame || status.success(),
        "viewer failed: {status}"
    );
    killed_mid_frame
}

/// The headless viewer binary on `job`, writing `output`, bounded by
/// `timeout -k` in a process group of its own, stdout piped.
fn spawn_viewer(job: &Job, args: &[&str], output: &std::path::Path) -> std::process::Child {
    // The runs write the same output again (--force: replace it).
    let args = [args, &["--force"]].concat();
    sparsecast_tests::headless_command(job, &args, output, 60)
        .stdout(Stdio::piped())
        .process_group(0)
        .spawn()
        .unwrap()
}

/// A client on a 100 KB/s link still ends with the complete frame, and a
/// fast client watching the same frame is not held up by it: the slow one
/// costs the relay a bounded write budget, not the ranks' throughput (that
/// is measured by scripts/bench-slow-client.sh, BENCHMARKS.md).
#[test]
fn a_client_reading_at_100_kb_per_s_gets_the_complete_frame_and_holds_up_no_one() {
    let _alone = one_job_at_a_time();
    let scratch = Scratch::new();
    // 512 x 512 pixels, about 1.07 MB on the wire: about 11 s at 100 KB/s.
    let scene = slow_scene(&scratch, 6, 512);
    let job = Job::start(&JobSpec {
        render_ranks: 2,
        relay_args: &["--scene", &scene],
        ..Default::default()
    })
    .unwrap();
    let (slow_png, fast_png) = (scratch.path("slow.png"), scratch.path("fast.png"));
    let mut slow = spawn_viewer(&job, &["--max-read-rate", "100000"], &slow_png);
    let started = Instant::now();
    let fast = sparsecast_tests::headless(&job, &[], &fast_png).unwrap();
    assert!(fast.status.success(), "{fast:?}");
    let fast_seconds = started.elapsed().as_secs_f64();
    assert!(
        slow.try_wait().unwrap().is_none(),
        "the slow client finished as fast as the fast one ({fast_seconds:.1} s): not slow"
    );
    assert!(slow.wait().unwrap().success());
    let slow_seconds = started.elapsed().as_secs_f64();
    assert!(slow_seconds > 5.0, "{slow_seconds} s for 1 MB at 100 KB/s");
    assert_eq!(read_png(&slow_png).unwrap(), read_png(&fast_png).unwrap());
}

#[test]
fn a_viewer_killed_mid_frame_and_restarted_twenty_times_ends_with_the_complete_frame() {
    let _alone = one_job_at_a_time();
    let scratch = Scratch::new();
    let scene = slow_scene(&scratch, 10, 128);
    let job = Job::start(&JobSpec {
        render_ranks: 2,
        relay_args: &["--scene", &scene],
        ..Default::default()
    })
    .unwrap();
    let views = [view([2.1, 1.5, 2.6], 128), view([-1.2, 1.8, 2.4], 128)];
    let view_files: Vec<String> = views
        .iter()
        .enumerate()
        .map(|(i, v)| view_file(&scratch, &format!("view{i}.json"), v))
        .collect();
    let mut reference: [Option<Image>; 2] = [None, None];
    let mut killed_mid_frame = 0;
    let out = scratch.path("frame.png");
    for round in 0..20 {
        let which = round % 2;
        // A viewer asks for the view (a new epoch) and dies mid-frame...
        if viewer_run(&job, &["--view", &view_files[which]], &out, true) {
            killed_mid_frame += 1;
        }
        // ...and a restarted one, asking for nothing, gets the whole frame.
        viewer_run(&job, &[], &out, false);
        let frame = read_png(&out).unwrap();
        assert_eq!((frame.width, frame.height), (128, 128), "round {round}");
        match &reference[which] {
            None => reference[which] = Some(frame),
            Some(expected) => assert!(&frame == expected, "round {round}: frame differs"),
        }
    }
    assert!(reference[0] != reference[1], "the two views look alike");
    assert!(
        killed_mid_frame >= 15,
        "only {killed_mid_frame} of 20 kills came before the frame was done"
    );
    let mut job = job;
    assert!(job.stop().unwrap().success(), "{}", job.stderr());
}

/// The storm's `k`-th view: an orbit around the cube.
fn storm_view(k: u32) -> View {
    let angle = k as f64 * 0.02;
    view([0.5 + 2.4 * angle.cos(), 1.5, 0.5 + 2.4 * angle.sin()], 128)
}

/// What one client was shown, checked message by message: everything of a
/// frame belongs to the newest epoch a frame start has told it of.
#[derive(Default)]
struct Shown {
    reception: Reception,
    newest: u64,
    /// Epochs of which the client was shown pixels.
    epochs_with_pixels: std::collections::BTreeSet<u64>,
}

impl Shown {
    fn take(&mut self, message: Message) -> viewer::client::Update {
        match &message {
            Message::FrameStart(start) => {
                assert!(start.epoch >= self.newest, "epochs went back");
                self.newest = start.epoch;
            }
            Message::Pixels(batch) => {
                assert_eq!(batch.epoch, self.newest, "a stale pixel batch");
                self.epochs_with_pixels.insert(batch.epoch);
            }
            Message::Progress(p) => assert_eq!(p.epoch, self.newest, "stale progress"),
            Message::FrameDone(done) => assert_eq!(done.epoch, self.newest, "a stale frame done"),
            _ => {}
        }
        self.reception.apply(message).unwrap()
    }

    fn image(&self) -> Image {
        let frame = self.reception.frame.as_ref().unwrap();
        Image {
            width: frame.start.view.width,
            height: frame.start.view.height,
            rgba: frame.rgba.clone(),
        }
    }
}

/// Sends `storm`'s views 50 a second while reading and checking every
/// message, until the frame of `last` is complete after the storm.
async fn follow(client: &mut viewer::client::Connection, storm: Vec<View>, last: View) -> Shown {
    let mut storm = storm.into_iter().peekable();
    let mut tick = tokio::time::interval(Duration::from_millis(20));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut shown = Shown::default();
    loop {
        tokio::select! {
            _ = tick.tick(), if storm.peek().is_some() => {
                client.send_view(storm.next().unwrap()).await.unwrap();
            }
            message = next(client) => {
                let update = shown.take(message);
                let frame = shown.reception.frame.as_ref().unwrap();
                if matches!(update, viewer::client::Update::Done(_))
                    && frame.start.view == last
                    && storm.peek().is_none()
                {
                    return shown;
                }
            }
        }
    }
}

#[tokio::test(flavor = "current_thread")]
async fn a_view_change_storm_never_shows_a_stale_pixel_and_ends_on_the_last_view() {
    let _alone = one_job_at_a_time();
    const CHANGES: u32 = 500; // 50 a second for 10 s
    let scratch = Scratch::new();
    let scene = slow_scene(&scratch, 10, 128);
    // Batches leave a rank 5 ms after their first pixel, well inside the
    // storm's 20 ms between views, so that most overtaken frames show
    // pixels. At the default 20 ms the two clocks race: on a quiet fast
    // machine as few as 4 of 500 frames showed any.
    let mut job = Job::start(&JobSpec {
        render_ranks: 2,
        render_args: &["--batch-ms", "5"],
        relay_args: &["--scene", &scene],
    })
    .unwrap();
    let mut storm = connect(&job.address, &job.token(), TIMEOUT).await.unwrap();
    let mut watcher = connect(&job.address, &job.token(), TIMEOUT).await.unwrap();
    let rss_before = relay_rss_kib(&job);
    let peak_rss = std::cell::Cell::new(rss_before);
    let views: Vec<View> = (0..CHANGES).map(storm_view).collect();
    let last = storm_view(CHANGES - 1);
    // Both clients read along, each checked, until the last view's frame
    // is complete; the relay's memory is sampled meanwhile.
    let clients = async {
        tokio::join!(
            follow(&mut storm, views, last),
            follow(&mut watcher, Vec::new(), last)
        )
    };
    let sample_memory = async {
        loop {
            peak_rss.set(peak_rss.get().max(relay_rss_kib(&job)));
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    };
    let settle = async {
        tokio::select! {
            shown = clients => shown,
            _ = sample_memory => unreachable!(),
        }
    };
    let (stormer, mut watched) = tokio::time::timeout(Duration::from_secs(60), settle)
        .await
        .expect("no settled frame after the storm");
    for shown in [&stormer, &watched] {
        assert!(
            shown.newest >= CHANGES as u64 - 1,
            "ended on epoch {}",
            shown.newest
        );
        // Frames overtaken mid-way were shown too, so the check had work.
        let epochs = shown.epochs_with_pixels.len();
        eprintln!("epochs with pixels shown: {epochs} of {CHANGES}");
        // Here every frame shows pixels; a tenth leaves room for a loaded
        // machine.
        assert!(
            epochs > CHANGES as usize / 10,
            "pixels of only {epochs} epochs shown"
        );
    }
    let settled = watched.image();
    assert!(stormer.image() == settled, "the two clients settled apart");
    // It equals a fresh render of the last view.
    storm.send_view(last).await.unwrap();
    let newest = watched.newest;
    let fresh = receive_frame(&mut watcher, &mut watched.reception, newest + 1).await;
    assert!(
        settled == fresh,
        "the storm's last frame differs from a fresh one"
    );
    // One frame of 128 x 128 and a few buffers: far below 64 MiB of growth.
    let peak_rss = peak_rss.get();
    assert!(
        peak_rss < rss_before + 64 * 1024,
        "relay memory grew from {rss_before} KiB to {peak_rss} KiB"
    );
    assert!(job.stop().unwrap().success(), "{}", job.stderr());
}
