//! The real viewer window under Xvfb (software OpenGL, no GPU), connected
//! to the real MPI job, stays up until the frame is complete.

use sparsecast_tests::{bin, Job, JobSpec};
use std::process::{Command, Stdio};

#[test]
fn the_viewer_window_shows_the_default_scene_to_completion() {
    let mut job = Job::start(&JobSpec::default()).unwrap();
    let runtime_dir = job.dir.join("xdg");
    std::fs::create_dir_all(&runtime_dir).unwrap();
    std::fs::set_permissions(
        &runtime_dir,
        std::os::unix::fs::PermissionsExt::from_mode(0o700),
    )
    .unwrap();
    let output = Command::new("timeout")
        .args([
            "-k",
            "5",
            "120",
            "xvfb-run",
            "-a",
            "-s",
            "-screen 0 1024x768x24",
        ])
        .arg(bin("viewer"))
        .args(["--connect", &job.address, "--token-file"])
        .arg(&job.token_file)
        .arg("--exit-when-done")
        .env("XDG_RUNTIME_DIR", &runtime_dir)
        .env("WINIT_X11_SCALE_FACTOR", "1")
        .env_remove("WAYLAND_DISPLAY")
        .stdin(Stdio::null())
        .output()
        .expect("running xvfb-run (is xvfb installed?)");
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
