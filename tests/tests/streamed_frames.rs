//! Streamed frames of every render mode, against the real MPI job over real
//! sockets: the final frame and the previews after the first 1/64 and 1/16
//! of the order are snapshots, the same for 1, 2, 3 and 5 render ranks; the
//! float pixel format carries exactly the offline renderer's floats; and a
//! rendering a viewer sends restarts the frame as the scene with it renders.

mod common;

use common::{next, TIMEOUT};
use protocol::preview::Fill;
use protocol::Rendering;
use sparsecast_tests::{
    bin, digest, headless, mode_scene, read_exr, read_png, render_offline, same_bits, Image, Job,
    JobSpec, Scratch,
};
use viewer::client::{connect, Reception, Update};

const MODES: [&str; 4] = ["xray", "mip", "volume", "iso"];
/// The paper's Fig. 12 fractions that the issue asks snapshots of.
const PREFIXES: [(&str, usize); 2] = [("1_64", 64), ("1_16", 16)];

/// What one client saw of one frame: each prefix's preview, captured as
/// soon as that prefix had arrived, and the complete frame.
struct Streamed {
    previews: Vec<Image>,
    final_frame: Image,
}

fn image(width: u32, height: u32, rgba: Vec<u8>) -> Image {
    Image {
        width,
        height,
        rgba,
    }
}

async fn stream_first_frame(job: &Job) -> Streamed {
    let mut client = connect(&job.address, &job.token(), TIMEOUT).await.unwrap();
    let mut reception = Reception::default();
    let mut previews: Vec<Option<Image>> = vec![None; PREFIXES.len()];
    loop {
        let update = reception.apply(next(&mut client).await).unwrap();
        let Some(frame) = &reception.frame else {
            continue;
        };
        let view = frame.start.view;
        for (slot, (_, divisor)) in previews.iter_mut().zip(PREFIXES) {
            let positions = frame.total() as usize / divisor;
            if slot.is_none() {
                if let Some(rgba) = frame.prefix_preview(positions, Fill::PullPush) {
                    *slot = Some(image(view.width, view.height, rgba));
                }
            }
        }
        if let Update::Done(_) = update {
            let previews: Vec<Image> = previews.into_iter().map(Option::unwrap).collect();
            return Streamed {
                previews,
                final_frame: image(view.width, view.height, frame.rgba.clone()),
            };
        }
    }
}

fn start_job(scratch: &Scratch, mode: &str, render_ranks: u32) -> Job {
    let scene = scratch.path(&format!("{mode}.toml"));
    std::fs::write(&scene, mode_scene(mode)).unwrap();
    Job::start(&JobSpec {
        render_ranks,
        relay_args: &["--scene", scene.to_str().unwrap()],
        ..Default::default()
    })
    .unwrap()
}

#[tokio::test(flavor = "current_thread")]
async fn every_mode_streams_its_snapshots_with_one_two_three_and_five_ranks() {
    let scratch = Scratch::new();
    for mode in MODES {
        let mut reference: Option<Streamed> = None;
        for ranks in [1, 2, 3, 5] {
            let mut job = start_job(&scratch, mode, ranks);
            let streamed = stream_first_frame(&job).await;
            assert!(job.stop().unwrap().success(), "{}", job.stderr());
            match &reference {
                None => {
                    insta::assert_snapshot!(
                        format!("streamed_{mode}_final"),
                        digest(&streamed.final_frame)
                    );
                    for ((name, _), preview) in PREFIXES.iter().zip(&streamed.previews) {
                        insta::assert_snapshot!(
                            format!("streamed_{mode}_preview_{name}"),
                            digest(preview)
                        );
                    }
                    reference = Some(streamed);
                }
                Some(first) => {
                    assert!(
                        streamed.final_frame == first.final_frame,
                        "{mode}: final frame with {ranks} ranks differs from 1 rank"
                    );
                    for ((name, _), (a, b)) in PREFIXES
                        .iter()
                        .zip(streamed.previews.iter().zip(&first.previews))
                    {
                        assert!(
                            a == b,
                            "{mode}: preview after {name} with {ranks} ranks differs"
                        );
                    }
                }
            }
        }
    }
}

/// The offline renderer's EXR of `mode`'s scene.
fn offline_exr(scratch: &Scratch, mode: &str) -> Vec<[f32; 4]> {
    offline_exr_of(scratch, mode, &mode_scene(mode))
}

/// The offline renderer's EXR of the scene `text`, in files named `name`.
fn offline_exr_of(scratch: &Scratch, name: &str, text: &str) -> Vec<[f32; 4]> {
    let name = format!("offline-{name}");
    read_exr(&render_offline(
        scratch,
        &name,
        text,
        &format!("{name}.exr"),
    ))
    .1
}

