//! The whole pipeline, real parts only: `mpirun` with the relay and render
//! ranks, TCP on loopback, the viewer binary in headless mode.
//!
//! Each test runs whole jobs with time limits, so each takes the harness's
//! one job slot ([`one_job_at_a_time`]) for its whole run.

use sparsecast_tests::{digest, headless, one_job_at_a_time, read_png, Job, JobSpec, Scratch};
use std::time::{Duration, Instant};

/// Runs the headless viewer on `job` until the default scene's frame is
/// complete; returns the frame as written to `out`.
fn receive_default_frame(job: &Job, out: &std::path::Path) -> sparsecast_tests::Image {
    let result = headless(job, &[], out).unwrap();
    let stdout = String::from_utf8_lossy(&result.stdout);
    assert!(
        result.status.success(),
        "viewer failed: {stdout}\n{}\njob: {}",
        String::from_utf8_lossy(&result.stderr),
        job.stderr()
    );
    assert!(
        stdout.contains("progress 100.0%"),
        "no progress lines: {stdout}"
    );
    assert!(stdout.contains("frame complete: 65536 pixels"), "{stdout}");
    read_png(out).unwrap()
}

fn render_default_scene(render_ranks: u32) -> sparsecast_tests::Image {
    let mut job = Job::start(&JobSpec {
        render_ranks,
        ..Default::default()
    })
    .unwrap();
    let scratch = Scratch::new();
    let frame = receive_default_frame(&job, &scratch.path("frame.png"));
    let status = job.stop().unwrap();
    assert!(
        status.success(),
        "the job did not shut down cleanly ({status}): {}",
        job.stderr()
    );
    assert!(
        job.stdout().contains("sparsecast relay: stopped"),
        "{}",
        job.stdout()
    );
    frame
}

#[test]
fn final_frame_is_the_snapshot_and_identical_for_one_two_and_three_render_ranks() {
    let _alone = one_job_at_a_time();
    let three = render_default_scene(3);
    insta::assert_snapshot!("default_scene_final_frame", digest(&three));
    for ranks in [1, 2] {
        assert!(
            render_default_scene(ranks) == three,
            "frame with {ranks} render ranks differs from 3 ranks"
        );
    }
}

#[test]
fn a_rank_that_panics_ends_the_whole_job_within_seconds() {
    let _alone = one_job_at_a_time();
    let started = Instant::now();
    let mut job = Job::spawn(&JobSpec {
        render_args: &["--panic-after-rays", "40"],
        ..Default::default()
    })
    .unwrap();
    let status = job
        .wait_for_exit(Duration::from_secs(30))
        .expect("the job hung after a panic");
    let elapsed = started.elapsed();
    assert!(!status.success());
    let stderr = job.stderr();
    assert!(stderr.contains("injected fault: rank"), "{stderr}");
    assert!(
        stderr.contains("panicked: aborting the whole MPI job"),
        "{stderr}"
    );
    assert!(elapsed < Duration::from_secs(15), "took {elapsed:?}");
}

#[test]
fn the_relay_listens_on_loopback_and_keeps_its_token_private_by_default() {
    let _alone = one_job_at_a_time();
    use std::os::unix::fs::PermissionsExt;
    let mode =
        |path: &std::path::Path| std::fs::metadata(path).unwrap().permissions().mode() & 0o777;
    let mut job = Job::start(&JobSpec::default()).unwrap();
    assert!(job.address.starts_with("127.0.0.1:"), "{}", job.address);
    assert_eq!(mode(&job.dir), 0o700, "state directory");
    for file in ["token", "endpoint", "relay.pid"] {
        assert_eq!(mode(&job.dir.join(file)), 0o600, "{file}");
    }
    let token = job.token();
    assert_eq!(token.len(), 64, "{token}");
    assert!(
        !job.stdout().contains(&token),
        "the token stays out of the log"
    );
    assert!(job.stop().unwrap().success(), "{}", job.stderr());

    // Another address only when asked for explicitly.
    let refused = Job::start(&JobSpec {
        relay_args: &["--listen", "0.0.0.0:0"],
        ..Default::default()
    });
    let error = format!(
        "{:#}",
        refused.err().expect("the relay listened on 0.0.0.0")
    );
    assert!(
        error.contains("--listen 0.0.0.0:0 is not a loopback address; pass --allow-remote"),
        "{error}"
    );
}

