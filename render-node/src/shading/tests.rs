use super::*;
use glam::DVec3;
use protocol::rendering::Colormap;
use sparse_grid::RegularGrid;

fn xray(method: Method, step: f64) -> Shading {
    Shading {
        mode: Mode::Xray,
        method,
        step,
        exposure: 1.0,
        saturation: 0.99,
        ..Shading::default()
    }
}

#[test]
fn integral_of_a_tensor_product_hat_along_an_axis() {
    // f = hat(x) hat(y) hat(z) of level 1 (the single level-1 point): on
    // the line x = y = 1/2 the integral over z is the hat's area, 1/2.
    let grid = Model::exact(
        RegularGrid::from_function(1, |x| {
            x.iter().map(|&c| 1.0 - (2.0 * c - 1.0).abs()).product()
        })
        .unwrap(),
    );
    let ray = Ray {
        origin: DVec3::new(0.5, 0.5, -1.0),
        direction: DVec3::Z,
    };
    let Traced {
        value: integral,
        cost,
        ..
    } = xray(Method::Sampled, 1.0 / 64.0).trace(&grid, &ray);
    assert_eq!(cost, 64);
    // The midpoint rule is exact for a hat whose kink lies on a sample
    // boundary: 32 steps each side.
    assert!((integral - 0.5).abs() < 1e-14, "{integral}");
    let exact = xray(Method::Exact, 1.0).trace(&grid, &ray).value;
    assert!((exact - 0.5).abs() < 1e-15, "{exact}");
}

#[test]
fn exact_and_finely_sampled_integrals_agree_on_the_default_scene() {
    let grid = Model::exact(RegularGrid::from_function(5, sparse_grid::analytic::blobs).unwrap());
    let ray = Ray {
        origin: DVec3::new(2.1, 1.5, 2.6),
        direction: (DVec3::splat(0.45) - DVec3::new(2.1, 1.5, 2.6)).normalize(),
    };
    let Traced {
        value: exact,
        cost: work,
        ..
    } = xray(Method::Exact, 1.0).trace(&grid, &ray);
    let sampled = xray(Method::Sampled, 1e-4).trace(&grid, &ray).value;
    // Midpoint error ~ h^2/24 |f''| L with h = 1e-4: far below 1e-7.
    assert!((exact - sampled).abs() < 1e-7, "{exact} against {sampled}");
    assert!(work > 0);
}

#[test]
fn a_ray_that_misses_costs_nothing_and_is_black() {
    let grid = Model::exact(RegularGrid::from_function(2, |_| 1.0).unwrap());
    let ray = Ray {
        origin: DVec3::new(2.0, 2.0, 2.0),
        direction: DVec3::X,
    };
    for method in [Method::Exact, Method::Sampled] {
        let x = xray(method, 0.01);
        let traced = x.trace(&grid, &ray);
        assert_eq!((traced.value, traced.cost), (0.0, 0));
        assert_eq!(x.shade(&grid, &ray), [0, 0, 0, 255]);
    }
}

#[test]
fn the_exact_maximum_is_at_least_every_sample_and_close_to_a_fine_one() {
    let grid = Model::exact(RegularGrid::from_function(6, sparse_grid::analytic::blobs).unwrap());
    let ray = Ray {
        origin: DVec3::new(-1.0, 0.38, 0.4),
        direction: DVec3::X,
    };
    let mip = |method, step| {
        Shading {
            mode: Mode::Mip,
            ..xray(method, step)
        }
        .trace(&grid, &ray)
        .value
    };
    let exact = mip(Method::Exact, 1.0);
    for step in [1e-1, 1e-2, 1e-3] {
        assert!(mip(Method::Sampled, step) <= exact + 1e-15, "step {step}");
    }
    // The maximum can sit on a kink (a plane crossing), where sampling
    // converges only linearly: within |f'| h / 2 (|f'| < 20 here).
    assert!(exact - mip(Method::Sampled, 1e-4) < 1e-3);
    // At least the interpolant at the first blob's centre, on the ray.
    let centre = grid.evaluate([0.32, 0.38, 0.4]);
    assert!(
        exact >= centre && exact < centre + 0.05,
        "{exact} against {centre}"
    );
}

