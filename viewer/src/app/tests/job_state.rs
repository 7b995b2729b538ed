//! The window when the job `--open` started is not running: it says so and
//! why, shows no stale progress or time left, and once a restarted job's
//! relay sends its first frame (of the data's first view), asks it for the
//! view and settings shown before.

use super::*;
use crate::local_job::JobState;

/// A complete frame, then its job dies: the reason is the status, and the
/// frame's 100 % and timing are gone.
#[test]
fn a_job_that_ended_is_said_with_its_reason_and_its_progress_goes() {
    let mut window = window();
    window.connect_and_start();
    window.complete();
    window.settle();
    window.harness.get_by_label_contains("100.0% complete");
    let reason = "mpirun exited with status 137: process rank 1 exited on signal 9";
    window.send(NetEvent::JobDown(JobState::Ended {
        reason: reason.into(),
    }));
    window.settle();
    window
        .harness
        .get_by_label_contains(&format!("the job ended: {reason}"));
    window
        .harness
        .get_by_label_contains("no frame: the job is not running");
    assert!(window
        .harness
        .query_by_label_contains("100.0% complete")
        .is_none());
    assert!(window
        .harness
        .query_by_label_contains("frame time")
        .is_none());
}

/// After a restart the new relay starts at the data's first view; the
/// window asks it for the view it showed (and its rendering), once.
#[test]
fn a_restarted_job_is_asked_for_the_view_and_settings_shown_before() {
    let mut window = window();
    window.connect_and_start();
    window.complete();
    window.settle();
    let mut shown = window.answer_first_request();
    shown.epoch = 3;
    shown.view.camera = orbit(&shown.view.camera, 30.0, 10.0);
    shown.rendering.shading.exposure = 3.5;
    window.send(NetEvent::Message(Message::FrameStart(shown.clone())));
    window.settle();
    let _ = window.last_change_sent();
    window.send(NetEvent::JobDown(JobState::Restarting {
        reason: "mpirun exited with status 137".into(),
        restart: 1,
        of: 2,
    }));
    window.settle();
    window
        .harness
        .get_by_label_contains("restarting it (1 of 2)");
    // The new relay: epoch 0 again, the first view.
    window.connect();
    let mut first = frame_start();
    first.epoch = 0;
    window.send(NetEvent::Message(Message::FrameStart(first)));
    window.settle();
    let change = window.last_change_sent().expect("the shown view asked for");
    assert_eq!(change.view, shown.view);
    assert_eq!(change.rendering.as_ref(), Some(&shown.rendering));
    // Its frame of that view starts: nothing more is asked.
    shown.epoch = 1;
    window.send(NetEvent::Message(Message::FrameStart(shown)));
    window.settle();
    assert_eq!(window.last_change_sent(), None);
    assert!(window
        .harness
        .query_by_label_contains("no frame: the job is not running")
        .is_none());
}

/// A job that ended for good: the window offers to start it again (a
/// button, or F5), asks the owner once, and then, like after a restart,
/// asks the new relay for the view shown before. While it restarts on its
/// own, nothing is offered.
#[test]
fn a_job_that_ended_for_good_is_started_again_when_asked() {
    let mut window = window();
    window.connect_and_start();
    window.complete();
    window.settle();
    window.send(NetEvent::JobDown(JobState::Restarting {
        reason: "mpirun exited with status 137".into(),
        restart: 1,
        of: 1,
    }));
    window.settle();
    assert!(window
        .harness
        .query_by_label("Start the job again")
        .is_none());
    window.send(NetEvent::JobDown(JobState::Ended {
        reason: "mpirun exited with status 137".into(),
    }));
    window.settle();
    assert!(!window.restarter.take_request());
    window.harness.get_by_label("Start the job again").click();
    window.settle();
    assert!(window.restarter.take_request(), "the click asks the owner");
    assert!(window
        .harness
        .query_by_label("Start the job again")
        .is_none());
    window
        .harness
        .get_by_label_contains("starting the job again");
    // F5 does the same, once the job ended again.
    window.send(NetEvent::JobDown(JobState::Ended {
        reason: "mpirun exited with status 1".into(),
    }));
    window.settle();
    window.harness.key_press(egui::Key::F5);
    window.settle();
    assert!(window.restarter.take_request(), "F5 asks the owner");
    // The new job: its first view, then the window asks for the one shown.
    window.send(NetEvent::JobDown(JobState::Starting));
    window.settle();
    let shown = window.last_change_sent();
    window.connect();
    let mut first = frame_start();
    first.epoch = 0;
    first.view.camera = orbit(&first.view.camera, 40.0, 0.0);
    window.send(NetEvent::Message(Message::FrameStart(first)));
    window.settle();
    let change = window.last_change_sent().expect("the shown view asked for");
    // What the window was steering to: its own first request.
    let steered = window.first_request.as_ref().unwrap().view;
    assert_eq!(change.view, steered, "{shown:?}");
}

/// `viewer --open` opens the window at once: while the job is prepared it
/// says each step, shows no progress, and offers no restart; once its
/// relay connects, the frame's progress follows as usual.
#[test]
fn a_window_opened_before_its_job_says_what_it_waits_for() {
    let mut window = window();
    for step in [
        "converting head.nii.gz (sgrid prepare; once, then cached)",
        "reading head.nii.gz and checking its scene",
        "starting the job: the relay and 2 render ranks",
    ] {
        window.send(NetEvent::JobDown(JobState::Preparing(step.into())));
        window.settle();
        window.harness.get_by_label_contains(step);
        window
            .harness
            .get_by_label_contains("no frame yet: the job is starting");
        assert!(window
            .harness
            .query_by_label("Start the job again")
            .is_none());
    }
    window.connect_and_start();
    window.settle();
    assert!(window
        .harness
        .query_by_label_contains("no frame yet")
        .is_none());
    window.harness.get_by_label_contains("0.0% complete");
}