/// A state directory that exists and belongs to someone else is refused,
/// not made private and used: its owner could swap `endpoint` or
/// `relay.pid` under the relay.
#[test]
#[ignore = "needs root (to give the directory to another user): scripts/test.sh runs it as root"]
fn a_state_directory_owned_by_another_user_is_refused() {
    let _alone = one_job_at_a_time();
    let mut job = Job::spawn(&JobSpec::default()).unwrap();
    // The relay looks at its directory only once the ranks have built the
    // scene, a second after mpirun starts; the directory changes hands now.
    std::os::unix::fs::chown(&job.dir, Some(65534), Some(65534)).unwrap();
    let status = job.wait_for_exit(Duration::from_secs(60)).unwrap();
    assert!(!status.success());
    let said = job.stderr();
    assert!(said.contains("belongs to user 65534, not to you"), "{said}");
    assert!(
        !job.dir.join("token").exists(),
        "no token was written there"
    );
}

#[test]
fn the_relay_serves_on_a_private_unix_socket_and_removes_it_at_the_end() {
    let _alone = one_job_at_a_time();
    use std::os::unix::fs::{FileTypeExt, PermissionsExt};
    let scratch = Scratch::new();
    let socket = scratch.path("relay.sock");
    let socket_arg = socket.to_str().unwrap().to_string();
    let mut job = Job::start(&JobSpec {
        relay_args: &["--listen-unix", &socket_arg],
        ..Default::default()
    })
    .unwrap();
    assert_eq!(job.address, format!("unix:{socket_arg}"));
    let metadata = std::fs::metadata(&socket).unwrap();
    assert!(metadata.file_type().is_socket());
    assert_eq!(
        metadata.permissions().mode() & 0o777,
        0o600,
        "the socket must be private to its user"
    );
    receive_default_frame(&job, &scratch.path("frame.png"));
    assert!(job.stop().unwrap().success(), "{}", job.stderr());
    assert!(!socket.exists(), "the relay left its socket behind");
}

#[test]
fn the_viewer_measures_view_change_latency() {
    let _alone = one_job_at_a_time();
    let mut job = Job::start(&JobSpec::default()).unwrap();
    let out = std::process::Command::new("timeout")
        .args(["-k", "5", "60"])
        .arg(sparsecast_tests::bin("viewer"))
        .args(["--connect", &job.address, "--token-file"])
        .arg(&job.token_file)
        .args(["--latency", "5"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("view change to first pixel over 5 changes: median"),
        "{stdout}"
    );
    assert!(job.stop().unwrap().success(), "{}", job.stderr());
}

/// A scene that cannot render ends the job quickly, and its error is
/// printed once (by the first render rank), naming the scene file and the
/// line, not once per rank.
#[test]
fn a_bad_scene_is_reported_once_with_its_file_and_line() {
    let _alone = one_job_at_a_time();
    let scratch = Scratch::new();
    let scene = scratch.path("broken.toml");
    std::fs::write(
        &scene,
        "function = \"blobs\"\nlevel = 4\n[view]\nwidth = \"wide\"\n",
    )
    .unwrap();
    let started = Instant::now();
    let mut job = Job::spawn(&JobSpec {
        render_ranks: 3,
        relay_args: &["--scene", scene.to_str().unwrap()],
        ..Default::default()
    })
    .unwrap();
    let status = job
        .wait_for_exit(Duration::from_secs(30))
        .expect("the job hung on a bad scene");
    assert!(!status.success());
    let stderr = job.stderr();
    assert_eq!(stderr.matches("invalid scene file").count(), 1, "{stderr}");
    assert!(stderr.contains("broken.toml"), "{stderr}");
    assert!(stderr.contains("line 4"), "{stderr}");
    assert!(
        started.elapsed() < Duration::from_secs(20),
        "{:?}",
        started.elapsed()
    );
}
