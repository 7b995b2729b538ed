//! Analytic test functions on the unit cube, used to build scenes without a
//! data file. Each is smooth unless its doc says otherwise.

/// An isotropic Gaussian bump `height * exp(-|x - centre|^2 / (2 width^2))`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaussianBump {
    pub centre: [f64; 3],
    pub width: f64,
    pub height: f64,
}

impl GaussianBump {
    pub fn value(&self, x: [f64; 3]) -> f64 {
        let r2: f64 = (0..3).map(|j| (x[j] - self.centre[j]).powi(2)).sum();
        self.height * (-r2 / (2.0 * self.width * self.width)).exp()
    }
}

/// The built-in scene's field: three Gaussian blobs of different sizes, which
/// show depth and overlap in an X-ray image and need several levels of detail.
pub const BLOBS: [GaussianBump; 3] = [
    GaussianBump {
        centre: [0.32, 0.38, 0.4],
        width: 0.1,
        height: 1.0,
    },
    GaussianBump {
        centre: [0.68, 0.58, 0.45],
        width: 0.09,
        height: 0.9,
    },
    GaussianBump {
        centre: [0.45, 0.72, 0.7],
        width: 0.07,
        height: 0.8,
    },
];

/// Sum of [`BLOBS`] at `x`.
pub fn blobs(x: [f64; 3]) -> f64 {
    BLOBS.iter().map(|b| b.value(x)).sum()
}

/// The Marschner-Lobb test signal (Marschner and Lobb, "An evaluation of
/// reconstruction filters for volume rendering", 1994), the classic hard
/// case for volume reconstruction: a slow ramp in z modulated by fine radial
/// ripples (`f_M = 6`, `alpha = 1/4`), values in [0, 1]. The unit cube maps
/// to the signal's `[-1, 1]^3`.
pub fn marschner_lobb(x: [f64; 3]) -> f64 {
    const F_M: f64 = 6.0;
    const ALPHA: f64 = 0.25;
    use std::f64::consts::PI;
    let [u, v, w] = x.map(|c| 2.0 * c - 1.0);
    let r = (u * u + v * v).sqrt();
    let rho = (2.0 * PI * F_M * (PI * r / 2.0).cos()).cos();
    (1.0 - (PI * w / 2.0).sin() + ALPHA * (1.0 + rho)) / (2.0 * (1.0 + ALPHA))
}

/// The analytic functions a scene may name, looked up by name.
/// One Gaussian bump of height 1 and width 0.15 at the centre of the cube.
pub fn gaussian(x: [f64; 3]) -> f64 {
    GaussianBump {
        centre: [0.5; 3],
        width: 0.15,
        height: 1.0,
    }
    .value(x)
}

/// The Genz test family (A. Genz, "Testing multidimensional integration
/// routines", 1984), in 3D with difficulty `a_i = GENZ_A` and shift
/// `u_i = GENZ_U` in every dimension: the standard set of smooth, peaked,
/// kinked and discontinuous integrands for sparse-grid methods.
pub const GENZ_A: f64 = 5.0;
pub const GENZ_U: [f64; 3] = [0.55, 0.45, 0.5];

/// Oscillatory: `cos(2 pi u_1 + sum a_i x_i)`, values in [-1, 1].
pub fn genz_oscillatory(x: [f64; 3]) -> f64 {
    (2.0 * std::f64::consts::PI * GENZ_U[0] + GENZ_A * x.iter().sum::<f64>()).cos()
}

/// Product peak: `prod (a_i^-2 + (x_i - u_i)^2)^-1`, scaled by `a^-6` to a
/// peak of 1 at `u`.
pub fn genz_product_peak(x: [f64; 3]) -> f64 {
    let a2 = GENZ_A * GENZ_A;
    (0..3)
        .map(|i| 1.0 / (1.0 + a2 * (x[i] - GENZ_U[i]).powi(2)))
        .product()
}

/// Corner peak: `(1 + sum a_i x_i / 3)^-4`, 1 at the origin corner.
pub fn genz_corner_peak(x: [f64; 3]) -> f64 {
    (1.0 + GENZ_A * x.iter().sum::<f64>() / 3.0).powi(-4)
}

