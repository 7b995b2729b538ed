//! The real viewer window under Xvfb (software OpenGL, no GPU), connected
//! to the real MPI job: it shows the frame to completion, and a mouse drag
//! (xdotool, a real X pointer) orbits the camera and restarts the frame.

use glam::DVec3;
use protocol::Message;
use sparsecast_tests::{bin, Job, JobSpec};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Runs `script` under `xvfb-run` with `$VIEWER` set to the viewer command
/// line for `job`, bounded by `timeout -k`.
fn under_xvfb(job: &Job, viewer_flags: &str, script: &str) -> Output {
    let runtime_dir = job.dir.join("xdg");
    std::fs::create_dir_all(&runtime_dir).unwrap();
    std::fs::set_permissions(
        &runtime_dir,
        std::os::unix::fs::PermissionsExt::from_mode(0o700),
    )
    .unwrap();
    let viewer = format!(
        "{} --connect {} --token-file {} {viewer_flags}",
        bin("viewer").display(),
        job.address,
        job.token_file.display()
    );
    Command::new("timeout")
        .args([
            "-k",
            "5",
            "120",
            "xvfb-run",
            "-a",
            "-s",
            "-screen 0 760x700x24",
            "bash",
            "-c",
            script,
        ])
        .env("VIEWER", viewer)
        .env("XDG_RUNTIME_DIR", &runtime_dir)
        .env("WINIT_X11_SCALE_FACTOR", "1")
        .env_remove("WAYLAND_DISPLAY")
        .stdin(Stdio::null())
        .output()
        .expect("running xvfb-run (is xvfb installed?)")
}

#[test]
fn the_viewer_window_shows_the_default_scene_to_completion() {
    let mut job = Job::start(&JobSpec::default()).unwrap();
    let output = under_xvfb(&job, "--exit-when-done", "$VIEWER");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "viewer window failed ({}): {stdout}\n{}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(stdout.contains("frame complete: 65536 pixels"), "{stdout}");
    assert!(job.stop().unwrap().success(), "{}", job.stderr());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn dragging_in_the_window_orbits_the_camera_and_restarts_the_frame() {
    let mut job = Job::start(&JobSpec::default()).unwrap();
    let mut observer = viewer::client::connect(&job.address, &job.token(), Duration::from_secs(30))
        .await
        .unwrap();
    let first = loop {
        if let Message::FrameStart(start) = observer.reader.read_message().await.unwrap().unwrap() {
            break start;
        }
    };
    // Press in the image (the window's top-left is the screen's), drag 60
    // points to the right in steps, release; pauses let the window see the
    // pointer at rest before and after the press, as a person's hand would.
    let drag =
        "$VIEWER & sleep 3; xdotool mousemove 300 300; sleep 0.3; xdotool mousedown 1; sleep 0.3; \
                for x in 310 320 330 340 350 360; do xdotool mousemove $x 300; sleep 0.1; done; \
                sleep 0.3; xdotool mouseup 1; sleep 1; kill %1; wait";
    // Blocking is fine here: the observer is not read meanwhile, and the
    // relay holds what it has not sent (the test reads it afterwards).
    let window = under_xvfb(&job, "", drag);
    assert!(
        window.status.success(),
        "{}",
        String::from_utf8_lossy(&window.stderr)
    );

    // A horizontal drag is a pure turn about the up vector, to the left
    // for a drag to the right: at most 60 points, -0.6 rad (egui may keep the
    // first few points to tell a drag from a click).
    let c = first.view.camera;
    let (target, up) = (
        DVec3::from_array(c.target),
        DVec3::from_array(c.up).normalize(),
    );
    let start_offset = DVec3::from_array(c.eye) - target;
    let turn_of = |eye: [f64; 3]| {
        let offset = DVec3::from_array(eye) - target;
        let (a, b) = (start_offset.reject_from(up), offset.reject_from(up));
        a.cross(b).dot(up).atan2(a.dot(b))
    };
    let deadline = Instant::now() + Duration::from_secs(90);
    let mut last = first.clone();
    let mut done_epoch = None;
    // Read until the newest view's frame is complete and nothing new comes.
    while done_epoch != Some(last.epoch) || !observer_is_idle(&mut observer, &mut last).await {
        let left = deadline.saturating_duration_since(Instant::now());
        match tokio::time::timeout(left, observer.reader.read_message()).await {
            Ok(Ok(Some(Message::FrameStart(start)))) => last = start,
            Ok(Ok(Some(Message::FrameDone(done)))) => done_epoch = Some(done.epoch),
            Ok(Ok(Some(_))) => {}
            other => panic!("no complete frame of the dragged view within 90 s: {other:?}"),
        }
    }
    assert!(last.epoch > first.epoch, "the drag sent no view change");
    let eye = DVec3::from_array(last.view.camera.eye);
    let turn = turn_of(last.view.camera.eye);
    println!("a 60-point drag turned the camera by {turn} rad");
    assert!(
        (-0.6 - 1e-12..-0.3).contains(&turn),
        "turned by {turn} rad for a 60-point drag"
    );
    assert!(
        ((eye - target).length() - start_offset.length()).abs() < 1e-12,
        "distance to the target changed"
    );
    assert!(
        ((eye - target).dot(up) - start_offset.dot(up)).abs() < 1e-12,
        "a horizontal drag tilted the camera"
    );
    assert!(job.stop().unwrap().success(), "{}", job.stderr());
}

/// True if no frame start arrives within half a second (the drag is over).
async fn observer_is_idle(
    observer: &mut viewer::client::Connection,
    last: &mut protocol::FrameStart,
) -> bool {
    loop {
        match tokio::time::timeout(Duration::from_millis(500), observer.reader.read_message()).await
        {
            Err(_) => return true,
            Ok(Ok(Some(Message::FrameStart(start)))) => {
                *last = start;
                return false;
            }
            Ok(Ok(Some(_))) => {}
            other => panic!("observer stopped: {other:?}"),
        }
    }
}
