//! The volume mode's transfer function: piecewise linear in the data value
//! between control points, constant beyond the first and the last; named
//! [`Preset`]s built over a value range, and [`fit`], which moves a
//! function onto another range.

use super::Colormap;

/// One control point: at data value `value`, emitted colour `color` (RGB in
/// [0, 1]) and `density`, the opacity per unit of world length (a sample
/// spacing `h` is opaque by `1 - exp(-density h)`, so the picture does not
/// depend on the step but converges with it).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlPoint {
    pub value: f64,
    pub color: [f64; 3],
    pub density: f64,
}

/// Colour and density at data value `v`, interpolated linearly.
/// No points at all is transparent black.
pub fn at(points: &[ControlPoint], v: f64) -> ([f64; 3], f64) {
    if points.is_empty() {
        return ([0.0; 3], 0.0);
    }
    let next = points.partition_point(|p| p.value <= v);
    if next == 0 {
        return (points[0].color, points[0].density);
    }
    if next == points.len() {
        let last = &points[next - 1];
        return (last.color, last.density);
    }
    let (a, b) = (&points[next - 1], &points[next]);
    let t = (v - a.value) / (b.value - a.value);
    let color = std::array::from_fn(|i| a.color[i] + t * (b.color[i] - a.color[i]));
    (color, a.density + t * (b.density - a.density))
}

/// The largest density for any value in `[low, high]`: at an end or at a
/// control point between (the function is linear in between). Zero means
/// the whole range is transparent, and a segment whose values stay in it
/// can be skipped without changing the pixel at all.
pub fn max_density(points: &[ControlPoint], low: f64, high: f64) -> f64 {
    let inside = points
        .iter()
        .filter(|p| p.value > low && p.value < high)
        .map(|p| p.density);
    inside.fold(at(points, low).1.max(at(points, high).1), f64::max)
}

/// Why these control points are no transfer function, naming the field.
pub fn validate(points: &[ControlPoint]) -> Result<(), String> {
    if points.len() > super::MAX_CONTROL_POINTS {
        return Err(format!(
            "shading.transfer has {} control points, more than the {} allowed",
            points.len(),
            super::MAX_CONTROL_POINTS
        ));
    }
    for (i, p) in points.iter().enumerate() {
        if !p.value.is_finite() {
            return Err(format!(
                "shading.transfer[{i}].value must be finite, got {}",
                p.value
            ));
        }
        super::check_rgb(&format!("shading.transfer[{i}].color"), p.color)?;
        if !(p.density >= 0.0 && p.density.is_finite()) {
            return Err(format!(
                "shading.transfer[{i}].density must be a finite number >= 0, got {}",
                p.density
            ));
        }
    }
    if let Some(i) = (1..points.len()).find(|&i| points[i].value <= points[i - 1].value) {
        return Err(format!(
            "shading.transfer is not sorted: point {i} (value {}) does not come after point {} (value {})",
            points[i].value,
            i - 1,
            points[i - 1].value
        ));
    }
    Ok(())
}

/// A named transfer function, built over the data's value range by
/// [`Preset::build`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Preset {
    /// The colour map's colours, clear at the low end and denser linearly
    /// towards the high end.
    Ramp(Colormap),
    /// Clear below the upper quarter of the range, then steeply denser in
    /// inferno's bright half: only the highest values show.
    Upper,
}

/// Control points of a ramp preset: enough that its colours follow the
/// colour map to within about 1/50 per channel between points.
const RAMP_POINTS: usize = 8;

impl Preset {
    pub const ALL: [Preset; 5] = [
        Preset::Ramp(Colormap::Viridis),
        Preset::Ramp(Colormap::Inferno),
        Preset::Ramp(Colormap::CoolToWarm),
        Preset::Ramp(Colormap::Grey),
        Preset::Upper,
    ];

    /// The name the settings panel shows.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Ramp(Colormap::Viridis) => "viridis ramp",
            Preset::Ramp(Colormap::Inferno) => "inferno ramp",
            Preset::Ramp(Colormap::CoolToWarm) => "cool to warm ramp",
            Preset::Ramp(Colormap::Grey) => "grey ramp",
            Preset::Upper => "upper values",
        }
    }

    /// The preset over the data values `range`, its densest point at
    /// `peak_density` (per world unit; 1 unless that is a finite number
    /// above 0). Valid for any range: a reversed, single-valued or non-finite
    /// one is made usable first ([`usable_range`]).
    pub fn build(self, range: [f64; 2], peak_density: f64) -> Vec<ControlPoint> {
        let range = usable_range(range);
        let peak = if peak_density.is_finite() && peak_density > 0.0 {
            peak_density
        } else {
            1.0
        };
        // (where in the range, grey level of the colour map, share of the peak)
        let (map, stops): (Colormap, Vec<(f64, f64, f64)>) = match self {
            Preset::Ramp(map) => {
                let last = (RAMP_POINTS - 1) as f64;
                let stops = (0..RAMP_POINTS).map(|i| i as f64 / last);
                (map, stops.map(|t| (t, t, t)).collect())
            }
            Preset::Upper => (
                Colormap::Inferno,
                vec![
                    (0.0, 0.5, 0.0),
                    (0.75, 0.5, 0.0),
                    (0.85, 0.75, 0.4),
                    (1.0, 1.0, 1.0),
                ],
            ),
        };
        let mut points: Vec<ControlPoint> = stops
            .into_iter()
            .map(|(t, g, share)| ControlPoint {
                value: between(range, t),
                color: map.at(g),
                density: share * peak,
            })
            .collect();
        make_increasing(&mut points);
        points
    }
}