/// The headless viewer's complete frame of `job` in `format` (`--float`,
/// `--values`) to `png` and `exr`, then the job stopped; the bytes a pixel
/// it received, as it reports them.
fn stream_to(mut job: Job, format: &str, png: &std::path::Path, exr: &std::path::Path) -> f64 {
    let result = headless(&job, &[format, "-o", png.to_str().unwrap()], exr).unwrap();
    let stdout = String::from_utf8_lossy(&result.stdout);
    assert!(result.status.success(), "{stdout}\n{}", job.stderr());
    assert!(job.stop().unwrap().success(), "{}", job.stderr());
    stdout
        .split("bytes received for it, ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|n| n.parse().ok())
        .expect("the viewer reports bytes per pixel")
}

#[test]
fn the_float_pixel_format_carries_the_offline_renderers_floats_exactly() {
    let scratch = Scratch::new();
    // X-ray (raw integrals) and volume rendering (composited colours).
    for mode in ["xray", "volume"] {
        let job = start_job(&scratch, mode, 3);
        let exr = scratch.path(&format!("{mode}.exr"));
        let png = scratch.path(&format!("{mode}.png"));
        let per_pixel = stream_to(job, "--float", &png, &exr);
        // 20 bytes a pixel plus the batch headers' share.
        assert!((20.0..20.5).contains(&per_pixel), "{per_pixel} B/px");
        let streamed = read_exr(&exr).1;
        let offline = offline_exr(&scratch, mode);
        assert_eq!(streamed.len(), offline.len());
        let same = streamed
            .iter()
            .zip(&offline)
            .all(|(a, b)| a.map(f32::to_bits) == b.map(f32::to_bits));
        assert!(same, "{mode}: streamed floats differ from the offline EXR");
        // The display bytes are those of the RGBA8 format's snapshot.
        let display = read_png(&png).unwrap();
        insta::assert_snapshot!(format!("streamed_{mode}_final"), digest(&display));
    }
}

/// Issue 33: in the value format an X-ray or MIP pixel travels as its
/// value, 4 bytes, and the viewer maps it to colour: its PNG is the
/// offline renderer's PNG byte for byte, its EXR the offline floats bit for
/// bit; a volume frame in that format is its display bytes, as in RGBA8.
#[test]
fn the_value_format_carries_values_that_map_to_the_offline_png() {
    let scratch = Scratch::new();
    for mode in ["xray", "mip", "volume"] {
        let job = start_job(&scratch, mode, 2);
        let exr = scratch.path(&format!("values-{mode}.exr"));
        let png = scratch.path(&format!("values-{mode}.png"));
        let per_pixel = stream_to(job, "--values", &png, &exr);
        assert!((4.0..4.5).contains(&per_pixel), "{mode}: {per_pixel} B/px");
        let offline_png = render_offline(
            &scratch,
            &format!("values-offline-{mode}"),
            &mode_scene(mode),
            &format!("values-offline-{mode}.png"),
        );
        let (streamed, offline) = (read_png(&png).unwrap(), read_png(&offline_png).unwrap());
        assert!(
            streamed == offline,
            "{mode}: the viewer's mapping of the values differs from render-node's PNG"
        );
        let floats = read_exr(&exr).1;
        if mode != "volume" {
            let offline = offline_exr(&scratch, mode);
            assert!(
                floats
                    .iter()
                    .zip(&offline)
                    .all(|(a, b)| a.map(f32::to_bits) == b.map(f32::to_bits)),
                "{mode}: the streamed values differ from the offline EXR"
            );
        }
    }
}

/// The rendering of `mode`'s scene file: its shading and tolerances.
fn mode_rendering(mode: &str) -> Rendering {
    #[derive(serde::Deserialize)]
    struct SceneRendering {
        shading: protocol::rendering::Shading,
        tolerance: f64,
        #[serde(default = "default_display_tolerance")]
        display_tolerance: f64,
    }
    fn default_display_tolerance() -> f64 {
        protocol::rendering::DEFAULT_DISPLAY_TOLERANCE
    }
    let scene: SceneRendering = toml::from_str(&mode_scene(mode)).unwrap();
    Rendering {
        shading: scene.shading,
        tolerance: scene.tolerance,
        display_tolerance: scene.display_tolerance,
        reduction: None,
    }
}

#[test]
fn a_rendering_sent_by_a_viewer_restarts_the_frame_as_the_scene_with_it_renders() {
    let scratch = Scratch::new();
    // The job starts on the built-in X-ray scene; viewers ask for others.
    let mut job = Job::start(&JobSpec {
        render_ranks: 3,
        ..Default::default()
    })
    .unwrap();
    let ask = |name: &str, rendering: &Rendering, args: &[&str], output: &std::path::Path| {
        let file = scratch.path(&format!("{name}.json"));
        std::fs::write(&file, serde_json::to_vec(rendering).unwrap()).unwrap();
        let mut all = vec!["--rendering", file.to_str().unwrap()];
        all.extend_from_slice(args);
        let result = headless(&job, &all, output).unwrap();
        let stdout = String::from_utf8_lossy(&result.stdout);
        assert!(result.status.success(), "{stdout}\n{}", job.stderr());
    };
    for mode in ["volume", "iso", "mip"] {
        let png = scratch.path(&format!("{mode}.png"));
        ask(mode, &mode_rendering(mode), &[], &png);
        let streamed = read_png(&png).unwrap();
        insta::assert_snapshot!(format!("streamed_{mode}_final"), digest(&streamed));
    }
    // A tolerance leaves subspaces out on every rank: the floats are the
    // offline renderer's with that tolerance, not the exact ones.
    // (The display tolerance off: with both set, the stricter holds.)
    let mut coarse = mode_rendering("xray");
    coarse.tolerance = 0.05;
    coarse.display_tolerance = 0.0;
    let exr = scratch.path("coarse.exr");
    ask("coarse", &coarse, &["--float"], &exr);
    let streamed = read_exr(&exr).1;
    let scene = mode_scene("xray")
        .replace("display_tolerance = 0.5", "display_tolerance = 0.0")
        .replace("\ntolerance = 0.0", "\ntolerance = 0.05");
    assert!(scene.contains("\ntolerance = 0.05") && scene.contains("display_tolerance = 0.0"));
    assert!(same_bits(
        &streamed,
        &offline_exr_of(&scratch, "coarse", &scene)
    ));
    assert!(!same_bits(&streamed, &offline_exr(&scratch, "xray")));
    assert!(job.stop().unwrap().success(), "{}", job.stderr());
}

#[test]
fn a_bad_rendering_file_is_refused_by_the_viewer_with_the_field_named() {
    let scratch = Scratch::new();
    let cases = [
        (
            r#"{"shading": {"step": 0.0, "exposure": 1.0}, "tolerance": 0}"#,
            "shading.step",
        ),
        (
            r#"{"shading": {"step": 0.01, "exposure": 1.0}}"#,
            "missing field `tolerance`",
        ),
        ("not json", "invalid rendering file"),
    ];
    for (i, (text, named)) in cases.into_iter().enumerate() {
        let file = scratch.path(&format!("bad{i}.json"));
        std::fs::write(&file, text).unwrap();
        let out = std::process::Command::new("timeout")
            .args(["-k", "5", "30"])
            .arg(bin("viewer"))
            .args(["--headless", "--connect", "127.0.0.1:9", "--token", "x"])
            .arg("--rendering")
            .arg(&file)
            .args(["-o", "unused.png"])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{stderr}");
        assert!(stderr.contains(named), "{named}: {stderr}");
    }
}

/// The local walk end to end on an adaptive grid that only it can render
/// in time: `genz_discontinuous` refined to level 20 (31 k points; the
/// global walk needs ~5 s a ray). A job with two render ranks streams a
/// complete frame to the headless viewer, and its floats are bit for bit
/// those of `render-node render` of the same scene.
#[test]
fn an_adaptive_grid_refined_to_level_20_streams_the_offline_frame() {
    let scratch = Scratch::new();
    let grid = scratch.path("genz-adaptive.sgrid");
    let built = std::process::Command::new(bin("sgrid"))
        .args([
            "build",
            "--function",
            "genz_discontinuous",
            "--basis",
            "linearBoundary",
        ])
        .args(["--adaptive", "--tolerance", "1e-2", "-o"])
        .arg(&grid)
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&built.stdout);
    assert!(
        said.contains("finest level 20"),
        "{said}{}",
        String::from_utf8_lossy(&built.stderr)
    );
    let text = mode_scene("xray")
        .replace(
            "function = \"blobs\"",
            &format!("dataset = {:?}", grid.to_str().unwrap()),
        )
        .replace("exposure = 6.0", "exposure = 0.05")
        .replace("width = 256", "width = 64")
        .replace("height = 256", "height = 64");
    let text = text
        .lines()
        .filter(|l| !l.starts_with("level = "))
        .collect::<Vec<_>>()
        .join("\n");
    assert!(
        text.contains("dataset") && text.contains("width = 64"),
        "{text}"
    );
    let scene = scratch.path("genz-adaptive.toml");
    std::fs::write(&scene, &text).unwrap();
    let mut job = Job::start(&JobSpec {
        render_ranks: 2,
        relay_args: &["--scene", scene.to_str().unwrap()],
        ..Default::default()
    })
    .unwrap();
    let exr = scratch.path("streamed.exr");
    let png = scratch.path("streamed.png");
    let result = headless(&job, &["--float", "-o", png.to_str().unwrap()], &exr).unwrap();
    let stdout = String::from_utf8_lossy(&result.stdout);
    assert!(result.status.success(), "{stdout}\n{}", job.stderr());
    assert!(job.stop().unwrap().success(), "{}", job.stderr());
    let streamed = read_exr(&exr).1;
    let offline = offline_exr_of(&scratch, "genz-adaptive", &text);
    assert_eq!(streamed.len(), offline.len());
    assert!(
        same_bits(&streamed, &offline),
        "streamed floats differ from the offline EXR"
    );
    // Not a blank frame: the field's jump shows.
    let values: Vec<f32> = streamed.iter().map(|p| p[0]).collect();
    let (low, high) = values
        .iter()
        .fold((f32::MAX, f32::MIN), |(l, h), &v| (l.min(v), h.max(v)));
    assert!(high > 10.0 * low.max(1e-3), "{low}..{high}");
}
