use super::*;

fn volume() -> Rendering {
    Rendering {
        shading: Shading {
            mode: Mode::Volume,
            method: Method::Exact,
            step: 1.0 / 256.0,
            exposure: 1.0,
            colormap: Colormap::Viridis,
            signed: false,
            transfer: vec![
                ControlPoint {
                    value: 0.0,
                    color: [0.0, 0.0, 1.0],
                    density: 0.0,
                },
                ControlPoint {
                    value: 1.0,
                    color: [1.0, 0.5, 0.0],
                    density: 20.0,
                },
            ],
            isosurfaces: vec![IsoSurface {
                value: 0.5,
                color: [1.0; 3],
                opacity: 0.5,
            }],
            saturation: 0.99,
            background: [0.0; 3],
        },
        tolerance: 0.0,
        display_tolerance: 0.25,
        reduction: None,
    }
}

#[test]
fn modes_parse_by_name_and_unknown_ones_list_the_names() {
    for mode in Mode::ALL {
        assert_eq!(mode.name().parse::<Mode>().unwrap(), mode);
        assert_eq!(mode.to_string(), mode.name());
    }
    let error = "glow".parse::<Mode>().unwrap_err();
    assert!(
        error.contains("glow") && error.contains("xray, mip"),
        "{error}"
    );
}

#[test]
fn a_rendering_survives_json_and_fills_defaults() {
    let rendering = volume();
    let json = serde_json::to_string(&rendering).unwrap();
    assert_eq!(serde_json::from_str::<Rendering>(&json).unwrap(), rendering);
    let minimal = r#"{"shading": {"step": 0.01, "exposure": 2.0}, "tolerance": 0.0}"#;
    let parsed: Rendering = serde_json::from_str(minimal).unwrap();
    assert_eq!(parsed.shading.mode, Mode::Xray);
    assert_eq!(parsed.shading.saturation, 0.99);
    assert!(parsed.validate().is_ok());
    let unknown = r#"{"shading": {"step": 0.01, "exposure": 2.0, "glow": 1}, "tolerance": 0}"#;
    assert!(serde_json::from_str::<Rendering>(unknown).is_err());
}

