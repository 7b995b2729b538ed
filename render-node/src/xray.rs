//! X-ray rendering (the paper's Fig. 13): the line integral of the field
//! along the ray inside the unit cube. The exact method sums the closed-form
//! integrals of the interpolant's cubic segments (`sparse_grid::ray`); the
//! sampled method, kept as the reference it is measured against, applies the
//! midpoint rule with a fixed step. The display maps the integral `I` to
//! grey `1 - exp(-k I)`.

use crate::camera::Ray;
use sparse_grid::RegularGrid;

/// How the line integral is computed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Exact integrals of the cubic segments (up to rounding).
    #[default]
    Exact,
    /// The midpoint rule with steps no longer than `step`.
    Sampled,
}

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct XRay {
    /// Largest sample spacing in world units for the sampled method; the
    /// interval is split into equal steps no longer than this.
    pub step: f64,
    /// `k` in the grey mapping `1 - exp(-k I)`.
    pub exposure: f64,
    #[serde(default)]
    pub method: Method,
}

impl XRay {
    /// The integral along `ray` and its deterministic cost: basis-function
    /// terms computed (samples times subspaces when sampled, subspace
    /// updates of the segment walk when exact).
    pub fn integrate(&self, grid: &RegularGrid, ray: &Ray) -> (f64, u64) {
        let Some((enter, leave)) = ray.clip_to_unit_cube() else {
            return (0.0, 0);
        };
        match self.method {
            Method::Exact => {
                let mut walk = grid.ray_segments(
                    ray.origin.to_array(),
                    ray.direction.to_array(),
                    enter,
                    leave,
                );
                let integral = walk.by_ref().map(|segment| segment.integral()).sum();
                (integral, walk.work())
            }
            Method::Sampled => {
                let samples = ((leave - enter) / self.step).ceil().max(1.0) as u64;
                let h = (leave - enter) / samples as f64;
                let sum: f64 = (0..samples)
                    .map(|k| grid.evaluate(ray.at(enter + (k as f64 + 0.5) * h).to_array()))
                    .sum();
                (sum * h, samples * grid.subspaces().len() as u64)
            }
        }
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

    fn xray(method: Method, step: f64) -> XRay {
        XRay {
            step,
            exposure: 1.0,
            method,
        }
    }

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
        let (integral, cost) = xray(Method::Sampled, 1.0 / 64.0).integrate(&grid, &ray);
        assert_eq!(cost, 64);
        // The midpoint rule is exact for a hat whose kink lies on a sample
        // boundary: 32 steps each side.
        assert!((integral - 0.5).abs() < 1e-14, "{integral}");
        let (exact, _) = xray(Method::Exact, 1.0).integrate(&grid, &ray);
        assert!((exact - 0.5).abs() < 1e-15, "{exact}");
    }

    #[test]
    fn exact_and_finely_sampled_integrals_agree_on_the_default_scene() {
        let grid = RegularGrid::from_function(5, sparse_grid::analytic::blobs).unwrap();
        let ray = Ray {
            origin: DVec3::new(2.1, 1.5, 2.6),
            direction: (DVec3::splat(0.45) - DVec3::new(2.1, 1.5, 2.6)).normalize(),
        };
        let (exact, work) = xray(Method::Exact, 1.0).integrate(&grid, &ray);
        let (sampled, _) = xray(Method::Sampled, 1e-4).integrate(&grid, &ray);
        // Midpoint error ~ h^2/24 |f''| L with h = 1e-4: far below 1e-7.
        assert!((exact - sampled).abs() < 1e-7, "{exact} against {sampled}");
        assert!(work > 0);
    }

    #[test]
    fn a_ray_that_misses_costs_nothing_and_is_black() {
        let grid = RegularGrid::from_function(2, |_| 1.0).unwrap();
        let ray = Ray {
            origin: DVec3::new(2.0, 2.0, 2.0),
            direction: DVec3::X,
        };
        for method in [Method::Exact, Method::Sampled] {
            let x = xray(method, 0.01);
            assert_eq!(x.integrate(&grid, &ray), (0.0, 0));
            assert_eq!(x.shade(&grid, &ray), [0, 0, 0, 255]);
        }
    }
}
