//! Test functions on the unit cube of any dimension: the Genz family as in
//! [`crate::analytic`] (in 3D they are those functions), and a space-time
//! field, a Gaussian moving through the volume as the fourth axis (time)
//! runs from 0 to 1.

use crate::analytic::{GENZ_A, GENZ_U};
use std::f64::consts::PI;

/// A field on the unit cube of `x.len()` dimensions.
pub type NdField = fn(&[f64]) -> f64;

/// The shift of axis `j`: the 3D shifts, repeated.
fn u(j: usize) -> f64 {
    GENZ_U[j % GENZ_U.len()]
}

/// Oscillatory: `cos(2 pi u_1 + sum a x_i)`.
pub fn genz_oscillatory(x: &[f64]) -> f64 {
    (2.0 * PI * u(0) + GENZ_A * x.iter().sum::<f64>()).cos()
}

/// Product peak: `prod (1 + a^2 (x_i - u_i)^2)^-1`, 1 at `u`.
pub fn genz_product_peak(x: &[f64]) -> f64 {
    let a2 = GENZ_A * GENZ_A;
    (x.iter().enumerate())
        .map(|(j, &xj)| 1.0 / (1.0 + a2 * (xj - u(j)).powi(2)))
        .product()
}

/// Corner peak: `(1 + sum a x_i / d)^-(d+1)`, 1 at the origin corner.
pub fn genz_corner_peak(x: &[f64]) -> f64 {
    let d = x.len() as f64;
    (1.0 + GENZ_A * x.iter().sum::<f64>() / d).powi(-(x.len() as i32 + 1))
}

/// Gaussian: `exp(-sum a^2 (x_i - u_i)^2)`.
pub fn genz_gaussian(x: &[f64]) -> f64 {
    let r2: f64 = (x.iter().enumerate())
        .map(|(j, &xj)| (xj - u(j)).powi(2))
        .sum();
    (-GENZ_A * GENZ_A * r2).exp()
}

/// Continuous, kinked on the planes `x_i = u_i`: `exp(-sum a |x_i - u_i|)`.
pub fn genz_continuous(x: &[f64]) -> f64 {
    let sum: f64 = (x.iter().enumerate())
        .map(|(j, &xj)| (xj - u(j)).abs())
        .sum();
    (-GENZ_A * sum).exp()
}

/// Discontinuous: `exp(sum a x_i / d)` where `x_1 <= u_1` and `x_2 <= u_2`,
/// 0 elsewhere.
pub fn genz_discontinuous(x: &[f64]) -> f64 {
    if x[0] > u(0) || x[1] > u(1) {
        0.0
    } else {
        (GENZ_A * x.iter().sum::<f64>() / x.len() as f64).exp()
    }
}

/// A space-time field: a Gaussian of height 1 whose centre moves on a loop
/// through the volume as time `x_4` runs from 0 to 1,
/// `c(t) = (0.5 + 0.25 cos 2 pi t, 0.5 + 0.25 sin 2 pi t, 0.3 + 0.4 t)`,
/// and whose width grows from 0.14 with the mean of the axes past time
/// (parameters), to 0.28. Needs at least 4 dimensions.
pub fn moving_gaussian(x: &[f64]) -> f64 {
    let t = x[3];
    let centre = [
        0.5 + 0.25 * (2.0 * PI * t).cos(),
        0.5 + 0.25 * (2.0 * PI * t).sin(),
        0.3 + 0.4 * t,
    ];
    let parameters = &x[4..];
    let mean = match parameters.len() {
        0 => 0.0,
        n => parameters.iter().sum::<f64>() / n as f64,
    };
    let width = 0.14 * (1.0 + mean);
    let r2: f64 = (0..3).map(|j| (x[j] - centre[j]).powi(2)).sum();
    (-r2 / (2.0 * width * width)).exp()
}

/// The functions by name, with the fewest dimensions each needs.
const FUNCTIONS: [(&str, NdField, usize); 7] = [
    ("genz_oscillatory", genz_oscillatory, 2),
    ("genz_product_peak", genz_product_peak, 2),
    ("genz_corner_peak", genz_corner_peak, 2),
    ("genz_gaussian", genz_gaussian, 2),
    ("genz_continuous", genz_continuous, 2),
    ("genz_discontinuous", genz_discontinuous, 2),
    ("moving_gaussian", moving_gaussian, 4),
];

/// The function of this name and the fewest dimensions it takes.
pub fn by_name(name: &str) -> Option<(NdField, usize)> {
    (FUNCTIONS.iter())
        .find(|(n, _, _)| *n == name)
        .map(|&(_, f, min)| (f, min))
}

/// Names accepted by [`by_name`], for error messages.
pub fn names() -> impl Iterator<Item = &'static str> {
    FUNCTIONS.iter().map(|(n, _, _)| *n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analytic;

    #[test]
    fn in_three_dimensions_the_genz_family_is_the_3d_one() {
        let pairs: [(NdField, analytic::Field); 6] = [
            (genz_oscillatory, analytic::genz_oscillatory),
            (genz_product_peak, analytic::genz_product_peak),
            (genz_corner_peak, analytic::genz_corner_peak),
            (genz_gaussian, analytic::genz_gaussian),
            (genz_continuous, analytic::genz_continuous),
            (genz_discontinuous, analytic::genz_discontinuous),
        ];
        for x in [
            [0.1, 0.9, 0.3],
            [0.55, 0.45, 0.5],
            [0.0, 1.0, 0.25],
            [0.7, 0.2, 0.6],
        ] {
            for (nd, three) in pairs {
                assert!((nd(&x) - three(x)).abs() <= 1e-15 * three(x).abs().max(1.0));
            }
        }
    }

    #[test]
    fn the_moving_gaussian_follows_its_path() {
        for t in [0.0, 0.25, 0.5, 1.0] {
            let c = [
                0.5 + 0.25 * (2.0 * PI * t).cos(),
                0.5 + 0.25 * (2.0 * PI * t).sin(),
                0.3 + 0.4 * t,
            ];
            assert_eq!(moving_gaussian(&[c[0], c[1], c[2], t]), 1.0);
            assert!(moving_gaussian(&[c[0] + 0.5, c[1], c[2], t]) < 1e-2);
        }
        // A wider blob at the far end of the parameter axes.
        let at = |p: f64| moving_gaussian(&[0.85, 0.5, 0.3, 0.0, p, p]);
        assert!(at(1.0) > at(0.0));
        assert!(by_name("moving_gaussian").is_some_and(|(_, min)| min == 4));
        assert!(by_name("blobs").is_none());
    }
}
