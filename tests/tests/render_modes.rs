//! `render-node render`, the offline renderer, as a user runs it: every
//! mode of the built-in scene as a snapshot, the EXR's raw values, and bad
//! scenes refused with the field named.

use sparsecast_tests::{
    bin, digest, mode_scene, read_exr, read_png, render_offline, sgrid, Scratch,
};
use std::process::{Command, Output};

const BLOBS: &str = include_str!("../../scenes/blobs.toml");

fn render(args: &[&str]) -> Output {
    Command::new("timeout")
        .args(["-k", "5", "120"])
        .arg(bin("render-node"))
        // --force: these tests render into the same names again.
        .args(["render", "--force"])
        .args(args)
        .output()
        .expect("running render-node render")
}

/// Renders the built-in scene with `mode` to `name` (.png or .exr).
fn render_mode(scratch: &Scratch, mode: &str, name: &str) -> std::path::PathBuf {
    render_offline(scratch, mode, &mode_scene(mode), name)
}

fn mode_digest(scratch: &Scratch, mode: &str) -> String {
    digest(&read_png(&render_mode(scratch, mode, &format!("{mode}.png"))).unwrap())
}

#[test]
fn every_mode_of_the_built_in_scene_is_its_snapshot_and_repeats() {
    let scratch = Scratch::new();
    for mode in ["xray", "mip", "volume", "iso"] {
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
fn exr_output_of_the_colour_modes_keeps_the_unrounded_colours() {
    let scratch = Scratch::new();
    for mode in ["volume", "iso"] {
        let (_, floats) = read_exr(&render_mode(&scratch, mode, &format!("{mode}.exr")));
        let png = read_png(&render_mode(&scratch, mode, &format!("{mode}.png"))).unwrap();
        let mut fractional = 0;
        for (float, bytes) in floats.iter().zip(png.rgba.chunks_exact(4)) {
            for c in 0..4 {
                let scaled = float[c] * 255.0;
                assert!(
                    (scaled - bytes[c] as f32).abs() <= 0.5 + 1e-3,
                    "{mode}: {float:?} against {bytes:?}"
                );
                fractional += (scaled.fract().abs() > 1e-3) as u32;
            }
        }
        assert!(fractional > 1000, "{mode}: the EXR holds only 8-bit values");
    }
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
    let (_, pixels) = read_exr(&exr_path);
    let values: Vec<f32> = pixels.iter().map(|p| p[0]).collect();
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

/// `--display-tolerance` overrides the scene's; a bad value is refused
/// with the flag named, never a panic.
#[test]
fn bad_display_tolerances_are_refused_with_the_flag_named() {
    let scratch = Scratch::new();
    let out_png = scratch.path("out.png");
    for bad in ["-1", "nan", "inf", "256", "half"] {
        let out = render(&["--display-tolerance", bad, "-o", out_png.to_str().unwrap()]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{bad}: accepted");
        assert!(stderr.contains("display-tolerance"), "{bad}: {stderr}");
        assert!(!stderr.contains("panicked"), "{bad}: {stderr}");
    }
    let out = render(&["--display-tolerance", "0", "-o", out_png.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `--width`/`--height` replace the scene's size; one alone keeps its
/// aspect (the built-in scene is 256 x 256); bad sides are refused with the
/// flag named.
#[test]
fn image_size_flags_replace_the_scenes_and_refuse_bad_sides_by_name() {
    let scratch = Scratch::new();
    let out_png = scratch.path("out.png");
    let out = out_png.to_str().unwrap();
    for (flags, size) in [
        (&["--width", "40"][..], (40, 40)),
        (&["--height", "24", "--width", "48"][..], (48, 24)),
    ] {
        let run = render(&[flags, &["-o", out]].concat());
        assert!(
            run.status.success(),
            "{flags:?}: {}",
            String::from_utf8_lossy(&run.stderr)
        );
        let image = read_png(&out_png).unwrap();
        assert_eq!((image.width, image.height), size, "{flags:?}");
    }
    for bad in ["0", "-3", "16385", "wide", "1.5"] {
        let run = render(&["--width", bad, "-o", out]);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{bad}: accepted");
        assert!(
            stderr.contains("--width") && stderr.contains("image side"),
            "{bad}: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{bad}: {stderr}");
    }
}

/// `scene` renders to `png` as the built-in scene's X-ray does.
fn assert_renders_as_blobs(scratch: &Scratch, scene: &std::path::Path, png: &std::path::Path) {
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
    assert_eq!(
        digest(&read_png(png).unwrap()),
        mode_digest(scratch, "xray"),
        "{} renders differently from the function",
        scene.display()
    );
}

/// A grid file made by `sgrid build` renders exactly as the function it was
/// built from; a damaged one is refused with the file and the damage named.
#[test]
fn a_scene_can_take_its_grid_from_a_file_made_by_sgrid() {
    let scratch = Scratch::new();
    let grid = scratch.path("blobs6.sgrid");
    let path = grid.to_str().unwrap();
    sgrid(&["build", "--function", "blobs", "--level", "6", "-o", path]);
    let info = sgrid(&["info", path]);
    assert!(
        info.contains("points     1023") && info.contains("level      6"),
        "{info}"
    );

    let scene = scratch.path("from-file.toml");
    let text = BLOBS.replace(
        "function = \"blobs\"\nlevel = 6",
        &format!("dataset = {:?}", grid.to_str().unwrap()),
    );
    assert!(text.contains("dataset"));
    std::fs::write(&scene, &text).unwrap();
    let png = scratch.path("from-file.png");
    assert_renders_as_blobs(&scratch, &scene, &png);

    // The same points in adaptive storage (a tolerance nothing exceeds
    // refines nothing): walked through hash look-ups, the same picture.
    let adaptive = scratch.path("blobs6-adaptive.sgrid");
    let built = Command::new(bin("sgrid"))
        .args([
            "build",
            "--function",
            "blobs",
            "--adaptive",
            "--tolerance",
            "1e9",
        ])
        .args(["--min-level", "6", "-o"])
        .arg(&adaptive)
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&built.stdout);
    assert!(
        said.contains("adaptive (finest level 6) linear grid: 1023 points"),
        "{said}"
    );
    let adaptive_scene = scratch.path("adaptive.toml");
    std::fs::write(
        &adaptive_scene,
        text.replace("blobs6.sgrid", "blobs6-adaptive.sgrid"),
    )
    .unwrap();
    assert_renders_as_blobs(&scratch, &adaptive_scene, &png);

    let bytes = std::fs::read(&grid).unwrap();
    std::fs::write(&grid, &bytes[..bytes.len() - 100]).unwrap();
    let out = render(&[
        "--scene",
        scene.to_str().unwrap(),
        "-o",
        png.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("blobs6.sgrid") && stderr.contains("truncated"),
        "{stderr}"
    );
}