fn colour_shading(mode: Mode, method: Method) -> Shading {
    Shading {
        mode,
        method,
        step: 1.0 / 200.0,
        transfer: vec![
            ControlPoint {
                value: 0.1,
                color: [0.0, 0.2, 1.0],
                density: 0.0,
            },
            ControlPoint {
                value: 0.8,
                color: [1.0, 0.8, 0.2],
                density: 40.0,
            },
        ],
        isosurfaces: vec![
            IsoSurface {
                value: 0.3,
                color: [0.2, 0.4, 1.0],
                opacity: 0.4,
            },
            IsoSurface {
                value: 0.7,
                color: [1.0, 0.6, 0.2],
                opacity: 0.8,
            },
        ],
        background: [0.1, 0.1, 0.1],
        ..xray(method, 1.0)
    }
}

/// Rays from the default camera through the cube.
fn camera_rays() -> Vec<Ray> {
    let eye = DVec3::new(2.1, 1.5, 2.6);
    (0..40)
        .map(|k| {
            let target = DVec3::new(0.2 + 0.015 * k as f64, 0.3 + 0.01 * k as f64, 0.5);
            Ray {
                origin: eye,
                direction: (target - eye).normalize(),
            }
        })
        .collect()
}

fn blobs_model(level: u32) -> Model {
    Model::exact(RegularGrid::from_function(level, sparse_grid::analytic::blobs).unwrap())
}

#[test]
fn volume_samples_from_the_cubics_equal_pointwise_samples() {
    // Same sample positions, so exact and sampled differ only by rounding,
    // and skipping transparent segments changes nothing.
    let model = blobs_model(6);
    let (exact, sampled) = (
        colour_shading(Mode::Volume, Method::Exact),
        colour_shading(Mode::Volume, Method::Sampled),
    );
    let mut opaque = 0;
    for ray in camera_rays() {
        let (a, b) = (exact.trace(&model, &ray), sampled.trace(&model, &ray));
        for c in 0..4 {
            assert!((a.rgba[c] - b.rgba[c]).abs() < 1e-12, "{a:?} against {b:?}");
        }
        assert!(
            a.cost < b.cost,
            "exact {} against sampled {}",
            a.cost,
            b.cost
        );
        opaque += (a.value > 0.5) as u32;
    }
    assert!(opaque > 5, "the rays should see the blobs");
}

#[test]
fn early_termination_costs_at_most_one_minus_saturation() {
    let model = blobs_model(6);
    for mode in [Mode::Volume, Mode::Iso] {
        let stopped = Shading {
            saturation: 0.95,
            ..colour_shading(mode, Method::Exact)
        };
        let unstopped = Shading {
            saturation: 1.0,
            ..stopped.clone()
        };
        let mut cheaper = 0;
        for ray in camera_rays() {
            let (a, b) = (stopped.trace(&model, &ray), unstopped.trace(&model, &ray));
            for c in 0..3 {
                assert!(
                    (a.rgba[c] - b.rgba[c]).abs() <= 1.0 - stopped.saturation + 1e-12,
                    "{mode:?}: {a:?} against {b:?}"
                );
            }
            assert!(a.cost <= b.cost);
            cheaper += (a.cost < b.cost) as u32;
        }
        assert!(
            cheaper > 0,
            "{mode:?}: early termination never stopped a ray"
        );
    }
}

