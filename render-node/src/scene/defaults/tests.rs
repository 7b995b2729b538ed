use super::*;
use crate::camera::CameraRays;
use protocol::View;

fn project_inside(world: &WorldBox, camera: Camera, width: u32, height: u32) -> f64 {
    // The largest |image coordinate| (1 = the image's edge) of a corner.
    let view = View {
        camera,
        width,
        height,
        pixel_format: Default::default(),
    };
    let frame = view.camera_frame().unwrap();
    let _ = CameraRays::new(&view).unwrap();
    let mut extent: f64 = 0.0;
    for k in 0..8 {
        let corner = DVec3::new(
            if k & 1 == 0 {
                world.min[0]
            } else {
                world.max[0]
            },
            if k & 2 == 0 {
                world.min[1]
            } else {
                world.max[1]
            },
            if k & 4 == 0 {
                world.min[2]
            } else {
                world.max[2]
            },
        ) - frame.eye;
        let depth = corner.dot(frame.forward);
        assert!(depth > 0.0, "a corner behind the eye");
        let u = corner.dot(frame.right) / depth / frame.half_width;
        let v = corner.dot(frame.up) / depth / frame.half_height;
        extent = extent.max(u.abs()).max(v.abs());
    }
    extent
}

#[test]
fn the_framing_camera_shows_every_corner_with_a_five_percent_margin() {
    let boxes = [
        WorldBox::default(),
        WorldBox {
            min: [-98.0, -134.0, -72.0],
            max: [98.0, 98.0, 116.0],
        },
        WorldBox {
            min: [0.0, 0.0, 0.0],
            max: [1.0, 1.0, 1e-3],
        },
        WorldBox {
            min: [1e6, 1e6, 1e6],
            max: [1e6 + 50.0, 1e6 + 1.0, 1e6 + 1.0],
        },
    ];
    for world in &boxes {
        for (w, h) in [(256, 256), (800, 200), (100, 700)] {
            for (direction, up) in [
                ([1.6, 1.0, 2.1], [0.0, 1.0, 0.0]),
                ([1.6, 2.1, 1.0], [0.0, 0.0, 1.0]),
            ] {
                let camera = framing_camera(world, direction, up, w, h);
                let extent = project_inside(world, camera, w, h);
                // Inside, and tight: the outermost corner is within the
                // 5 % margin of the edge (perspective makes it a little
                // less than 1/1.05).
                assert!(extent <= 1.0, "{world:?} {w}x{h}: {extent}");
                assert!(extent > 0.9, "{world:?} {w}x{h}: {extent}");
            }
        }
    }
}

fn facts(world: WorldBox, range: [f64; 2], samples: Vec<f64>) -> DataFacts {
    DataFacts::new(world, range, samples)
}

#[test]
fn transfer_points_are_sorted_inside_the_value_range_even_for_constant_data() {
    let ramp: Vec<f64> = (0..1000).map(|i| 100.0 + 0.2 * i as f64).collect();
    let cases = [
        facts(WorldBox::default(), [100.0, 300.0], ramp),
        facts(WorldBox::default(), [5.0, 5.0], vec![5.0; 100]),
        facts(WorldBox::default(), [0.0, 0.0], vec![0.0; 100]),
        facts(
            WorldBox::default(),
            [-1e300, 1e300],
            vec![-1e300, 0.0, 1e300],
        ),
        facts(WorldBox::default(), [0.0, 1.0], vec![f64::NAN, 0.5]),
        facts(WorldBox::default(), [0.0, 1.0], vec![]),
    ];
    for facts in &cases {
        let points = transfer(facts);
        protocol::rendering::transfer::validate(&points).unwrap();
        let [low, high] = facts.value_range;
        if high > low {
            for p in &points {
                assert!(p.value >= low && p.value <= high, "{facts:?}: {p:?}");
            }
        }
        // Clear at the low end; a signed field's is clear around 0.
        if !facts.is_signed() {
            assert_eq!(points[0].density, 0.0);
        }
        let exposure = exposure(Mode::Xray, facts);
        assert!(exposure.is_finite() && exposure > 0.0, "{facts:?}");
        let iso = isosurfaces(facts);
        assert!(iso[0].value.is_finite());
    }
    // The ramp's 2nd and 98th percentiles.
    let points = transfer(&cases[0]);
    assert!((points[0].value - 104.0).abs() < 0.3, "{points:?}");
    assert!((points[3].value - 296.0).abs() < 0.3, "{points:?}");
}

