//! The relay against real clients over real sockets: good ones, bad ones
//! and view changes, with the MPI job behind it.
//!
//! Each test runs a whole job and checks timings, so each takes the
//! harness's one job slot ([`one_job_at_a_time`]) for its whole run.

mod common;

use common::{
    exchange, hello, next, read_until_closed, receive_frame, refusal, slow_scene, view, TIMEOUT,
};
use protocol::frame::MAGIC;
use protocol::{Camera, ErrorCode, Message, View, PROTOCOL_VERSION};
use sparsecast_tests::{digest, one_job_at_a_time, Image, Job, JobSpec, Scratch};
use std::time::{Duration, Instant};
use viewer::client::{connect, Reception, Update};

/// MAGIC followed by `rest`.
fn after_magic(rest: &[u8]) -> Vec<u8> {
    [&MAGIC[..], rest].concat()
}

#[tokio::test(flavor = "current_thread")]
async fn bad_clients_get_clear_errors_while_a_good_client_is_served() {
    let _alone = one_job_at_a_time();
    let mut job = Job::start(&JobSpec {
        relay_args: &["--handshake-timeout", "2"],
        ..Default::default()
    })
    .unwrap();
    let mut good = connect(&job.address, &job.token(), TIMEOUT).await.unwrap();
    let token = job.token();
    let good_hello = hello(PROTOCOL_VERSION, &token);
    let mut wrong_magic = good_hello.clone();
    wrong_magic[7] ^= 0x20; // "SPRSCASt"
    let mut unknown_after_hello = good_hello.clone();
    unknown_after_hello.extend_from_slice(&[0, 0, 0, 1, 200]);
    let version_message = format!("version {}", PROTOCOL_VERSION + 98);
    // (bytes sent, then the write side closed; code; words the message has)
    let cases: [(&str, Vec<u8>, ErrorCode, &[&str]); 8] = [
        (
            "garbage bytes",
            b"GET / HTTP/1.1\r\nHost: x\r\n\r\n".to_vec(),
            ErrorCode::BadMagic,
            &["not a sparsecast peer"],
        ),
        (
            "wrong magic",
            wrong_magic,
            ErrorCode::BadMagic,
            &["magic bytes"],
        ),
        (
            "wrong version",
            hello(PROTOCOL_VERSION + 98, &token),
            ErrorCode::VersionMismatch,
            &[&version_message, "update the relay"],
        ),
        (
            "wrong token",
            hello(PROTOCOL_VERSION, "not-the-token"),
            ErrorCode::BadToken,
            &["wrong token"],
        ),
        (
            "oversize length",
            after_magic(&[0xff, 0xff, 0xff, 0xff, 1]),
            ErrorCode::Malformed,
            &["4294967295 bytes exceeds the limit"],
        ),
        (
            "truncated frame",
            after_magic(&[0, 0, 0, 100, 1, b'{']),
            ErrorCode::Malformed,
            &["closed in the middle of a frame"],
        ),
        (
            "unknown message kind",
            after_magic(&[0, 0, 0, 3, 200, 1, 2]),
            ErrorCode::Malformed,
            &["unknown message kind 200"],
        ),
        (
            "unknown message kind after the handshake",
            unknown_after_hello,
            ErrorCode::Malformed,
            &["unknown message kind 200"],
        ),
    ];
    for (case, bytes, code, words) in cases {
        let messages = exchange(&job.address, &bytes);
        let Some(Message::Error(error)) = messages.last() else {
            panic!("{case}: no error before the close: {messages:?}");
        };
        assert_eq!(error.code, code, "{case}: {}", error.message);
        for word in words {
            assert!(error.message.contains(word), "{case}: {}", error.message);
        }
    }

    // A handshake that never finishes is closed when its time is up.
    let started = Instant::now();
    let mut silent = std::net::TcpStream::connect(&job.address).unwrap();
    std::io::Write::write_all(&mut silent, &MAGIC[..4]).unwrap();
    let (code, message) = refusal(&read_until_closed(silent));
    assert_eq!(code, ErrorCode::HandshakeTimeout, "{message}");
    assert!(message.contains("no valid hello within 2s"), "{message}");
    assert!(started.elapsed() < Duration::from_secs(10));

    // A rendering no rank could do is refused by name, before any rank
    // sees it; the job goes on.
    let mut careless = connect(&job.address, &job.token(), TIMEOUT).await.unwrap();
    let mut rendering = protocol::Rendering::default();
    rendering.shading.mode = protocol::rendering::Mode::Volume;
    let change = protocol::ViewChange {
        view: view([2.0, 1.0, 2.0], 64),
        rendering: Some(rendering),
    };
    careless.send_change(change).await.unwrap();
    let message = loop {
        if let Message::Error(error) = next(&mut careless).await {
            assert_eq!(error.code, ErrorCode::BadView);
            break error.message;
        }
    };
    assert!(
        message.contains("rendering refused: shading.transfer is empty"),
        "{message}"
    );

    let frame = receive_frame(&mut good, &mut Reception::default(), 0).await;
    assert_eq!((frame.width, frame.height), (256, 256));
    assert!(job.stop().unwrap().success(), "{}", job.stderr());
}

