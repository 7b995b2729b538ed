use super::*;
use protocol::rendering::{Colormap, ControlPoint, IsoSurface};

fn xray(exposure: f64) -> Shading {
    Shading {
        exposure,
        ..Shading::default()
    }
}

#[test]
fn grey_ticks_invert_the_grey_mapping_to_1e_12() {
    for exposure in [1e-6, 1e-3, 0.37, 1.0, 6.0, 250.0, 1e4, 1e9] {
        let shading = xray(exposure);
        let ticks = grey_ticks(&shading);
        assert!(ticks.len() >= 4, "k = {exposure}: {ticks:?}");
        assert_eq!(
            ticks[0],
            Tick {
                value: 0.0,
                at: 0.0
            }
        );
        for pair in ticks.windows(2) {
            assert!(pair[1].value > pair[0].value && pair[1].at - pair[0].at >= MIN_TICK_GAP);
        }
        for tick in &ticks {
            // The tick sits at the grey level the pixels get...
            assert_eq!(tick.at, shading.grey(tick.value));
            assert!(tick.at <= TOP_TICK_GREY);
            // ...and that grey level means the tick's value, to 1e-12
            // relative.
            let back = value_at_grey(exposure, tick.at);
            let error = (back - tick.value).abs();
            assert!(
                error <= 1e-12 * tick.value,
                "k = {exposure}: {tick:?} reads {back}"
            );
            // Nice values: 1, 2 or 5 times a power of ten.
            if tick.value > 0.0 {
                let mantissa = tick.value / 10f64.powf(tick.value.log10().floor());
                let nice = [1.0, 2.0, 5.0, 10.0]
                    .iter()
                    .any(|m| (mantissa - m).abs() < 1e-9);
                assert!(nice, "{tick:?}");
            }
        }
    }
    // Placed non-linearly: equal steps in value take less bar higher up.
    let ticks = grey_ticks(&xray(1.0));
    let values: Vec<f64> = ticks.iter().map(|t| t.value).collect();
    assert_eq!(values, [0.0, 0.2, 0.5, 1.0, 2.0]);
}

#[test]
fn an_exposure_that_maps_everything_to_black_has_only_the_zero_tick() {
    for exposure in [0.0, -2.0, f64::NAN] {
        assert_eq!(
            grey_ticks(&xray(exposure)),
            [Tick {
                value: 0.0,
                at: 0.0
            }]
        );
    }
}

#[test]
fn the_xray_and_mip_bar_is_the_frames_colour_map() {
    for colormap in Colormap::ALL {
        for mode in [Mode::Xray, Mode::Mip] {
            let shading = Shading {
                mode,
                colormap,
                ..Shading::default()
            };
            let scale = scale(&shading, [0.0, 1.0]);
            assert_eq!(scale.colors.len(), BAR_SAMPLES);
            assert_eq!(scale.colors[0], color32(colormap.at(0.0), 1.0));
            assert_eq!(
                scale.colors[BAR_SAMPLES - 1],
                color32(colormap.at(1.0), 1.0)
            );
            assert!(!scale.translucent);
        }
    }
    assert_eq!(
        scale(&Shading::default(), [0.0, 1.0]).title,
        "line integral"
    );
}

#[test]
fn the_volume_bar_has_the_transfer_functions_colours_and_opacity() {
    let shading = Shading {
        mode: Mode::Volume,
        transfer: vec![
            ControlPoint {
                value: 0.0,
                color: [0.0, 0.0, 1.0],
                density: 0.0,
            },
            ControlPoint {
                value: 2.0,
                color: [1.0, 0.0, 0.0],
                density: 8.0,
            },
        ],
        ..Shading::default()
    };
    let scale = scale(&shading, [0.0, 2.0]);
    assert!(scale.translucent);
    assert_eq!(
        scale.colors[0],
        Color32::from_rgba_unmultiplied(0, 0, 255, 0)
    );
    assert_eq!(
        scale.colors[BAR_SAMPLES - 1],
        Color32::from_rgba_unmultiplied(255, 0, 0, 255)
    );
    let values: Vec<f64> = scale.ticks.iter().map(|t| t.value).collect();
    assert_eq!(values, [0.0, 0.5, 1.0, 1.5, 2.0]);
    assert_eq!(scale.ticks[1].at, 0.25);
}

