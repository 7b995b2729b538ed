//! What a ray shows: the X-ray line integral of the field inside the unit
//! cube (the paper's Fig. 13), or its maximum (maximum intensity
//! projection). The exact method walks the interpolant's cubic segments
//! (`sparse_grid::ray`): closed-form integrals, exact maxima. The sampled
//! method, kept as the reference it is measured against, takes midpoint
//! samples with a fixed step. The display maps a value `v` to grey
//! `1 - exp(-k max(v, 0))`; float output keeps `v` itself.

use crate::camera::Ray;
use crate::model::Model;

/// What a pixel's value is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// The line integral of the field along the ray inside the cube.
    #[default]
    Xray,
    /// The maximum of the field along the ray inside the cube (0 for a ray
    /// that misses it).
    Mip,
}

/// How the value is computed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// From the exact cubic segments (up to rounding).
    #[default]
    Exact,
    /// From midpoint samples with steps no longer than `step`.
    Sampled,
}

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shading {
    #[serde(default)]
    pub mode: Mode,
    #[serde(default)]
    pub method: Method,
    /// Largest sample spacing in world units for the sampled method; the
    /// interval is split into equal steps no longer than this.
    pub step: f64,
    /// `k` in the grey mapping `1 - exp(-k v)`.
    pub exposure: f64,
}

impl Shading {
    /// The pixel value of `ray` and its deterministic cost: basis-function
    /// terms computed (samples times subspaces when sampled, subspace
    /// updates of the segment walk when exact). The exact method walks the
    /// subspaces `model` keeps, so it is within `model.tables.error_bound()`
    /// of the full interpolant pointwise (times the chord length for an
    /// integral); the sampled method evaluates the whole grid.
    pub fn trace(&self, model: &Model, ray: &Ray) -> (f64, u64) {
        let grid = &model.grid;
        let Some((enter, leave)) = ray.clip_to_unit_cube() else {
            return (0.0, 0);
        };
        match self.method {
            Method::Exact => {
                let mut walk = grid.ray_segments_with(
                    &model.tables,
                    ray.origin.to_array(),
                    ray.direction.to_array(),
                    enter,
                    leave,
                );
                let value = match self.mode {
                    Mode::Xray => walk.by_ref().map(|segment| segment.integral()).sum(),
                    Mode::Mip => walk
                        .by_ref()
                        .map(|segment| segment.max())
                        .fold(f64::MIN, f64::max),
                };
                (value, walk.work())
            }
            Method::Sampled => {
                let samples = ((leave - enter) / self.step).ceil().max(1.0) as u64;
                let h = (leave - enter) / samples as f64;
                let values = (0..samples)
                    .map(|k| grid.evaluate(ray.at(enter + (k as f64 + 0.5) * h).to_array()));
                let value = match self.mode {
                    Mode::Xray => values.sum::<f64>() * h,
                    Mode::Mip => values.fold(f64::MIN, f64::max),
                };
                (value, samples * grid.subspaces().len() as u64)
            }
        }
    }

    pub fn grey(&self, value: f64) -> u8 {
        let g = 1.0 - (-self.exposure * value.max(0.0)).exp();
        (g * 255.0).round().clamp(0.0, 255.0) as u8
    }

    pub fn shade(&self, model: &Model, ray: &Ray) -> [u8; 4] {
        let g = self.grey(self.trace(model, ray).0);
        [g, g, g, 255]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;
    use sparse_grid::RegularGrid;

    fn xray(method: Method, step: f64) -> Shading {
        Shading {
            mode: Mode::Xray,
            method,
            step,
            exposure: 1.0,
        }
    }

    #[test]
    fn integral_of_a_tensor_product_hat_along_an_axis() {
        // f = hat(x) hat(y) hat(z) of level 1 (the single level-1 point): on
        // the line x = y = 1/2 the integral over z is the hat's area, 1/2.
        let grid = Model::exact(
            RegularGrid::from_function(1, |x| {
                x.iter().map(|&c| 1.0 - (2.0 * c - 1.0).abs()).product()
            })
            .unwrap(),
        );
        let ray = Ray {
            origin: DVec3::new(0.5, 0.5, -1.0),
            direction: DVec3::Z,
        };
        let (integral, cost) = xray(Method::Sampled, 1.0 / 64.0).trace(&grid, &ray);
        assert_eq!(cost, 64);
        // The midpoint rule is exact for a hat whose kink lies on a sample
        // boundary: 32 steps each side.
        assert!((integral - 0.5).abs() < 1e-14, "{integral}");
        let (exact, _) = xray(Method::Exact, 1.0).trace(&grid, &ray);
        assert!((exact - 0.5).abs() < 1e-15, "{exact}");
    }

    #[test]
    fn exact_and_finely_sampled_integrals_agree_on_the_default_scene() {
        let grid =
            Model::exact(RegularGrid::from_function(5, sparse_grid::analytic::blobs).unwrap());
        let ray = Ray {
            origin: DVec3::new(2.1, 1.5, 2.6),
            direction: (DVec3::splat(0.45) - DVec3::new(2.1, 1.5, 2.6)).normalize(),
        };
        let (exact, work) = xray(Method::Exact, 1.0).trace(&grid, &ray);
        let (sampled, _) = xray(Method::Sampled, 1e-4).trace(&grid, &ray);
        // Midpoint error ~ h^2/24 |f''| L with h = 1e-4: far below 1e-7.
        assert!((exact - sampled).abs() < 1e-7, "{exact} against {sampled}");
        assert!(work > 0);
    }

    #[test]
    fn a_ray_that_misses_costs_nothing_and_is_black() {
        let grid = Model::exact(RegularGrid::from_function(2, |_| 1.0).unwrap());
        let ray = Ray {
            origin: DVec3::new(2.0, 2.0, 2.0),
            direction: DVec3::X,
        };
        for method in [Method::Exact, Method::Sampled] {
            let x = xray(method, 0.01);
            assert_eq!(x.trace(&grid, &ray), (0.0, 0));
            assert_eq!(x.shade(&grid, &ray), [0, 0, 0, 255]);
        }
    }

    #[test]
    fn the_exact_maximum_is_at_least_every_sample_and_close_to_a_fine_one() {
        let grid =
            Model::exact(RegularGrid::from_function(6, sparse_grid::analytic::blobs).unwrap());
        let ray = Ray {
            origin: DVec3::new(-1.0, 0.38, 0.4),
            direction: DVec3::X,
        };
        let mip = |method, step| {
            Shading {
                mode: Mode::Mip,
                ..xray(method, step)
            }
            .trace(&grid, &ray)
            .0
        };
        let exact = mip(Method::Exact, 1.0);
        for step in [1e-1, 1e-2, 1e-3] {
            assert!(mip(Method::Sampled, step) <= exact + 1e-15, "step {step}");
        }
        // The maximum can sit on a kink (a plane crossing), where sampling
        // converges only linearly: within |f'| h / 2 (|f'| < 20 here).
        assert!(exact - mip(Method::Sampled, 1e-4) < 1e-3);
        // At least the interpolant at the first blob's centre, on the ray.
        let centre = grid.grid.evaluate([0.32, 0.38, 0.4]);
        assert!(
            exact >= centre && exact < centre + 0.05,
            "{exact} against {centre}"
        );
    }
}