/// The side of the first frame of the mid-frame test: the built-in scene
/// (level 6, so the new view's pixels are the snapshot's) at this size takes
/// seconds to render, long enough to be surely interrupted.
const MID_FRAME_SIDE: u32 = 1024;

#[tokio::test(flavor = "current_thread")]
async fn a_view_change_mid_frame_yields_the_new_view_with_no_old_pixel() {
    let _alone = one_job_at_a_time();
    let scratch = Scratch::new();
    let scene = slow_scene(&scratch, 6, MID_FRAME_SIDE);
    let mut job = Job::start(&JobSpec {
        relay_args: &["--scene", &scene],
        ..Default::default()
    })
    .unwrap();
    let mut client = connect(&job.address, &job.token(), TIMEOUT).await.unwrap();
    let mut reception = Reception::default();
    // Let the first frame get under way, but not finish: the relay's
    // progress counts what the ranks have delivered to it, not only what
    // this client was sent, so it shows that the ranks are still at work.
    let mut last_old_progress = loop {
        let message = next(&mut client).await;
        let seen = match &message {
            Message::Progress(p) if p.done * 50 > p.total => Some(p.clone()),
            Message::FrameDone(_) => {
                panic!("the first frame finished before the test could interrupt it")
            }
            _ => None,
        };
        reception.apply(message).unwrap();
        if let Some(progress) = seen {
            break (progress, Instant::now());
        }
    };
    let old_epoch = reception.frame.as_ref().unwrap().epoch();
    let delivered = |p: &protocol::Progress| p.rank_done.iter().sum::<u64>();
    let (first, _) = &last_old_progress;
    assert!(
        delivered(first) < first.total,
        "the ranks had delivered {} of {} pixels before the view change: make the scene slower",
        delivered(first),
        first.total
    );
    let new_view = View {
        camera: Camera {
            eye: [0.5, 3.0, 0.6],
            target: [0.5, 0.5, 0.5],
            up: [0.0, 0.0, 1.0],
            vertical_fov_deg: 30.0,
            orthographic_height: None,
        },
        width: 96,
        height: 80,
        pixel_format: Default::default(),
    };
    client.send_view(new_view).await.unwrap();

    // Until the new frame starts, the old one's messages may still come,
    // but never its end; every message after the new frame start must
    // belong to the new epoch.
    let mut new_epoch = None;
    loop {
        let message = next(&mut client).await;
        match (&message, new_epoch) {
            (Message::FrameStart(start), None) => {
                assert_eq!(start.view, new_view);
                assert!(start.epoch > old_epoch);
                new_epoch = Some(start.epoch);
                // The old frame was still being rendered when the relay
                // last reported it, and the ranks' own pace says it would
                // have taken them longer to finish than the switch took.
                let (progress, seen_at) = &last_old_progress;
                let missing = progress.total - delivered(progress);
                assert!(
                    missing > 0,
                    "the old frame was complete at the relay before the switch"
                );
                let switch = seen_at.elapsed().as_secs_f64();
                let needed = missing as f64 / progress.rays_per_second;
                assert!(
                    needed > 2.0 * switch,
                    "the ranks could have finished the old frame ({missing} pixels at \
                     {:.0} rays/s, {needed:.2} s) in the {switch:.2} s the switch took: \
                     make the scene slower",
                    progress.rays_per_second
                );
            }
            (Message::FrameStart(start), Some(_)) => {
                panic!(
                    "a second frame start (epoch {}) for one view change",
                    start.epoch
                )
            }
            (Message::Progress(p), None) => {
                assert_eq!(p.epoch, old_epoch);
                last_old_progress = (p.clone(), Instant::now());
            }
            (Message::FrameDone(done), None) => panic!(
                "the old frame (epoch {}) completed before the new one started: the change \
                 did not come mid-frame",
                done.epoch
            ),
            (Message::Pixels(batch), Some(epoch)) => {
                assert_eq!(batch.epoch, epoch, "a stale pixel batch")
            }
            (Message::Progress(p), Some(epoch)) => assert_eq!(p.epoch, epoch),
            (Message::FrameDone(done), Some(epoch)) => assert_eq!(done.epoch, epoch),
            _ => {}
        }
        if let Update::Done(_) = reception.apply(message).unwrap() {
            break;
        }
    }
    let frame = reception.frame.as_ref().unwrap();
    assert_eq!(frame.start.view, new_view);
    let interrupted = Image {
        width: 96,
        height: 80,
        rgba: frame.rgba.clone(),
    };

    // The same view rendered from scratch as another epoch is identical.
    client.send_view(new_view).await.unwrap();
    let fresh = receive_frame(&mut client, &mut reception, new_epoch.unwrap() + 1).await;
    assert!(
        fresh == interrupted,
        "the interrupted frame differs from a fresh render of the same view"
    );
    insta::assert_snapshot!("view_change_final_frame", digest(&fresh));
    assert!(job.stop().unwrap().success(), "{}", job.stderr());
}

