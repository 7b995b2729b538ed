//! The volume mode's transfer function: piecewise linear in the data value
//! between control points, constant beyond the first and the last.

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
}
