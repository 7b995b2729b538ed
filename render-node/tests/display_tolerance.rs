//! The display tolerance's promise, on every scene in `scenes/` at levels 8
//! to 12: with half an 8-bit step (the default), every 8-bit channel of
//! every pixel is within 1 of the exact render (both tolerances 0), and the
//! walk does no more work than the exact one. Renders at 48x48 so that the
//! level-12 grids stay affordable; prints how many pixels differ at all and
//! the work saved.

use render_node::render::render_frame;
use render_node::scene::Scene;

const SIZE: u32 = 48;

fn scenes() -> Vec<(String, Scene)> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes");
    let mut paths: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    paths.sort();
    assert!(paths.len() >= 6, "{paths:?}");
    paths
        .into_iter()
        .map(|p| {
            let scene = Scene::from_bytes(&std::fs::read(&p).unwrap()).unwrap();
            (p.file_name().unwrap().to_string_lossy().into_owned(), scene)
        })
        .collect()
}

#[test]
fn half_a_step_keeps_every_8_bit_pixel_within_1_of_the_exact_render() {
    let threads = render_node::render::default_threads();
    for (name, mut scene) in scenes() {
        assert!(scene.function.is_some(), "{name}: a built-in function");
        scene.view.width = SIZE;
        scene.view.height = SIZE;
        // A scene of more axes reduces to 3D grids of its level: levels 6
        // and 8 (its own), since a 4D level-12 grid would hold 12 M points.
        let levels: &[u32] = match scene.dimensions.unwrap_or(3) {
            3 => &[8, 10, 12],
            _ => &[6, 8],
        };
        for &level in levels {
            scene.level = Some(level);
            scene.tolerance = 0.0;
            scene.display_tolerance = 0.0;
            let mut model = scene.build_model().unwrap();
            let exact = render_frame(&model, &scene.shading, &scene.view, threads).unwrap();
            scene.display_tolerance = 0.5;
            model.prepare(&scene.rendering(), &scene.view).unwrap();
            let within = render_frame(&model, &scene.shading, &scene.view, threads).unwrap();
            let mut differ = 0;
            for (p, (a, b)) in exact.rgba.chunks(4).zip(within.rgba.chunks(4)).enumerate() {
                let off = a.iter().zip(b).map(|(x, y)| x.abs_diff(*y)).max().unwrap();
                assert!(
                    off <= 1,
                    "{name} level {level}: pixel {p} {a:?} against exact {b:?} ({})",
                    model.describe_walk()
                );
                differ += (off > 0) as usize;
            }
            let work = |f: &render_node::render::Frame| f.cost.iter().sum::<u64>();
            assert!(work(&within) <= work(&exact), "{name} level {level}");
            eprintln!(
                "{name} level {level}: {differ} of {} pixels differ (by 1), work {:.3} of exact; {}",
                SIZE * SIZE,
                work(&within) as f64 / work(&exact) as f64,
                model.describe_walk()
            );
        }
    }
}
