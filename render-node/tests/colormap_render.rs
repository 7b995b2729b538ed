//! A user's colour map, end to end: `render-node render --scene` of a scene
//! with `colormap = "viridis"` writes a PNG whose every pixel is viridis of
//! the grey level of the raw value the same command writes to an EXR; a
//! scene naming an unknown map is refused, listing the known ones.
//!
//! Runs the real binary (bounded by `timeout`), as a user would.

use protocol::rendering::{Colormap, Shading};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Seconds one `render-node render` of the 64² scene may take (it takes
/// well under one; the margin is for a loaded 2-core machine).
const TIME_LIMIT_S: u32 = 120;

const EXPOSURE: f64 = 8.0;

fn scene(colormap: &str) -> String {
    format!(
        "function = \"blobs\"\nlevel = 5\ndisplay_tolerance = 0.0\n\
         [view]\nwidth = 64\nheight = 64\n\
         [shading]\nmode = \"xray\"\nexposure = {EXPOSURE}\ncolormap = \"{colormap}\"\n"
    )
}

fn folder(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn render(scene: &Path, output: &Path) -> Output {
    Command::new("timeout")
        .args(["-k", "5", &TIME_LIMIT_S.to_string()])
        .arg(env!("CARGO_BIN_EXE_render-node"))
        .arg("render")
        .arg("--scene")
        .arg(scene)
        .args(["--threads", "2", "-o"])
        .arg(output)
        .output()
        .expect("running render-node")
}

fn read_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut rgba = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut rgba).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgba);
    rgba.truncate(info.buffer_size());
    (info.width, info.height, rgba)
}

/// The R channel of an RGBA float file, row-major.
fn read_exr_values(path: &Path) -> Vec<f32> {
    let image = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |resolution, _| vec![0f32; resolution.width() * resolution.height()],
        |values: &mut Vec<f32>, position, (r, _g, _b, _a): (f32, f32, f32, f32)| {
            let width = 64;
            values[position.y() * width + position.x()] = r;
        },
    )
    .unwrap();
    image.layer_data.channel_data.pixels
}

#[test]
fn a_viridis_scene_renders_viridis_of_the_grey_level() {
    let dir = folder("colormap-viridis");
    let scene_path = dir.join("viridis.toml");
    std::fs::write(&scene_path, scene("viridis")).unwrap();
    let (png_path, exr_path) = (dir.join("viridis.png"), dir.join("viridis.exr"));
    for output in [&png_path, &exr_path] {
        let run = render(&scene_path, output);
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
    }
    let (width, height, rgba) = read_png(&png_path);
    assert_eq!((width, height), (64, 64));
    let values = read_exr_values(&exr_path);
    let shading = Shading {
        exposure: EXPOSURE,
        colormap: Colormap::Viridis,
        ..Shading::default()
    };
    // The EXR holds the value as f32: its rounding (2^-24 relative) can
    // move a channel across an 8-bit rounding boundary, so a channel may
    // differ by 1; the count of exact pixels shows that is rare.
    let mut exact = 0;
    for (i, (pixel, &value)) in rgba.chunks(4).zip(&values).enumerate() {
        let [r, g, b] = shading.display_color(value as f64);
        let expected = [r, g, b, 1.0].map(|c| (c * 255.0).round() as u8);
        let off = pixel
            .iter()
            .zip(expected)
            .map(|(a, b)| a.abs_diff(b))
            .max()
            .unwrap();
        assert!(
            off <= 1,
            "pixel {i}: {pixel:?}, viridis of value {value} is {expected:?}"
        );
        exact += (off == 0) as usize;
    }
    assert!(exact * 100 >= rgba.len() / 4 * 99, "{exact} exact");
    // Really viridis, not grey: misses are viridis' dark purple, the
    // brightest ray is far along the map (yellow-green).
    let corner = &rgba[..4];
    assert_eq!(corner, [68, 1, 84, 255], "viridis at 0");
    let brightest = values.iter().copied().fold(0f32, f32::max) as f64;
    assert!(shading.grey(brightest) > 0.6, "{brightest}");
    eprintln!(
        "{exact} of {} pixels exact; {}",
        values.len(),
        png_path.display()
    );
}

#[test]
fn a_scene_with_an_unknown_colormap_is_refused_listing_the_known_ones() {
    let dir = folder("colormap-unknown");
    let cases = [
        ("jet.toml", scene("jet"), "unknown colormap \"jet\""),
        (
            "number.toml",
            scene("viridis").replace("\"viridis\"", "3"),
            "colormap",
        ),
    ];
    for (name, text, says) in cases {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let run = render(&path, &dir.join("never.png"));
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(1), "{name}: {stderr}");
        assert!(stderr.contains(says), "{name}: {stderr}");
        assert!(stderr.contains(name), "{name} names the file: {stderr}");
        if name == "jet.toml" {
            assert!(
                stderr.contains("grey, viridis, inferno, cool_to_warm"),
                "{stderr}"
            );
        }
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(!dir.join("never.png").exists());
    }
}

/// The display tolerance's promise holds through a colour map: its steepest
/// slope is counted (`model::tolerance`), so with half an 8-bit step every
/// channel of every pixel stays within 1 of the exact render (both
/// tolerances 0), in X-ray and MIP, for every map. Blobs at level 8, 48².
#[test]
fn half_a_step_keeps_every_colour_mapped_pixel_within_1_of_the_exact_render() {
    use render_node::render::render_frame;
    use render_node::scene::Scene;
    let threads = render_node::render::default_threads();
    for mode in ["xray", "mip"] {
        for colormap in Colormap::ALL {
            let text = format!(
                "function = \"blobs\"\nlevel = 8\n[view]\nwidth = 48\nheight = 48\n\
                 [shading]\nmode = \"{mode}\"\nexposure = 6.0\ncolormap = \"{colormap}\"\n"
            );
            let mut scene = Scene::from_bytes(text.as_bytes()).unwrap();
            assert_eq!(scene.shading.colormap, colormap);
            scene.display_tolerance = 0.0;
            let mut model = scene.build_model().unwrap();
            let exact = render_frame(&model, &scene.shading, &scene.view, threads).unwrap();
            scene.display_tolerance = 0.5;
            model.prepare(&scene.rendering(), &scene.view).unwrap();
            let within = render_frame(&model, &scene.shading, &scene.view, threads).unwrap();
            let off = exact
                .rgba
                .iter()
                .zip(&within.rgba)
                .map(|(a, b)| a.abs_diff(*b))
                .max()
                .unwrap();
            assert!(off <= 1, "{mode} {colormap}: a channel off by {off}");
        }
    }
}