#[test]
fn exposures_put_a_typical_ray_at_three_quarters_grey() {
    let world = WorldBox::default();
    let f = facts(world, [0.0, 2.0], vec![1.0; 64]);
    // X-ray: the 98th percentile (1) over the unit cube's mean chord 2/3.
    let k = exposure(Mode::Xray, &f);
    let grey = 1.0 - (-k * 1.0 * 2.0 / 3.0).exp();
    assert!((grey - TYPICAL_GREY).abs() < 1e-12, "{grey}");
    let k = exposure(Mode::Mip, &f);
    assert!((1.0 - (-k).exp() - TYPICAL_GREY).abs() < 1e-12);
    // Nothing positive: the built-in scene's exposure.
    let negative = facts(world, [-2.0, -1.0], vec![-1.0; 64]);
    assert_eq!(exposure(Mode::Xray, &negative), 6.0);
    assert_eq!(exposure(Mode::Mip, &negative), 6.0);
}

#[test]
fn the_step_is_a_256th_of_the_shortest_side() {
    assert_eq!(step(&WorldBox::default()), 1.0 / 256.0);
    let flat = WorldBox {
        min: [0.0; 3],
        max: [200.0, 100.0, 2.56],
    };
    assert_eq!(step(&flat), 0.01);
}

/// A head in its box, as an MRI is: 60 % background at 0 (with a little
/// noise), skin and tissue at 80-200. The median is background, so an
/// iso-surface there is a speckled box; Otsu's threshold lies between
/// the two, where the head begins.
#[test]
fn the_default_iso_surface_is_where_the_structure_begins_not_the_background() {
    let mut samples: Vec<f64> = (0..6000).map(|i| (i % 7) as f64 * 0.5).collect();
    samples.extend((0..4000).map(|i| 80.0 + (i % 121) as f64));
    let f = facts(WorldBox::default(), [0.0, 200.0], samples);
    assert!(f.percentile(50.0) < 4.0, "the median is background");
    let iso = isosurfaces(&f);
    assert_eq!(iso.len(), 1);
    assert!(iso[0].value > 3.0 && iso[0].value <= 80.0, "{iso:?}");
}

/// A statistical map (t-values, -7.9 to 7.9, mostly near 0): one surface
/// each side of 0, at the same |value|, warm above and cool below, both
/// off the near-zero background.
#[test]
fn a_signed_field_gets_a_surface_each_side_of_zero() {
    let mut samples: Vec<f64> = (0..8000).map(|i| ((i % 41) as f64 - 20.0) * 0.01).collect();
    samples.extend((0..1000).map(|i| 3.0 + (i % 49) as f64 * 0.1));
    samples.extend((0..1000).map(|i| -3.0 - (i % 49) as f64 * 0.1));
    let f = facts(WorldBox::default(), [-7.9, 7.9], samples);
    assert!(f.is_signed());
    let iso = isosurfaces(&f);
    assert_eq!(iso.len(), 2, "{iso:?}");
    assert_eq!(iso[0].value, -iso[1].value);
    assert!(iso[0].value > 0.2 && iso[0].value <= 3.0, "{iso:?}");
    assert!(iso[0].color[0] > iso[0].color[2] && iso[1].color[2] > iso[1].color[0]);
    // A few stray negatives do not make a field signed.
    let mut mostly_positive: Vec<f64> = (0..1000).map(|i| i as f64).collect();
    mostly_positive.push(-1.0);
    let f = facts(WorldBox::default(), [-1.0, 999.0], mostly_positive);
    assert!(!f.is_signed());
    assert_eq!(isosurfaces(&f).len(), 1);
}
