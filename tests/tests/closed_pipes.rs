//! Every program piped into a reader that stops early (`| head -1`) ends
//! quietly: no panic message, SIGPIPE's status (141) or 0 if done first.
//! The headless viewer, whose lines are only progress, goes on without
//! them: it writes its -o file, then exits 0, stopping the job it holds.

use sparsecast_tests::{bin, Scratch};
use std::process::Command;

/// `PROGRAM ARGS | head -1` in bash: the pipeline's statuses and stderr.
fn into_head(program: &str, args: &str) -> (String, String) {
    let line = format!(
        "{} {args} | head -1 >/dev/null; echo \"${{PIPESTATUS[@]}}\"",
        bin(program).display()
    );
    let output = Command::new("timeout")
        .args(["-k", "5", "120", "bash", "-c", &line])
        .output()
        .unwrap();
    (
        String::from_utf8_lossy(&output.stdout).trim().to_string(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

#[test]
fn render_node_tools_end_quietly_on_a_closed_pipe() {
    let (status, stderr) = into_head(
        "render-node",
        "order --width 512 --height 512 --ranks 4 --dump /dev/stdout",
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    // Killed by SIGPIPE (141) or done before head closed (0): never 101 or 134.
    assert!(status == "141 0" || status == "0 0", "{status}: {stderr}");
}

/// Before, the viewer ended at its first line after the pipe closed
/// (status 141) and the frame was never written.
#[test]
fn the_viewer_writes_its_file_and_stops_its_job_on_a_closed_pipe() {
    let _alone = sparsecast_tests::one_job_at_a_time();
    let scratch = Scratch::new();
    let grid = scratch.path("g.sgrid");
    let built = Command::new(bin("sgrid"))
        .args(["build", "--function", "blobs", "--level", "11", "-o"])
        .arg(&grid)
        .output()
        .unwrap();
    assert!(built.status.success());
    let png = scratch.path("frame.png");
    let args = format!("--open {} --headless -o {}", grid.display(), png.display());
    let line = format!(
        "XDG_CACHE_HOME={} {} {args} | head -1 >/dev/null; echo \"${{PIPESTATUS[@]}}\"",
        scratch.path("cache").display(),
        bin("viewer").display()
    );
    let output = Command::new("timeout")
        .args(["-k", "5", "120", "bash", "-c", &line])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    // The closed pipe only stops the lines: the frame is written and the
    // viewer exits 0.
    let status = String::from_utf8_lossy(&output.stdout).trim().to_string();
    assert_eq!(status, "0 0", "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(png.exists(), "{} was not written: {stderr}", png.display());
    let written = std::fs::read(&png).unwrap();
    assert!(
        written.starts_with(b"\x89PNG"),
        "{} is no PNG",
        png.display()
    );
    let left = Command::new("pgrep")
        .arg("-f")
        .arg(grid.to_str().unwrap())
        .output()
        .unwrap();
    assert!(
        left.stdout.is_empty(),
        "left running: {}",
        String::from_utf8_lossy(&left.stdout)
    );
}
