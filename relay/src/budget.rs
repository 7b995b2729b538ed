//! What one frame may cost this relay and its ranks. A view and rendering
//! that every rank *can* render (`View::validate`, `Rendering::validate`)
//! may still take hours (a 2048² frame sampled every 1e-5 world units is
//! 7e11 samples) or more memory than the front end has, and it stays in
//! force for every viewer. So the relay also refuses, by name, a frame over
//! its budget: image size, samples per ray and samples per frame.

use protocol::rendering::{Method, Mode};
use protocol::{Rendering, View};

/// The limits, from the relay's command line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameBudget {
    /// Most pixels in one frame.
    pub max_pixels: u64,
    /// Most samples a sampled ray may take (`chord / step`).
    pub max_ray_samples: u64,
    /// Most samples in one frame (`pixels x samples per ray`).
    pub max_frame_samples: u64,
    /// The world box's diagonal, the longest chord any ray has through the
    /// data (world units).
    pub world_diagonal: f64,
}

impl FrameBudget {
    /// Why a frame of `view`'s size is over budget, if it is: checked
    /// before anything is computed for that size.
    pub fn check_size(&self, view: &View) -> Result<(), String> {
        let pixels = view.pixels();
        if pixels > self.max_pixels {
            return Err(format!(
                "image size {}x{} is {pixels} pixels, over this relay's limit of {} (--max-pixels)",
                view.width, view.height, self.max_pixels
            ));
        }
        Ok(())
    }

    /// Why a frame of `view` with `rendering` is over budget, if it is.
    pub fn check(&self, view: &View, rendering: &Rendering) -> Result<(), String> {
        self.check_size(view)?;
        let pixels = view.pixels();
        let Some(per_ray) = self.samples_per_ray(rendering) else {
            return Ok(());
        };
        let step = rendering.shading.step;
        if per_ray > self.max_ray_samples as f64 {
            return Err(format!(
                "shading.step {step} takes up to {per_ray:.0} samples per ray through the {:.3}-unit data, over this relay's limit of {} (--max-ray-samples): use a step of at least {:.3e}",
                self.world_diagonal,
                self.max_ray_samples,
                self.world_diagonal / self.max_ray_samples as f64
            ));
        }
        let per_frame = per_ray * pixels as f64;
        if per_frame > self.max_frame_samples as f64 {
            return Err(format!(
                "shading.step {step} at {}x{} takes up to {per_frame:.3e} samples per frame, over this relay's limit of {:.3e} (--max-frame-samples): use a coarser step or a smaller image",
                view.width, view.height, self.max_frame_samples as f64
            ));
        }
        Ok(())
    }

    /// The most samples one ray takes, for renderings that sample (the
    /// sampled method, and volume mode's emission-absorption sum); `None`
    /// for exact X-ray, MIP and iso rays, whose cost the grid bounds.
    fn samples_per_ray(&self, rendering: &Rendering) -> Option<f64> {
        let shading = &rendering.shading;
        let samples = shading.method == Method::Sampled || shading.mode == Mode::Volume;
        samples.then(|| (self.world_diagonal / shading.step).ceil())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::Camera;

    const BUDGET: FrameBudget = FrameBudget {
        max_pixels: 4096 * 4096,
        max_ray_samples: 65536,
        max_frame_samples: 10_000_000_000,
        world_diagonal: 1.7320508075688772,
    };

    fn view(side: u32) -> View {
        View {
            camera: Camera {
                eye: [2.0, 1.5, 2.5],
                target: [0.5; 3],
                up: [0.0, 1.0, 0.0],
                vertical_fov_deg: 26.0,
                orthographic_height: None,
            },
            width: side,
            height: side,
            pixel_format: Default::default(),
        }
    }

    fn sampled(step: f64) -> Rendering {
        let mut rendering = Rendering::default();
        rendering.shading.method = Method::Sampled;
        rendering.shading.step = step;
        rendering
    }

    #[test]
    fn frames_over_budget_are_refused_by_the_limit_they_break() {
        let exact = Rendering::default();
        assert!(BUDGET.check(&view(4096), &exact).is_ok());
        let too_big = BUDGET.check(&view(4097), &exact).unwrap_err();
        assert!(too_big.contains("--max-pixels"), "{too_big}");
        // The 11-hour frame: 2048², step 1e-5.
        let fine = BUDGET.check(&view(2048), &sampled(1e-5)).unwrap_err();
        assert!(fine.contains("--max-ray-samples"), "{fine}");
        // 2048² at step 1e-4: 17 321 samples per ray, 7.3e10 per frame.
        let long = BUDGET.check(&view(2048), &sampled(1e-4)).unwrap_err();
        assert!(long.contains("--max-frame-samples"), "{long}");
        assert!(BUDGET.check(&view(512), &sampled(1e-4)).is_ok());
        // Exact X-ray ignores the step; volume mode samples either way.
        let mut exact_fine = Rendering::default();
        exact_fine.shading.step = 1e-5;
        assert!(BUDGET.check(&view(2048), &exact_fine).is_ok());
        exact_fine.shading.mode = Mode::Volume;
        assert!(BUDGET.check(&view(2048), &exact_fine).is_err());
    }
}