/// SIGINT or SIGTERM to the relay while the ranks are mid-frame: every rank
/// leaves through MPI_Finalize (mpirun exits 0 only then) within seconds.
#[tokio::test(flavor = "current_thread")]
async fn sigint_or_sigterm_mid_frame_ends_the_job_cleanly() {
    let _alone = one_job_at_a_time();
    let scratch = Scratch::new();
    let scene = slow_scene(&scratch, 10, 192);
    for signal in ["-INT", "-TERM"] {
        let mut job = Job::start(&JobSpec {
            render_ranks: 2,
            relay_args: &["--scene", &scene],
            ..Default::default()
        })
        .unwrap();
        let mut client = connect(&job.address, &job.token(), TIMEOUT).await.unwrap();
        loop {
            match next(&mut client).await {
                Message::Progress(p) if p.done > 0 => {
                    // What the ranks have delivered to the relay, not only
                    // what this client was sent: the ranks are at work.
                    let delivered: u64 = p.rank_done.iter().sum();
                    assert!(
                        delivered < p.total,
                        "the frame ended before the signal ({delivered} of {} pixels)",
                        p.total
                    );
                    break;
                }
                Message::FrameDone(_) => panic!("the frame ended before the signal"),
                _ => {}
            }
        }
        common::assert_stops_cleanly(&mut job, signal);
    }
}

/// A volume rendering with the most control points a viewer may send: as a
/// command to the ranks it is far above OpenMPI's 4 KiB eager limit.
fn longest_rendering() -> protocol::Rendering {
    let mut rendering = protocol::Rendering::default();
    rendering.shading.mode = protocol::rendering::Mode::Volume;
    let points = protocol::rendering::MAX_CONTROL_POINTS;
    rendering.shading.transfer = (0..points)
        .map(|i| protocol::rendering::ControlPoint {
            value: i as f64 / points as f64,
            color: [0.25, 0.5, 0.75],
            density: 1.0 + i as f64,
        })
        .collect();
    rendering.validate().unwrap();
    rendering
}