#[test]
fn the_display_tolerance_is_half_a_step_by_default_in_json_and_in_code() {
    assert_eq!(DEFAULT_DISPLAY_TOLERANCE, 0.5);
    assert_eq!(
        Rendering::default().display_tolerance,
        DEFAULT_DISPLAY_TOLERANCE
    );
    assert_eq!(Rendering::default().tolerance, 0.0);
    assert_eq!(Rendering::default().shading, Shading::default());
    assert!(Rendering::default().validate().is_ok());
    // JSON from before the field (protocol version 7) still parses.
    let old = r#"{"shading": {"step": 0.01, "exposure": 2.0}, "tolerance": 0.25}"#;
    let parsed: Rendering = serde_json::from_str(old).unwrap();
    assert_eq!(parsed.display_tolerance, DEFAULT_DISPLAY_TOLERANCE);
    assert_eq!(parsed.tolerance, 0.25);
    // An explicit value, 0 included, is kept.
    let off =
        r#"{"shading": {"step": 0.01, "exposure": 2.0}, "tolerance": 0, "display_tolerance": 0}"#;
    let parsed: Rendering = serde_json::from_str(off).unwrap();
    assert_eq!(parsed.display_tolerance, 0.0);
    assert!(parsed.is_exact());
    assert!(!Rendering::default().is_exact());
    // The field is written, so it travels.
    let json = serde_json::to_string(&Rendering::default()).unwrap();
    assert!(json.contains(r#""display_tolerance":0.5"#), "{json}");
}

#[test]
fn display_tolerances_from_0_to_255_steps_are_accepted() {
    for steps in [0.0, 1e-300, 0.5, 8.0, MAX_DISPLAY_TOLERANCE] {
        let mut rendering = volume();
        rendering.display_tolerance = steps;
        assert!(rendering.validate().is_ok(), "{steps}");
    }
}

#[test]
fn every_bad_field_is_refused_by_name() {
    assert!(volume().validate().is_ok());
    type Breaker = fn(&mut Rendering);
    let cases: [(Breaker, &str); 20] = [
        (|r| r.tolerance = -1.0, "tolerance"),
        (|r| r.tolerance = f64::INFINITY, "tolerance"),
        (|r| r.display_tolerance = -1.0, "display_tolerance"),
        (|r| r.display_tolerance = -1e-300, "display_tolerance"),
        (|r| r.display_tolerance = f64::NAN, "display_tolerance"),
        (|r| r.display_tolerance = f64::INFINITY, "display_tolerance"),
        (
            |r| r.display_tolerance = f64::NEG_INFINITY,
            "display_tolerance",
        ),
        (|r| r.display_tolerance = 255.5, "display_tolerance"),
        (|r| r.shading.step = 0.0, "shading.step"),
        (|r| r.shading.step = MIN_STEP / 2.0, "shading.step"),
        (|r| r.shading.step = f64::NAN, "shading.step"),
        (|r| r.shading.exposure = f64::NAN, "shading.exposure"),
        (|r| r.shading.saturation = 0.0, "shading.saturation"),
        (
            |r| r.shading.background = [0.0, -0.1, 0.0],
            "shading.background",
        ),
        (|r| r.shading.transfer.reverse(), "not sorted"),
        (|r| r.shading.transfer.clear(), "shading.transfer is empty"),
        (
            |r| r.shading.transfer = vec![r.shading.transfer[0]; MAX_CONTROL_POINTS + 1],
            "more than the 256",
        ),
        (
            |r| r.shading.isosurfaces[0].opacity = 0.0,
            "shading.isosurfaces[0].opacity",
        ),
        (
            |r| r.shading.isosurfaces[0].value = f64::NAN,
            "shading.isosurfaces[0].value",
        ),
        (
            |r| {
                r.shading.isosurfaces = vec![r.shading.isosurfaces[0]; MAX_ISOSURFACES + 1];
            },
            "more than the 16",
        ),
    ];
    for (breaks, field) in cases {
        let mut rendering = volume();
        breaks(&mut rendering);
        let error = rendering.validate().unwrap_err();
        assert!(error.contains(field), "{field}: {error}");
    }
    let mut iso = volume();
    iso.shading.mode = Mode::Iso;
    iso.shading.isosurfaces.clear();
    assert!(iso.validate().unwrap_err().contains("isosurfaces is empty"));
    // The smallest step allowed is allowed.
    let mut fine = volume();
    fine.shading.step = MIN_STEP;
    assert!(fine.validate().is_ok());
}

/// A rendering without `colormap` (a version 8 peer, an old scene) is grey;
/// a named one comes through; an unknown name is refused naming the known
/// ones.
#[test]
fn the_colormap_is_grey_when_absent_and_an_unknown_one_is_refused_by_name() {
    let of = |colormap: &str| {
        let json = format!(
            r#"{{"shading": {{"step": 0.01, "exposure": 2.0{colormap}}}, "tolerance": 0.0}}"#
        );
        serde_json::from_str::<Rendering>(&json).map_err(|e| e.to_string())
    };
    assert_eq!(of("").unwrap().shading.colormap, Colormap::Grey);
    let viridis = of(r#", "colormap": "viridis""#).unwrap();
    assert_eq!(viridis.shading.colormap, Colormap::Viridis);
    assert!(viridis.validate().is_ok());
    let error = of(r#", "colormap": "rainbow""#).unwrap_err();
    assert!(
        error.contains("unknown colormap \"rainbow\": the colour maps are grey, viridis, inferno, cool_to_warm"),
        "{error}"
    );
    // The displayed colour is the map's colour of the grey level.
    let shading = viridis.shading;
    let g = shading.grey(0.3);
    assert_eq!(shading.display_color(0.3), Colormap::Viridis.at(g));
}

/// Signed: 0 at the middle, symmetric about it, within (0, 1), monotone,
/// extremes of either sign at the map's ends; unsigned as it always was
/// (negative values show as 0), to the bit.
#[test]
fn a_signed_grey_level_centres_zero_and_is_symmetric() {
    let unsigned = Shading {
        exposure: 0.7,
        ..Shading::default()
    };
    let signed = Shading {
        signed: true,
        ..unsigned.clone()
    };
    assert_eq!(signed.grey(0.0), 0.5);
    let mut last = 0.0;
    for v in [
        -1e300, -40.0, -3.0, -0.5, -1e-300, 0.0, 1e-300, 0.5, 3.0, 40.0, 1e300,
    ] {
        let g = signed.grey(v);
        assert!((0.0..=1.0).contains(&g) && g >= last, "{v}: {g}");
        assert!((g + signed.grey(-v) - 1.0).abs() < 1e-15, "{v}");
        last = g;
        let before = 1.0 - (-0.7 * v.max(0.0)).exp();
        assert_eq!(unsigned.grey(v).to_bits(), before.to_bits(), "{v}");
    }
    assert_eq!((signed.grey(-1e300), signed.grey(1e300)), (0.0, 1.0));
    assert_eq!(
        signed.grey(f64::NAN).is_nan(),
        unsigned.grey(f64::NAN).is_nan()
    );
    // In a scene file and on the wire: absent is unsigned.
    let json = serde_json::to_string(&unsigned).unwrap();
    assert!(!json.contains("signed"), "{json}");
    let back: Shading = serde_json::from_str(&serde_json::to_string(&signed).unwrap()).unwrap();
    assert!(back.signed);
}

#[test]
fn only_an_x_ray_or_mip_mapping_change_keeps_the_values() {
    let xray = Rendering::default();
    let mapped = |change: fn(&mut Shading)| {
        let mut other = xray.clone();
        change(&mut other.shading);
        other
    };
    // Exposure, colour map and (X-ray) the signed display map the same values.
    for other in [
        mapped(|s| s.exposure = 2.0),
        mapped(|s| s.colormap = Colormap::Inferno),
        mapped(|s| s.signed = true),
    ] {
        assert!(xray.differs_only_in_mapping(&other), "{other:?}");
    }
    // Anything else is another frame: the mode, method, step, tolerances.
    let mut tolerance = xray.clone();
    tolerance.tolerance = 0.1;
    let mut display = xray.clone();
    display.display_tolerance = 1.0;
    for other in [
        mapped(|s| s.mode = Mode::Mip),
        mapped(|s| s.method = Method::Sampled),
        mapped(|s| s.step = 0.5),
        tolerance,
        display,
    ] {
        assert!(!xray.differs_only_in_mapping(&other), "{other:?}");
    }
    // Signed MIP picks the value of largest magnitude: other values.
    let mip = mapped(|s| s.mode = Mode::Mip);
    let mut signed_mip = mip.clone();
    signed_mip.shading.signed = true;
    assert!(!mip.differs_only_in_mapping(&signed_mip));
    let mut brighter_mip = mip.clone();
    brighter_mip.shading.exposure = 9.0;
    assert!(mip.differs_only_in_mapping(&brighter_mip));
    // Volume and iso pixels are colours: nothing to map again.
    let volume = volume();
    let mut other = volume.clone();
    other.shading.exposure = 3.0;
    assert!(!volume.differs_only_in_mapping(&other));
}

#[test]
fn a_mapping_keeps_the_display_bound_only_if_it_is_no_steeper() {
    let rendered = Rendering::default();
    let with = |exposure: f64, colormap: Colormap| {
        let mut other = rendered.clone();
        other.shading.exposure = exposure;
        other.shading.colormap = colormap;
        other
    };
    assert!(rendered.mapping_keeps_bound(&with(3.0, Colormap::Grey)));
    assert!(rendered.mapping_keeps_bound(&with(6.0, Colormap::Grey)));
    assert!(!rendered.mapping_keeps_bound(&with(6.5, Colormap::Grey)));
    // A colour map steeper than grey is a steeper mapping.
    let steep = Colormap::ALL
        .into_iter()
        .find(|c| c.steepest_slope() > 1.0)
        .expect("a map steeper than grey");
    assert!(!rendered.mapping_keeps_bound(&with(6.0, steep)));
    assert!(rendered.mapping_keeps_bound(&with(5.9 / steep.steepest_slope(), steep)));
    // An exact frame is exact in any mapping.
    let mut exact = rendered.clone();
    exact.display_tolerance = 0.0;
    assert!(exact.mapping_keeps_bound(&with(60.0, steep)));
}

#[test]
fn a_value_maps_to_the_display_bytes_of_its_colour() {
    for signed in [false, true] {
        let shading = Shading {
            colormap: Colormap::CoolToWarm,
            signed,
            ..Shading::default()
        };
        for value in [-1.0f32, -0.01, 0.0, 1e-3, 0.2, 5.0, f32::INFINITY, f32::NAN] {
            let [r, g, b] = shading.display_color(f64::from(value));
            assert_eq!(
                shading.value_rgba8(value),
                to_rgba8([r, g, b, 1.0]),
                "{value} signed {signed}"
            );
        }
    }
}