#[test]
fn the_iso_legend_marks_each_surface_at_its_value_in_its_colour() {
    let surface = |value, color| IsoSurface {
        value,
        color,
        opacity: 0.5,
    };
    let shading = Shading {
        mode: Mode::Iso,
        isosurfaces: vec![
            surface(0.25, [0.0, 1.0, 0.0]),
            surface(0.75, [1.0, 0.0, 0.0]),
        ],
        ..Shading::default()
    };
    let scale = scale(&shading, [0.0, 1.0]);
    let ticks: Vec<(f64, f64)> = scale.ticks.iter().map(|t| (t.value, t.at)).collect();
    assert_eq!(ticks, [(0.25, 0.25), (0.75, 0.75)]);
    assert_eq!(
        scale.bands[1],
        Band {
            at: 0.75,
            color: Color32::from_rgb(255, 0, 0)
        }
    );
}

#[test]
fn linear_ticks_survive_any_usable_range() {
    for range in [
        [0.0, 1.0],
        [-3e5, 2e-3],
        [7.0, 7.0 + 1e-9],
        [1e-300, 1e300],
        [-f64::MAX, f64::MAX],
        [0.0, 1e-310],
    ] {
        let ticks = linear_ticks(range);
        assert!(ticks.len() <= 12, "{range:?}");
        for tick in &ticks {
            assert!(
                tick.value.is_finite() && (0.0..=1.0).contains(&tick.at),
                "{range:?} {tick:?}"
            );
        }
        let shading = Shading {
            mode: Mode::Volume,
            transfer: protocol::rendering::transfer::Preset::Upper.build(range, 5.0),
            ..Shading::default()
        };
        assert_eq!(scale(&shading, range).colors.len(), BAR_SAMPLES);
    }
}

#[test]
fn labels_use_no_more_digits_than_the_value_needs() {
    for (value, text) in [
        (0.0, "0"),
        (0.2, "0.2"),
        (0.05, "0.05"),
        (200.0, "200"),
        (1.5, "1.5"),
        (0.30000000000000004, "0.3"),
        (1e-6, "1e-6"),
        (2.5e7, "2.5e7"),
        (-0.75, "-0.75"),
        (12345.0, "12345"),
    ] {
        assert_eq!(label(value), text, "{value}");
    }
}

/// Signed: 0 in the middle, each tick mirrored by its negative, every
/// tick where the pixels of its value are, the gap kept.
#[test]
fn signed_ticks_mirror_about_zero_in_the_middle() {
    for exposure in [1e-3, 1.0, 6.0, 1e4] {
        let shading = Shading {
            signed: true,
            ..xray(exposure)
        };
        let ticks = grey_ticks(&shading);
        let zero = ticks.iter().position(|t| t.value == 0.0).expect("a 0 tick");
        assert_eq!(ticks[zero].at, 0.5);
        assert_eq!(zero * 2 + 1, ticks.len(), "{ticks:?}");
        assert!(ticks.len() >= 5, "k = {exposure}: {ticks:?}");
        for (below, above) in ticks[..zero].iter().rev().zip(&ticks[zero + 1..]) {
            assert_eq!(below.value, -above.value);
        }
        for pair in ticks.windows(2) {
            assert!(pair[1].value > pair[0].value && pair[1].at - pair[0].at >= MIN_TICK_GAP);
        }
        for tick in &ticks {
            assert_eq!(tick.at, shading.grey(tick.value));
        }
    }
}

#[test]
fn spread_labels_keep_apart_below_the_top_and_near_their_ticks() {
    // Far apart: each stays centred on its tick.
    assert_eq!(
        spread_labels(&[50.0, 100.0], &[14.0, 14.0], 0.0),
        [43.0, 93.0]
    );
    // Two on one spot, in any order: stacked about it.
    assert_eq!(
        spread_labels(&[60.0, 60.0], &[14.0, 14.0], 0.0),
        [46.0, 60.0]
    );
    // Below the title: one at the very top is pushed down to it.
    assert_eq!(spread_labels(&[20.0], &[14.0], 15.0), [15.0]);
    // Sixteen labels on a short bar: none overlaps another or the top.
    let centres: Vec<f32> = (0..16).map(|i| 100.0 - i as f32 * 4.0).collect();
    let tops = spread_labels(&centres, &[14.0; 16], 30.0);
    let mut sorted = tops.clone();
    sorted.sort_by(f32::total_cmp);
    assert!(sorted[0] >= 30.0, "{tops:?}");
    for pair in sorted.windows(2) {
        assert!(pair[1] - pair[0] >= 14.0 - 1e-3, "{tops:?}");
    }
    // The highest value's label stays the highest.
    assert_eq!(tops[15], sorted[0]);
}
