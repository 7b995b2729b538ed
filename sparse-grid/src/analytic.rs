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
pub fn by_name(name: &str) -> Option<fn([f64; 3]) -> f64> {
    match name {
        "blobs" => Some(blobs),
        "marschner_lobb" => Some(marschner_lobb),
        _ => None,
    }
}

/// Names accepted by [`by_name`], for error messages.
pub const NAMES: &[&str] = &["blobs", "marschner_lobb"];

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
    }
}