#[test]
fn iso_hits_are_where_fine_sampling_finds_them() {
    // An opaque surface: the pixel shows the first hit only, so exact and
    // finely sampled colours differ by the normal's change over the hit
    // positions' difference (linear interpolation: O(h^2)).
    let model = blobs_model(7);
    let mut surface = colour_shading(Mode::Iso, Method::Exact);
    surface.isosurfaces.truncate(1);
    surface.isosurfaces[0].opacity = 1.0;
    let fine = Shading {
        method: Method::Sampled,
        step: 1e-4,
        ..surface.clone()
    };
    let mut hits = 0;
    for ray in camera_rays() {
        let (a, b) = (surface.trace(&model, &ray), fine.trace(&model, &ray));
        assert_eq!(a.value, b.value, "hit in one method only");
        if a.value > 0.0 {
            hits += 1;
            for c in 0..3 {
                assert!((a.rgba[c] - b.rgba[c]).abs() < 2e-2, "{a:?} against {b:?}");
            }
        }
    }
    assert!(hits > 5);
}

#[test]
fn an_iso_value_at_a_peak_is_a_touch_and_a_flat_field_at_the_iso_value_shows_nothing() {
    // f = hat(x) hat(y) hat(z): a single peak of 1 at the centre, a grid
    // value. The ray through it touches the level-1 surface there.
    let peak = Model::exact(
        RegularGrid::from_function(3, |x| {
            x.iter().map(|&c| 1.0 - (2.0 * c - 1.0).abs()).product()
        })
        .unwrap(),
    );
    let through_centre = Ray {
        origin: DVec3::new(0.5, 0.5, -2.0),
        direction: DVec3::Z,
    };
    let surface = |value| Shading {
        isosurfaces: vec![IsoSurface {
            value,
            color: [1.0; 3],
            opacity: 1.0,
        }],
        ..colour_shading(Mode::Iso, Method::Exact)
    };
    let touched = surface(1.0).trace(&peak, &through_centre);
    assert_eq!(touched.value, 0.0, "a touch is no surface: {touched:?}");
    assert_eq!(touched.rgba, [0.1, 0.1, 0.1, 1.0]);
    let crossed = surface(0.999).trace(&peak, &through_centre);
    assert_eq!(crossed.value, 1.0);
    assert!(crossed.rgba.iter().all(|c| c.is_finite()));
    // The zero field equals the iso-value 0 everywhere: no crossing at all.
    let zero = Model::exact(RegularGrid::new(4).unwrap());
    let flat = surface(0.0).trace(&zero, &through_centre);
    assert_eq!(flat.value, 0.0);
    assert_eq!(flat.rgba, [0.1, 0.1, 0.1, 1.0]);
}

#[test]
fn discontinuous_data_gives_one_surface_per_jump() {
    // A step at x = 0.4 sampled on the grid: the interpolant ramps over one
    // finest cell, and a ray along x crosses the level 1/2 there once.
    let step = Model::exact(
        RegularGrid::from_function(6, |x| if x[0] < 0.4 { 0.0 } else { 1.0 }).unwrap(),
    );
    let along_x = Ray {
        origin: DVec3::new(-1.0, 0.5, 0.5),
        direction: DVec3::X,
    };
    let mut crossings = Vec::new();
    let mut finder = sparse_grid::LevelCrossings::new(0.5, 1e-10);
    for segment in step.walk(&along_x, 1.0, 2.0) {
        finder.push(&segment, &mut crossings);
    }
    finder.finish(&mut crossings);
    // Rising at the jump, falling again where the interior basis returns
    // to 0 near the face x = 1.
    assert_eq!(crossings.len(), 2, "{crossings:?}");
    let jump = crossings[0].s - 1.0;
    assert!(
        crossings[0].rising && (jump - 0.4).abs() < 1.0 / 64.0,
        "{jump}"
    );
    let mut exact = colour_shading(Mode::Iso, Method::Exact);
    exact.isosurfaces = vec![IsoSurface {
        value: 0.5,
        color: [1.0; 3],
        opacity: 0.5,
    }];
    let traced = exact.trace(&step, &along_x);
    assert!(
        (traced.value - 0.75).abs() < 1e-12,
        "two half-opaque layers: {traced:?}"
    );
}

