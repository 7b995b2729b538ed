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

/// The analytic functions a scene may name, looked up by name.
pub fn by_name(name: &str) -> Option<fn([f64; 3]) -> f64> {
    match name {
        "blobs" => Some(blobs),
        _ => None,
    }
}

/// Names accepted by [`by_name`], for error messages.
pub const NAMES: &[&str] = &["blobs"];
