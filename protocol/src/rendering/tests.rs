use super::*;

fn volume() -> Rendering {
    Rendering {
        shading: Shading {
            mode: Mode::Volume,
            method: Method::Exact,
            step: 1.0 / 256.0,
            exposure: 1.0,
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
fn every_bad_field_is_refused_by_name() {
    assert!(volume().validate().is_ok());
    type Breaker = fn(&mut Rendering);
    let cases: [(Breaker, &str); 14] = [
        (|r| r.tolerance = -1.0, "tolerance"),
        (|r| r.tolerance = f64::INFINITY, "tolerance"),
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