/// Every mode renders adaptive grids and the other bases: a regular grid
/// stored as an adaptive one shades like the regular grid (every mode, the
/// same interpolant walked through hash look-ups instead of the compact
/// layout: 1e-12), and an adaptive modlinear grid's exact X-ray agrees with
/// fine midpoint sampling of it.
#[test]
fn adaptive_grids_and_other_bases_render_in_every_mode() {
    use sparse_grid::{AdaptiveGrid, Basis};
    let regular = RegularGrid::sample(
        Basis::LinearBoundary,
        5,
        sparse_grid::analytic::blobs,
        |_, _| {},
    )
    .unwrap();
    let adaptive = Model::exact(AdaptiveGrid::from_regular(&regular));
    let regular = Model::exact(regular);
    for mode in [Mode::Xray, Mode::Mip, Mode::Volume, Mode::Iso] {
        let shading = colour_shading(mode, Method::Exact);
        for ray in camera_rays() {
            let (a, b) = (
                shading.trace(&adaptive, &ray),
                shading.trace(&regular, &ray),
            );
            assert!(
                (a.value - b.value).abs() < 1e-12,
                "{mode:?}: {} against {}",
                a.value,
                b.value
            );
            for (x, y) in a.rgba.iter().zip(b.rgba) {
                assert!(
                    (x - y).abs() < 1e-9,
                    "{mode:?}: {:?} against {:?}",
                    a.rgba,
                    b.rgba
                );
            }
        }
    }
    let (refined, _) = AdaptiveGrid::refine_to_tolerance(
        Basis::ModLinear,
        2,
        sparse_grid::analytic::genz_continuous,
        1e-2,
        100_000,
    )
    .unwrap();
    let model = Model::exact(refined);
    for ray in camera_rays().into_iter().step_by(8) {
        let exact = xray(Method::Exact, 1.0).trace(&model, &ray).value;
        let sampled = xray(Method::Sampled, 2e-5).trace(&model, &ray).value;
        assert!((exact - sampled).abs() < 1e-6, "{exact} against {sampled}");
    }
}

/// X-ray and MIP pixels are the colour map of the grey level, the float
/// pixel stays the raw value, and a ray that misses shows the map's low
/// end (grey's black). Exact: the same f64 operations as
/// `Shading::display_color`.
#[test]
fn xray_and_mip_pixels_are_the_colour_map_of_the_grey_level() {
    use protocol::rendering::Colormap;
    let grid = Model::exact(RegularGrid::from_function(5, sparse_grid::analytic::blobs).unwrap());
    let through = Ray {
        origin: DVec3::new(2.1, 1.5, 2.6),
        direction: (DVec3::splat(0.45) - DVec3::new(2.1, 1.5, 2.6)).normalize(),
    };
    let misses = Ray {
        origin: DVec3::new(2.0, 2.0, 2.0),
        direction: DVec3::X,
    };
    for mode in [Mode::Xray, Mode::Mip] {
        let grey = Shading {
            mode,
            ..xray(Method::Exact, 1.0)
        };
        for colormap in Colormap::ALL {
            let shading = Shading {
                colormap,
                ..grey.clone()
            };
            let traced = shading.trace(&grid, &through);
            let gray = grey.trace(&grid, &through);
            assert_eq!(traced.value, gray.value, "{mode} {colormap}");
            assert!(traced.value > 0.0);
            // The colour of the value as it travels, an f32.
            let travels = f64::from(traced.value as f32);
            let [r, g, b] = colormap.at(grey.grey(travels));
            assert_eq!(traced.rgba, [r, g, b, 1.0], "{mode} {colormap}");
            let v = traced.value as f32;
            assert_eq!(shading.float_pixel(&traced), [v, v, v, 1.0]);
            let [r, g, b] = colormap.at(0.0);
            assert_eq!(shading.trace(&grid, &misses).rgba, [r, g, b, 1.0]);
        }
        // Grey is what it always was: the grey level in every channel.
        let g = grey.grey(f64::from(grey.trace(&grid, &through).value as f32));
        assert_eq!(grey.trace(&grid, &through).rgba, [g, g, g, 1.0]);
    }
}

