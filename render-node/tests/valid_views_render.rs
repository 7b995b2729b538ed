//! The relay forwards a view once `View::validate` accepts it, and a rank
//! that fails on a view ends the whole job. So: every view `validate`
//! accepts must render, in every mode and method, to finite pixels.

use proptest::prelude::*;
use protocol::rendering::{Method, Mode};
use protocol::{Camera, View};
use render_node::camera::CameraRays;
use render_node::model::Model;
use render_node::scene::Scene;
use render_node::shading::Trace;
use std::sync::OnceLock;

/// The scene files' shadings (X-ray, volume, iso), over one small grid.
fn scenes() -> &'static (Model, Vec<protocol::rendering::Shading>) {
    static SCENES: OnceLock<(Model, Vec<protocol::rendering::Shading>)> = OnceLock::new();
    SCENES.get_or_init(|| {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes");
        let mut shadings = Vec::new();
        for name in ["blobs.toml", "blobs-volume.toml", "blobs-iso.toml"] {
            let scene = Scene::from_bytes(&std::fs::read(dir.join(name)).unwrap()).unwrap();
            for method in [Method::Exact, Method::Sampled] {
                let mut shading = scene.shading.clone();
                shading.method = method;
                // Coarse samples: the views are what is under test.
                shading.step = 0.05;
                shadings.push(shading);
            }
        }
        let mut mip = shadings[0].clone();
        mip.mode = Mode::Mip;
        shadings.push(mip);
        let scene = Scene {
            level: Some(4),
            ..Scene::default()
        };
        (scene.build_model().unwrap(), shadings)
    })
}

/// Any f64 with a bias to the extremes a hostile client would pick.
fn coordinate() -> impl Strategy<Value = f64> {
    prop_oneof![
        -3.0f64..3.0,
        (-300i32..300, -1.0f64..1.0).prop_map(|(e, m)| m * 10f64.powi(e)),
        Just(0.0),
        Just(0.5),
        Just(1.0),
        Just(1e12),
        Just(-1e12),
        Just(f64::MIN_POSITIVE),
        any::<f64>(),
    ]
}

fn view() -> impl Strategy<Value = View> {
    let vector = || proptest::array::uniform3(coordinate());
    (
        vector(),
        vector(),
        vector(),
        prop_oneof![0.0f64..180.0, Just(179.99999), Just(1e-300), any::<f64>()],
        proptest::option::of(prop_oneof![coordinate(), Just(1e-320)]),
        (1u32..6, 1u32..6),
    )
        .prop_map(
            |(eye, target, up, fov, orthographic_height, (width, height))| View {
                camera: Camera {
                    eye,
                    target,
                    up,
                    vertical_fov_deg: fov,
                    orthographic_height,
                },
                width,
                height,
                pixel_format: Default::default(),
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]

    #[test]
    fn every_view_validate_accepts_renders_to_finite_pixels(view in view()) {
        if view.validate().is_err() {
            return Ok(());
        }
        let rays = CameraRays::new(&view).expect("validate accepted it");
        let (model, shadings) = scenes();
        for y in 0..view.height {
            for x in 0..view.width {
                let ray = rays.ray(x, y);
                prop_assert!(ray.origin.is_finite() && ray.direction.is_finite(), "{ray:?}");
                for shading in shadings {
                    let traced = shading.trace(model, &ray);
                    prop_assert!(traced.value.is_finite(), "{view:?} {shading:?}");
                    prop_assert!(traced.rgba.iter().all(|c| c.is_finite()));
                }
            }
        }
    }
}

/// The views of issue 16 that aborted every rank are now refused.
#[test]
fn the_views_that_aborted_every_rank_are_refused() {
    let good = View {
        camera: Camera {
            eye: [2.0, 1.5, 2.5],
            target: [0.5; 3],
            up: [0.0, 1.0, 0.0],
            vertical_fov_deg: 26.0,
            orthographic_height: None,
        },
        width: 64,
        height: 64,
        pixel_format: Default::default(),
    };
    let with = |change: fn(&mut Camera)| {
        let mut view = good;
        change(&mut view.camera);
        view
    };
    for bad in [
        with(|c| c.up = [-1.5, -1.0, -2.0]),
        with(|c| c.up = [0.0; 3]),
        with(|c| c.up = [0.0, 1e-300, 0.0]),
        with(|c| c.eye = [1e300, 1e300, 1e300]),
    ] {
        let refusal = bad.validate().unwrap_err();
        assert_eq!(CameraRays::new(&bad).unwrap_err(), refusal);
    }
}

/// The property above is not vacuous: many of the views it draws are
/// accepted.
#[test]
fn the_drawn_views_are_often_valid() {
    use proptest::strategy::ValueTree;
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let strategy = view();
    let accepted = (0..4000)
        .filter(|_| {
            let view = strategy.new_tree(&mut runner).unwrap().current();
            view.validate().is_ok()
        })
        .count();
    assert!(accepted > 400, "only {accepted} of 4000 views are valid");
    eprintln!("{accepted} of 4000 drawn views are valid");
}
