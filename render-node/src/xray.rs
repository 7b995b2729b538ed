//! X-ray rendering (the paper's Fig. 13): the line integral of the field
//! along the ray inside the unit cube, here by the midpoint rule with a
//! fixed step. The display maps the integral `I` to grey `1 - exp(-k I)`.

use crate::camera::Ray;
use sparse_grid::RegularGrid;

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct XRay {
    /// Largest sample spacing in world units; the interval is split into
    /// equal steps no longer than this.
    pub step: f64,
    /// `k` in the grey mapping `1 - exp(-k I)`.
    pub exposure: f64,
}

impl XRay {
    /// The integral along `ray` and the number of samples it took (the
    /// ray's deterministic cost).
    pub fn integrate(&self, grid: &RegularGrid, ray: &Ray) -> (f64, u64) {
        let Some((enter, leave)) = ray.clip_to_unit_cube() else {
            return (0.0, 0);
        };
        let samples = ((leave - enter) / self.step).ceil().max(1.0) as u64;
        let h = (leave - enter) / samples as f64;
        let sum: f64 = (0..samples)
            .map(|k| grid.evaluate(ray.at(enter + (k as f64 + 0.5) * h).to_array()))
            .sum();
        (sum * h, samples)
    }

    pub fn grey(&self, integral: f64) -> u8 {
        let g = 1.0 - (-self.exposure * integral.max(0.0)).exp();
        (g * 255.0).round().clamp(0.0, 255.0) as u8
    }

    pub fn shade(&self, grid: &RegularGrid, ray: &Ray) -> [u8; 4] {
        let g = self.grey(self.integrate(grid, ray).0);
        [g, g, g, 255]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn integral_of_a_tensor_product_hat_along_an_axis() {
        // f = hat(x) hat(y) hat(z) of level 1 (the single level-1 point): on
        // the line x = y = 1/2 the integral over z is the hat's area, 1/2.
        let grid = RegularGrid::from_function(1, |x| {
            x.iter().map(|&c| 1.0 - (2.0 * c - 1.0).abs()).product()
        })
        .unwrap();
        let ray = Ray {
            origin: DVec3::new(0.5, 0.5, -1.0),
            direction: DVec3::Z,
        };
        let xray = XRay {
            step: 1.0 / 64.0,
            exposure: 1.0,
        };
        let (integral, samples) = xray.integrate(&grid, &ray);
        assert_eq!(samples, 64);
        // The midpoint rule is exact for a hat whose kink lies on a sample
        // boundary: 32 steps each side.
        assert!((integral - 0.5).abs() < 1e-14, "{integral}");
    }

    #[test]
    fn a_ray_that_misses_costs_nothing_and_is_black() {
        let grid = RegularGrid::from_function(2, |_| 1.0).unwrap();
        let ray = Ray {
            origin: DVec3::new(2.0, 2.0, 2.0),
            direction: DVec3::X,
        };
        let xray = XRay {
            step: 0.01,
            exposure: 1.0,
        };
        assert_eq!(xray.integrate(&grid, &ray), (0.0, 0));
        assert_eq!(xray.shade(&grid, &ray), [0, 0, 0, 255]);
    }
}