/// View changes and a stop while every rank is busy sending pixels. A rank
/// blocked in a send sees a command only once the relay has taken that
/// batch: so the relay never blocks sending a command (a long one would
/// wait for the blocked rank, which waits for the relay), and at a stop it
/// keeps taking batches until every rank has said goodbye. (Before, 5 of 6
/// such stops hung the job in MPI_Finalize.)
#[tokio::test(flavor = "current_thread")]
async fn a_stop_while_the_ranks_flood_the_relay_ends_the_job_cleanly() {
    let _alone = one_job_at_a_time();
    let scratch = Scratch::new();
    let side = 1024;
    let scene = scratch.path("flood.toml");
    let text = include_str!("../../scenes/blobs.toml")
        .replace("width = 256", &format!("width = {side}"))
        .replace("height = 256", &format!("height = {side}"));
    std::fs::write(&scene, text).unwrap();
    for round in 0..3 {
        let mut job = Job::start(&JobSpec {
            render_ranks: 2,
            // Constant pixels as fast as MPI takes them, in 16 KiB batches
            // (above OpenMPI's 4 KiB eager limit, so a send waits for the
            // relay's receive).
            render_args: &["--flood", "--batch-pixels", "4096"],
            relay_args: &["--scene", scene.to_str().unwrap()],
        })
        .unwrap();
        let mut client = connect(&job.address, &job.token(), TIMEOUT).await.unwrap();
        // A new frame every 5 ms for half a second keeps the ranks sending.
        // (Each view is another: the last one names the frame to wait for.)
        let storm_view = |k: u32| {
            view(
                [2.0 + (k % 2) as f64 * 0.1, 1.5, 2.5 + k as f64 * 1e-3],
                side,
            )
        };
        for k in 0..100 {
            let change = protocol::ViewChange {
                view: storm_view(k),
                rendering: (k % 3 == 0).then(longest_rendering),
            };
            client.send_change(change).await.unwrap();
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        // The job still serves: the last view's frame completes after the
        // storm. (The relay coalesces view changes, so epochs do not count
        // the changes.)
        let mut reception = Reception::default();
        loop {
            let frame = receive_frame(&mut client, &mut reception, 0).await;
            if reception.frame.as_ref().unwrap().start.view == storm_view(99) {
                assert_eq!((frame.width, frame.height), (side, side), "round {round}");
                break;
            }
        }
        let status = job.stop().unwrap();
        assert!(
            status.success(),
            "round {round}: {status}\n{}",
            job.stderr()
        );
    }
}

/// The render ranks of `job`: the relay's siblings under mpirun.
fn render_rank_pids(job: &Job) -> Vec<String> {
    let relay = std::fs::read_to_string(job.dir.join("relay.pid")).unwrap();
    let status = std::fs::read_to_string(format!("/proc/{}/status", relay.trim())).unwrap();
    let mpirun = status
        .lines()
        .find_map(|l| l.strip_prefix("PPid:"))
        .unwrap()
        .trim()
        .to_string();
    let listed = std::process::Command::new("pgrep")
        .args(["-P", &mpirun, "-x", "render-node"])
        .output()
        .unwrap();
    String::from_utf8_lossy(&listed.stdout)
        .lines()
        .map(str::to_string)
        .collect()
}

/// A render rank signalled on its own (the relay is not) stops, waits for
/// the relay's word, and when none comes leaves the job with a goodbye; the
/// relay then stops the others, and every rank finalizes.
#[test]
fn a_render_rank_signalled_alone_leaves_and_the_job_ends_cleanly() {
    let _alone = one_job_at_a_time();
    let mut job = Job::start(&JobSpec {
        render_ranks: 2,
        ..Default::default()
    })
    .unwrap();
    let ranks = render_rank_pids(&job);
    assert_eq!(ranks.len(), 2, "{ranks:?}");
    let started = Instant::now();
    let signalled = std::process::Command::new("kill")
        .args(["-TERM", &ranks[0]])
        .status()
        .unwrap();
    assert!(signalled.success());
    let status = job.wait_for_exit(Duration::from_secs(30)).unwrap();
    assert!(status.success(), "{status}\n{}", job.stderr());
    // The rank's 10 s of grace, then at once.
    let elapsed = started.elapsed();
    assert!(elapsed > Duration::from_secs(9), "{elapsed:?}");
    assert!(elapsed < Duration::from_secs(15), "{elapsed:?}");
    assert!(
        job.stderr().contains("left the job; stopping the others"),
        "{}",
        job.stderr()
    );
}
