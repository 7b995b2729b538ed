use super::*;

/// CIE L* (0 to 100) of an sRGB colour in [0, 1].
fn lightness(rgb: [f64; 3]) -> f64 {
    let linear = rgb.map(|c| {
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    });
    let y = 0.2126 * linear[0] + 0.7152 * linear[1] + 0.0722 * linear[2];
    if y > 216.0 / 24389.0 {
        116.0 * y.cbrt() - 16.0
    } else {
        y * 24389.0 / 27.0
    }
}

#[test]
fn the_tables_end_at_the_published_colours() {
    // The first and last entries as printed in the sources (matplotlib's
    // lists, Moreland's CoolWarmFloat33.csv); exact, being the same digits.
    let ends = [
        (
            Colormap::Viridis,
            [0.267004, 0.004874, 0.329415],
            [0.993248, 0.906157, 0.143936],
        ),
        (
            Colormap::Inferno,
            [0.001462, 0.000466, 0.013866],
            [0.988362, 0.998364, 0.644924],
        ),
        (
            Colormap::CoolToWarm,
            [0.2298057, 0.298717966, 0.753683153],
            [0.705673158, 0.01555616, 0.150232812],
        ),
        (Colormap::Grey, [0.0; 3], [1.0; 3]),
    ];
    for (map, low, high) in ends {
        assert_eq!(map.at(0.0), low, "{map}");
        assert_eq!(map.at(1.0), high, "{map}");
        assert_eq!(map.table().first(), Some(&low));
        assert_eq!(map.table().last(), Some(&high));
    }
    assert_eq!(Colormap::Viridis.table().len(), 256);
    assert_eq!(Colormap::Inferno.table().len(), 256);
    assert_eq!(Colormap::CoolToWarm.table().len(), 33);
    // Moreland's map is white-ish grey in the middle (entry 16 of 33).
    assert_eq!(
        Colormap::CoolToWarm.at(0.5),
        [0.865395197, 0.86541021, 0.865395561]
    );
}

#[test]
fn viridis_inferno_and_grey_grow_lighter_all_the_way() {
    for map in [Colormap::Grey, Colormap::Viridis, Colormap::Inferno] {
        let samples: Vec<f64> = (0..=1000)
            .map(|k| lightness(map.at(k as f64 / 1000.0)))
            .collect();
        let first_drop = samples.windows(2).position(|w| w[1] <= w[0]);
        assert_eq!(first_drop, None, "{map}: L* falls at sample {first_drop:?}");
    }
    // Cool to warm is diverging: lightest in the middle.
    let l = |g| lightness(Colormap::CoolToWarm.at(g));
    assert!(l(0.5) > l(0.0) && l(0.5) > l(1.0));
}

#[test]
fn grey_is_the_identity_to_the_last_bit() {
    // So grey frames stay what they were before colour maps.
    for k in 0..=100_000 {
        let g = k as f64 / 100_000.0;
        assert_eq!(Colormap::Grey.at(g), [g; 3]);
    }
    assert_eq!(Colormap::Grey.steepest_slope(), 1.0);
}

#[test]
fn colours_interpolate_between_entries_and_clamp_outside() {
    let table = Colormap::Viridis.table();
    // Entry 51 of 256 sits at grey level 51/255 = 0.2; half-way to the next
    // is the mean of the two (to rounding: 1e-15).
    let (a, b) = (table[51], table[52]);
    let mid = Colormap::Viridis.at(51.5 / 255.0);
    for c in 0..3 {
        assert!((mid[c] - 0.5 * (a[c] + b[c])).abs() < 1e-15);
    }
    assert_eq!(Colormap::Viridis.at(-3.0), table[0]);
    assert_eq!(Colormap::Viridis.at(7.0), table[255]);
    assert_eq!(Colormap::Viridis.at(f64::NAN), table[0]);
    for map in Colormap::ALL {
        assert!(map.steepest_slope() >= 1.0 && map.steepest_slope() < 10.0);
    }
}

#[test]
fn names_parse_and_unknown_ones_are_refused_listing_the_names() {
    for map in Colormap::ALL {
        assert_eq!(map.name().parse::<Colormap>(), Ok(map));
        let json = serde_json::to_string(&map).unwrap();
        assert_eq!(json, format!("\"{}\"", map.name()));
        assert_eq!(serde_json::from_str::<Colormap>(&json).unwrap(), map);
    }
    assert_eq!("gray".parse::<Colormap>(), Ok(Colormap::Grey));
    let error = "jet".parse::<Colormap>().unwrap_err();
    assert_eq!(
        error,
        "unknown colormap \"jet\": the colour maps are grey, viridis, inferno, cool_to_warm"
    );
    let error = serde_json::from_str::<Colormap>("\"Viridis\"")
        .unwrap_err()
        .to_string();
    assert!(error.contains("unknown colormap \"Viridis\""), "{error}");
    assert!(serde_json::from_str::<Colormap>("3").is_err());
    // A long name is quoted cut short.
    let long = "x".repeat(100_000);
    assert!(long.parse::<Colormap>().unwrap_err().len() < 400);
}
