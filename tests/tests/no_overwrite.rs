//! The viewer's output paths never replace a file silently: `-o`,
//! `--screenshot-when-done` and `--screenshot-every-frame`'s epoch-N.png
//! files that exist are refused at once, naming the file and `--force`,
//! before any connection; with `--force` they are taken.

use sparsecast_tests::{bin, Scratch};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

/// The viewer with `args`, against a port nobody listens on.
fn viewer(args: &[&str]) -> (Output, Duration) {
    let started = Instant::now();
    let output = Command::new("timeout")
        .args(["-k", "5", "30"])
        .arg(bin("viewer"))
        .args(["--connect", "127.0.0.1:9", "--token", "t"])
        .args(args)
        .output()
        .unwrap();
    (output, started.elapsed())
}

#[test]
fn existing_output_files_are_refused_without_force() {
    let scratch = Scratch::new();
    let png = scratch.path("mine.png");
    std::fs::write(&png, "my picture").unwrap();
    let png = png.to_str().unwrap();
    let shots = scratch.path("shots");
    std::fs::create_dir(&shots).unwrap();
    std::fs::write(shots.join("epoch-3.png"), "an earlier run").unwrap();
    let shots = shots.to_str().unwrap();
    let cases: [(&[&str], String); 3] = [
        (
            &["--headless", "--timeout", "1", "-o", png],
            format!("-o {png}: the file exists; not replaced without --force"),
        ),
        (
            &["--screenshot-when-done", png],
            format!("--screenshot-when-done {png}: the file exists; not replaced without --force"),
        ),
        (
            &["--screenshot-every-frame", shots],
            format!("--screenshot-every-frame {shots}: it holds epoch-3.png already"),
        ),
    ];
    for (args, refusal) in cases {
        let (output, elapsed) = viewer(args);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains(&refusal), "{args:?}: {stderr}");
        assert!(elapsed < Duration::from_secs(5), "{elapsed:?}: {stderr}");
    }
    assert_eq!(std::fs::read_to_string(png).unwrap(), "my picture");
    // With --force the file is taken: the viewer goes on to connect.
    let (output, _) = viewer(&["--headless", "--timeout", "1", "--force", "-o", png]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!stderr.contains("exists"), "{stderr}");
    assert!(stderr.contains("cannot reach the relay"), "{stderr}");
}
