//! What a job must still do after a hard test (an attack, a flood, a
//! fuzzer): serve a good client the same frame as before, with the relay's
//! memory within [`RSS_BOUND_KIB`] of where it started, and stop cleanly.
//! Also the raw frames such tests send.

use super::{next, receive_frame, TIMEOUT};
use bytes::BytesMut;
use protocol::frame::encode_frame;
use protocol::{ErrorCode, ErrorMessage, Message, Rendering, View, ViewChange, PROTOCOL_VERSION};
use sparsecast_tests::{digest, Job, JobSpec};
use std::time::Duration;
use viewer::client::{connect, Connection, Reception, Update};

/// How much the relay's resident memory may grow under any attack.
pub const RSS_BOUND_KIB: u64 = 64 * 1024;

/// The relay's resident memory in KiB, from /proc.
pub fn relay_rss_kib(job: &Job) -> u64 {
    let pid = std::fs::read_to_string(job.dir.join("relay.pid")).unwrap();
    let status = std::fs::read_to_string(format!("/proc/{}/status", pid.trim())).unwrap();
    let line = status.lines().find(|l| l.starts_with("VmRSS:")).unwrap();
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

/// One frame: the length prefix, `kind`, then `payload`.
pub fn frame(kind: u8, payload: &[u8]) -> Vec<u8> {
    let mut bytes = ((payload.len() + 1) as u32).to_be_bytes().to_vec();
    bytes.push(kind);
    bytes.extend_from_slice(payload);
    bytes
}

pub fn encoded(message: &Message) -> Vec<u8> {
    let mut bytes = BytesMut::new();
    encode_frame(message, &mut bytes).unwrap();
    bytes.to_vec()
}

pub fn view_change(view: View, rendering: Option<Rendering>) -> Vec<u8> {
    encoded(&Message::ViewChange(ViewChange { view, rendering }))
}

/// A job of two render ranks on the built-in scene (a frame in a fraction
/// of a second), with `relay_args`.
pub fn start_job(relay_args: &'static [&'static str]) -> Job {
    Job::start(&JobSpec {
        render_ranks: 2,
        relay_args,
        ..Default::default()
    })
    .unwrap()
}

/// What a good client sees before any attack: the first view and the
/// digest of its complete frame.
pub struct Baseline {
    pub view: View,
    pub rendering: Rendering,
    pub digest: String,
    pub rss_kib: u64,
}

pub async fn baseline(job: &Job) -> Baseline {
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
pub async fn assert_still_serves(job: &mut Job, baseline: &Baseline, peak_rss_kib: u64) {
    assert!(
        job.wait_for_exit(Duration::ZERO).is_err(),
        "the job died; its stderr:\n{}",
        job.stderr()
    );
    let mut good = connect(&job.address, &job.token(), TIMEOUT).await.unwrap();
    let mut reception = Reception::new(&good.welcome);
    let mut epoch = current_epoch(&mut good, &mut reception).await;
    let first = ViewChange {
        view: baseline.view,
        rendering: Some(baseline.rendering.clone()),
    };
    // An attacker's last requests may still land after ours: ask again
    // until the frame that completes is ours.
    for _ in 0..5 {
        good.send_change(first.clone()).await.unwrap();
        let image = receive_frame(&mut good, &mut reception, epoch + 1).await;
        let start = &reception.frame.as_ref().unwrap().start;
        if start.view == baseline.view && start.rendering == baseline.rendering {
            assert_eq!(
                digest(&image),
                baseline.digest,
                "the frame after the attack"
            );
            break;
        }
        epoch = start.epoch;
    }
    assert_eq!(
        reception.frame.as_ref().unwrap().start.view,
        baseline.view,
        "another view kept replacing the good client's"
    );
    let peak = peak_rss_kib.max(relay_rss_kib(job));
    assert!(
        peak < baseline.rss_kib + RSS_BOUND_KIB,
        "relay memory grew from {} KiB to {peak} KiB",
        baseline.rss_kib
    );
}

/// Stops the job with SIGTERM: every rank finalizes, mpirun exits 0.
pub fn assert_stops_cleanly(job: &mut Job) {
    super::assert_stops_cleanly(job, "-TERM");
}

/// The end of every attack test: [`assert_still_serves`], then a clean stop.
pub async fn assert_survived(mut job: Job, baseline: &Baseline, peak_rss_kib: u64) {
    assert_still_serves(&mut job, baseline, peak_rss_kib).await;
    assert_stops_cleanly(&mut job);
}

/// `frames` after the magic and a hello with `job`'s token.
pub fn after_hello(job: &Job, frames: &[u8]) -> Vec<u8> {
    [
        super::hello(PROTOCOL_VERSION, &job.token()),
        frames.to_vec(),
    ]
    .concat()
}

/// Sends `bytes` raw and returns the refusal that closed the connection,
/// checked: of `code`, no longer than [`ErrorMessage::MAX_LEN`], and
/// naming each of `words`.
pub fn assert_refused(job: &Job, bytes: &[u8], code: ErrorCode, words: &[&str]) -> String {
    let (got, message) = super::last_refusal(&job.address, bytes);
    assert_eq!(got, code, "{message}");
    assert!(
        message.len() <= ErrorMessage::MAX_LEN,
        "{} bytes",
        message.len()
    );
    for word in words {
        assert!(message.contains(word), "{message} (expected {word:?})");
    }
    message
}