/// Gaussian: `exp(-sum a_i^2 (x_i - u_i)^2)`.
pub fn genz_gaussian(x: [f64; 3]) -> f64 {
    let r2: f64 = (0..3).map(|i| (x[i] - GENZ_U[i]).powi(2)).sum();
    (-GENZ_A * GENZ_A * r2).exp()
}

/// Continuous, with a kink on the planes `x_i = u_i`:
/// `exp(-sum a_i |x_i - u_i|)`. Not differentiable there.
pub fn genz_continuous(x: [f64; 3]) -> f64 {
    (-GENZ_A * (0..3).map(|i| (x[i] - GENZ_U[i]).abs()).sum::<f64>()).exp()
}

/// Discontinuous: `exp(sum a_i x_i / 3)` where `x_1 <= u_1` and
/// `x_2 <= u_2`, 0 elsewhere: jumps of up to `e^a` across two planes.
pub fn genz_discontinuous(x: [f64; 3]) -> f64 {
    if x[0] > GENZ_U[0] || x[1] > GENZ_U[1] {
        0.0
    } else {
        (GENZ_A * x.iter().sum::<f64>() / 3.0).exp()
    }
}

/// A field on the unit cube.
pub type Field = fn([f64; 3]) -> f64;

/// The built-in functions by name, as scenes and `render-node` take them.
const FUNCTIONS: [(&str, Field); 9] = [
    ("blobs", blobs),
    ("marschner_lobb", marschner_lobb),
    ("gaussian", gaussian),
    ("genz_oscillatory", genz_oscillatory),
    ("genz_product_peak", genz_product_peak),
    ("genz_corner_peak", genz_corner_peak),
    ("genz_gaussian", genz_gaussian),
    ("genz_continuous", genz_continuous),
    ("genz_discontinuous", genz_discontinuous),
];

pub fn by_name(name: &str) -> Option<Field> {
    FUNCTIONS.iter().find(|(n, _)| *n == name).map(|(_, f)| *f)
}

/// Names accepted by [`by_name`], for error messages.
pub const NAMES: [&str; FUNCTIONS.len()] = {
    let mut names = [""; FUNCTIONS.len()];
    let mut i = 0;
    while i < FUNCTIONS.len() {
        names[i] = FUNCTIONS[i].0;
        i += 1;
    }
    names
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn marschner_lobb_matches_its_definition_at_known_points() {
        // Centre of the cube: r = 0, rho = cos(12 pi) = 1, sin(0) = 0.
        assert!((marschner_lobb([0.5; 3]) - 1.5 / 2.5).abs() < 1e-15);
        // Top face centre: w = 1 -> (1 - 1 + 0.5) / 2.5.
        assert!((marschner_lobb([0.5, 0.5, 1.0]) - 0.2).abs() < 1e-15);
        for name in NAMES {
            assert!(by_name(name).is_some(), "{name}");
        }
        assert!(by_name("genz").is_none());
    }

    #[test]
    fn the_genz_family_peaks_kinks_and_jumps_where_it_should() {
        let u = GENZ_U;
        assert_eq!(genz_product_peak(u), 1.0);
        assert_eq!(genz_gaussian(u), 1.0);
        assert_eq!(genz_continuous(u), 1.0);
        assert_eq!(genz_corner_peak([0.0; 3]), 1.0);
        assert!((gaussian([0.5; 3]) - 1.0).abs() < 1e-15);
        // The kink: equal one-sided slopes of opposite sign at x_1 = u_1.
        let h = 1e-7;
        let at = |d: f64| genz_continuous([u[0] + d, u[1], u[2]]);
        let (right, left) = ((at(h) - at(0.0)) / h, (at(0.0) - at(-h)) / h);
        assert!((right + GENZ_A).abs() < 1e-5 && (left - GENZ_A).abs() < 1e-5);
        // The jump across x_1 = u_1.
        let below = genz_discontinuous([u[0], 0.2, 0.3]);
        assert!(below > 1.0 && genz_discontinuous([u[0] + 1e-12, 0.2, 0.3]) == 0.0);
        for x in [[0.1, 0.9, 0.3], [0.7, 0.2, 0.6]] {
            assert!(genz_oscillatory(x).abs() <= 1.0);
        }
    }
}