/// `points` moved onto `range`: the first point to its low end, the last to
/// its high end, the others in proportion, colours and densities kept (a
/// single point goes to the middle). "Fit to data" in the viewer; valid
/// for any range, as [`Preset::build`] is.
pub fn fit(points: &[ControlPoint], range: [f64; 2]) -> Vec<ControlPoint> {
    let range = usable_range(range);
    let (Some(first), Some(last)) = (points.first(), points.last()) else {
        return Vec::new();
    };
    // Halves, so that a span of -1e308 to 1e308 does not overflow.
    let span = last.value / 2.0 - first.value / 2.0;
    let last_index = (points.len() - 1).max(1) as f64;
    let mut fitted: Vec<ControlPoint> = points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let t = match points.len() {
                1 => 0.5,
                _ if span > 0.0 && span.is_finite() => (p.value / 2.0 - first.value / 2.0) / span,
                _ => i as f64 / last_index,
            };
            ControlPoint {
                value: between(range, t.clamp(0.0, 1.0)),
                ..*p
            }
        })
        .collect();
    make_increasing(&mut fitted);
    fitted
}

/// `range` made something a transfer function can span: [0, 1] if an end
/// is not finite, the ends in order, and a single value `c` widened to
/// `c -+ max(|c|, 1) / 2` (within the finite numbers).
pub fn usable_range([a, b]: [f64; 2]) -> [f64; 2] {
    if !(a.is_finite() && b.is_finite()) {
        return [0.0, 1.0];
    }
    let (low, high) = (a.min(b), a.max(b));
    if high > low {
        return [low, high];
    }
    let half = 0.5 * low.abs().max(1.0);
    [(low - half).max(f64::MIN), (low + half).min(f64::MAX)]
}

/// The value a share `t` in [0, 1] of the way through `range` (weighted,
/// so that no difference of the ends is formed: it may overflow).
fn between([low, high]: [f64; 2], t: f64) -> f64 {
    low * (1.0 - t) + high * t
}

