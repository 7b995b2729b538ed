//! `render-node render`, the offline renderer, as a user runs it: every
//! mode of the built-in scene as a snapshot, the EXR's raw values, and bad
//! scenes refused with the field named.

use sparsecast_tests::{bin, digest, read_png, Scratch};
use std::process::{Command, Output};

const BLOBS: &str = include_str!("../../scenes/blobs.toml");

fn render(args: &[&str]) -> Output {
    Command::new("timeout")
        .args(["-k", "5", "120"])
        .arg(bin("render-node"))
        .arg("render")
        .args(args)
        .output()
        .expect("running render-node render")
}

/// Renders the built-in scene with `mode` to a PNG and returns its digest.
fn mode_digest(scratch: &Scratch, mode: &str) -> String {
    let scene = scratch.path(&format!("{mode}.toml"));
    std::fs::write(
        &scene,
        BLOBS.replace("mode = \"xray\"", &format!("mode = \"{mode}\"")),
    )
    .unwrap();
    let png = scratch.path(&format!("{mode}.png"));
    let out = render(&[
        "--scene",
        scene.to_str().unwrap(),
        "-o",
        png.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    digest(&read_png(&png).unwrap())
}

#[test]
fn every_mode_of_the_built_in_scene_is_its_snapshot_and_repeats() {
    let scratch = Scratch::new();
    for mode in ["xray", "mip"] {
        let first = mode_digest(&scratch, mode);
        insta::assert_snapshot!(format!("built_in_scene_{mode}"), first);
        assert_eq!(
            mode_digest(&scratch, mode),
            first,
            "{mode} differs from run to run"
        );
    }
    // The default (no scene file) is the X-ray of scenes/blobs.toml, and it
    // is the frame the MPI job streams (tests/pipeline.rs).
    let png = scratch.path("default.png");
    assert!(render(&["-o", png.to_str().unwrap()]).status.success());
    assert_eq!(
        digest(&read_png(&png).unwrap()),
        mode_digest(&scratch, "xray")
    );
}

#[test]
fn exr_output_keeps_the_raw_integrals() {
    let scratch = Scratch::new();
    let exr_path = scratch.path("frame.exr");
    let out = render(&["-o", exr_path.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    // The summary states the value range; the file holds those values.
    let image = exr::prelude::read_first_rgba_layer_from_file(
        &exr_path,
        |resolution, _| vec![0f32; resolution.width() * resolution.height()],
        |pixels, position, (r, _g, _b, _a): (f32, f32, f32, f32)| {
            pixels[position.y() * 256 + position.x()] = r
        },
    )
    .unwrap();
    let values = &image.layer_data.channel_data.pixels;
    let max = values.iter().cloned().fold(f32::MIN, f32::max);
    // Integrals, not grey levels: the blobs' longest chord integral is ~0.23.
    assert!(max > 0.2 && max < 0.3, "max {max}; {stdout}");
    assert!(stdout.contains("values"), "{stdout}");
}

#[test]
fn bad_scenes_and_outputs_are_refused_with_the_problem_named() {
    let scratch = Scratch::new();
    let out_png = scratch.path("out.png");
    let cases = [
        (
            BLOBS.replace("mode = \"xray\"", "mode = \"hologram\""),
            "mode",
        ),
        (BLOBS.replace("width = 256", "width = 0"), "view"),
        (
            BLOBS.replace("function = \"blobs\"", "function = \"nothing\""),
            "nothing",
        ),
        (
            BLOBS.replace("eye = [2.1, 1.5, 2.6]", "eye = [0.5, 0.5, 0.5]"),
            "view",
        ),
        ("level = [".to_string(), "invalid scene"),
    ];
    for (i, (text, needle)) in cases.iter().enumerate() {
        let scene = scratch.path(&format!("bad{i}.toml"));
        std::fs::write(&scene, text).unwrap();
        let out = render(&[
            "--scene",
            scene.to_str().unwrap(),
            "-o",
            out_png.to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "case {i}: {stderr}");
        assert!(
            stderr.contains(needle),
            "case {i}: {needle:?} not in {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    let missing = render(&[
        "--scene",
        "/nonexistent/scene.toml",
        "-o",
        out_png.to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&missing.stderr).contains("/nonexistent/scene.toml"));
    let wrong = render(&["-o", scratch.path("out.jpg").to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&wrong.stderr).contains(".png or .exr"));
}