/// A field of both signs, `f = 4 (x - 1/2) * 16 y (1 - y) z (1 - z)` on a
/// level-5 grid, through rays along y (at x = 0.8: positive; at x = 0.1:
/// negative) and along x (both signs, the positive end larger): signed MIP
/// is the model's value of largest magnitude on the ray, with its sign
/// (against a pointwise scan), signed X-ray its integral; the colours lie
/// either side of the map's middle; a ray that misses is the colour of 0.
#[test]
fn a_signed_field_shows_both_signs_around_the_maps_middle() {
    let field = |x: [f64; 3]| 4.0 * (x[0] - 0.5) * 16.0 * x[1] * (1.0 - x[1]) * x[2] * (1.0 - x[2]);
    let grid = Model::exact(RegularGrid::from_function(5, field).unwrap());
    let signed = |mode, method| Shading {
        mode,
        signed: true,
        colormap: Colormap::CoolToWarm,
        ..xray(method, 1e-3)
    };
    let along = |origin: DVec3, direction: DVec3| Ray { origin, direction };
    let warm = along(DVec3::new(0.8, -1.0, 0.5), DVec3::Y);
    let cool = along(DVec3::new(0.1, -1.0, 0.5), DVec3::Y);
    let both = along(DVec3::new(-1.0, 0.5, 0.45), DVec3::X);
    // The model on the ray's chord through the cube, every 1e-4.
    let scan = |ray: &Ray| -> Vec<f64> {
        (0..=10_000)
            .map(|k| {
                grid.evaluate((ray.origin + ray.direction * (1.0 + k as f64 * 1e-4)).to_array())
            })
            .collect()
    };
    for (ray, sign) in [(&warm, 1.0), (&cool, -1.0), (&both, 1.0)] {
        let values = scan(ray);
        let (least, most) = values
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, m), &v| (l.min(v), m.max(v)));
        let expected = if -least > most { least } else { most };
        assert_eq!(expected.signum(), sign, "{ray:?}");
        let integral: f64 = values.iter().sum::<f64>() * 1e-4;
        for method in [Method::Exact, Method::Sampled] {
            let mip = signed(Mode::Mip, method).trace(&grid, ray).value;
            assert!(
                (mip - expected).abs() < 1e-3 * expected.abs(),
                "{method:?} {ray:?}: {mip} against {expected}"
            );
            let xray = signed(Mode::Xray, method).trace(&grid, ray).value;
            assert!(
                (xray - integral).abs() < 1e-3,
                "{method:?} {ray:?}: {xray} against {integral}"
            );
        }
    }
    let mip = signed(Mode::Mip, Method::Exact);
    let [warm_rgba, cool_rgba] = [&warm, &cool].map(|ray| mip.trace(&grid, ray).rgba);
    let middle = Colormap::CoolToWarm.at(0.5);
    assert!(
        warm_rgba[0] > middle[0] && warm_rgba[2] < middle[2],
        "{warm_rgba:?}"
    );
    assert!(
        cool_rgba[2] > middle[2] && cool_rgba[0] < middle[0],
        "{cool_rgba:?}"
    );
    let misses = along(DVec3::new(2.0, 2.0, 2.0), DVec3::X);
    let [r, g, b] = middle;
    assert_eq!(mip.trace(&grid, &misses).rgba, [r, g, b, 1.0]);
    // Unsigned, the negative ray is the map's low end, as before.
    let unsigned = Shading {
        signed: false,
        ..mip.clone()
    };
    let [r, g, b] = Colormap::CoolToWarm.at(0.0);
    assert_eq!(unsigned.trace(&grid, &cool).rgba, [r, g, b, 1.0]);
}