/// Nudges each value up to just above its predecessor where rounding made
/// two equal (a range only a few floats wide): the result is sorted
/// strictly, as [`validate`] wants.
fn make_increasing(points: &mut [ControlPoint]) {
    for i in 1..points.len() {
        if points[i].value <= points[i - 1].value {
            points[i].value = points[i - 1].value.next_up();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(value: f64, grey: f64, density: f64) -> ControlPoint {
        ControlPoint {
            value,
            color: [grey; 3],
            density,
        }
    }

    #[test]
    fn linear_between_points_constant_beyond() {
        let tf = [
            point(0.0, 0.0, 0.0),
            point(1.0, 1.0, 10.0),
            point(2.0, 0.5, 0.0),
        ];
        assert_eq!(at(&tf, -5.0), ([0.0; 3], 0.0));
        assert_eq!(at(&tf, 0.25), ([0.25; 3], 2.5));
        assert_eq!(at(&tf, 1.0), ([1.0; 3], 10.0));
        assert_eq!(at(&tf, 1.5), ([0.75; 3], 5.0));
        assert_eq!(at(&tf, 7.0), ([0.5; 3], 0.0));
        assert_eq!(at(&tf[..1], 3.0), ([0.0; 3], 0.0));
        assert_eq!(at(&[], 3.0), ([0.0; 3], 0.0));
    }

    #[test]
    fn the_largest_density_over_a_range_sees_interior_points() {
        let tf = [
            point(0.0, 0.0, 0.0),
            point(1.0, 1.0, 10.0),
            point(2.0, 0.5, 0.0),
        ];
        assert_eq!(max_density(&tf, 0.5, 1.5), 10.0);
        assert_eq!(max_density(&tf, -3.0, 0.0), 0.0);
        assert_eq!(max_density(&tf, 2.0, 9.0), 0.0);
        assert_eq!(max_density(&tf, 0.0, 0.5), 5.0);
    }

    #[test]
    fn unsorted_or_bad_points_are_refused_by_name() {
        let unsorted = [point(1.0, 0.0, 0.0), point(1.0, 0.0, 1.0)];
        assert!(validate(&unsorted).unwrap_err().contains("not sorted"));
        let dark = [point(0.0, 2.0, 0.0)];
        assert!(validate(&dark).unwrap_err().contains("transfer[0].color"));
        let negative = [point(0.0, 0.0, -1.0)];
        assert!(validate(&negative).unwrap_err().contains("density"));
        assert!(validate(&[]).is_ok());
    }

    /// Ranges a preset or a fit must survive: ordinary, reversed, single
    /// valued, a few floats wide, huge, tiny, and not finite.
    fn ranges() -> Vec<[f64; 2]> {
        vec![
            [0.0, 1.0],
            [1.0, 0.0],
            [-3e5, 2e-3],
            [7.0, 7.0],
            [7.0, 7.0 + 1e-9],
            [1.0, 1.0f64.next_up()],
            [1e-300, 1e300],
            [-1e300, 1e300],
            [-f64::MAX, f64::MAX],
            [f64::MAX, f64::MAX],
            [0.0, 1e-310],
            [f64::NAN, 1.0],
            [0.0, f64::INFINITY],
        ]
    }

    #[test]
    fn every_preset_is_valid_over_any_range() {
        for range in ranges() {
            for preset in Preset::ALL {
                for peak in [5.0, 0.0, -1.0, f64::NAN, 1e300] {
                    let points = preset.build(range, peak);
                    assert!(
                        validate(&points).is_ok(),
                        "{} over {range:?}, peak {peak}: {:?}",
                        preset.name(),
                        validate(&points)
                    );
                    assert!(points.iter().any(|p| p.density > 0.0));
                }
            }
        }
    }

    #[test]
    fn a_ramp_spans_the_range_with_the_maps_colours_and_the_peak_at_the_top() {
        let points = Preset::Ramp(Colormap::Viridis).build([2.0, 4.0], 10.0);
        assert_eq!(points.len(), RAMP_POINTS);
        assert_eq!(points[0].value, 2.0);
        assert_eq!(points[RAMP_POINTS - 1].value, 4.0);
        assert_eq!(points[0].density, 0.0);
        assert_eq!(points[RAMP_POINTS - 1].density, 10.0);
        assert_eq!(points[0].color, Colormap::Viridis.at(0.0));
        assert_eq!(points[RAMP_POINTS - 1].color, Colormap::Viridis.at(1.0));
        // Upper values: nothing below three quarters of the range.
        let upper = Preset::Upper.build([0.0, 100.0], 10.0);
        assert_eq!(max_density(&upper, 0.0, 75.0), 0.0);
        assert_eq!(at(&upper, 100.0).1, 10.0);
    }

    #[test]
    fn fit_moves_the_ends_onto_the_range_and_keeps_the_rest_in_proportion() {
        let tf = [
            point(10.0, 0.0, 0.0),
            point(15.0, 0.5, 4.0),
            point(30.0, 1.0, 8.0),
        ];
        let fitted = fit(&tf, [0.0, 1.0]);
        let values: Vec<f64> = fitted.iter().map(|p| p.value).collect();
        // 15 is a quarter of the way from 10 to 30 (exact in binary).
        assert_eq!(values, [0.0, 0.25, 1.0]);
        for (a, b) in tf.iter().zip(&fitted) {
            assert_eq!((a.color, a.density), (b.color, b.density));
        }
        assert_eq!(fit(&tf[..1], [2.0, 4.0])[0].value, 3.0);
        assert!(fit(&[], [0.0, 1.0]).is_empty());
        for range in ranges() {
            for points in [&tf[..], &tf[..1]] {
                let fitted = fit(points, range);
                assert!(validate(&fitted).is_ok(), "{range:?}: {fitted:?}");
            }
            // A function spanning nearly all finite numbers fits too.
            let wide = [point(-1e308, 0.0, 0.0), point(1e308, 1.0, 1.0)];
            assert!(validate(&fit(&wide, range)).is_ok(), "{range:?}");
        }
        let [low, high] = usable_range([-1e300, 1e300]);
        let fitted = fit(
            &[point(-1e308, 0.0, 0.0), point(1e308, 1.0, 1.0)],
            [low, high],
        );
        assert_eq!((fitted[0].value, fitted[1].value), (low, high));
    }

    #[test]
    fn unusable_ranges_are_made_usable() {
        assert_eq!(usable_range([1.0, 0.0]), [0.0, 1.0]);
        assert_eq!(usable_range([2.0, 2.0]), [1.0, 3.0]);
        assert_eq!(usable_range([0.0, 0.0]), [-0.5, 0.5]);
        assert_eq!(usable_range([f64::NAN, 0.0]), [0.0, 1.0]);
        assert_eq!(
            usable_range([f64::MAX, f64::MAX]),
            [f64::MAX / 2.0, f64::MAX]
        );
    }
}
