//! Direct volume rendering: emission-absorption, front to back, at
//! midpoints `h` apart; a sample of colour `c` and density `d` adds
//! `c (1 - exp(-d h))` behind what is already there.
//!
//! The exact method takes the samples' values from the segment cubics (a
//! few flops each, instead of one basis function per subspace), and skips a
//! segment whose value range the transfer function maps to zero density
//! without looking at its samples: they would add nothing. Both methods
//! sample at the same positions, so they differ by rounding and by what the
//! scene's tolerance leaves out, nothing else.

use super::composite::Compositor;
use super::{transfer, Method, Samples, Shading, Traced};
use crate::camera::Ray;
use crate::model::Model;
use sparse_grid::Segment;

pub fn trace(shading: &Shading, model: &Model, ray: &Ray, enter: f64, leave: f64) -> Traced {
    let samples = Samples::new(enter, leave, shading.step);
    let mut compositor = Compositor::new(shading.saturation);
    let absorb = |compositor: &mut Compositor, v: f64| {
        let (color, density) = transfer::at(&shading.transfer, v);
        if density > 0.0 {
            compositor.add(color, 1.0 - (-density * samples.spacing).exp());
        }
    };
    let cost = match shading.method {
        Method::Sampled => {
            let mut taken = 0;
            for s in samples.positions() {
                absorb(&mut compositor, model.evaluate(ray.at(s).to_array()));
                taken += 1;
                if compositor.saturated() {
                    break;
                }
            }
            taken * model.evaluation_cost()
        }
        Method::Exact => {
            // Empty-space skipping: a brick whose values all map to zero
            // density adds nothing, as a segment of them would not.
            let invisible = |low, high| transfer::max_density(&shading.transfer, low, high) == 0.0;
            let mut walk = model.walk_skipping(ray, enter, leave, &invisible);
            let transparent = |segment: &Segment| {
                let (low, high) = segment.range();
                transfer::max_density(&shading.transfer, low, high) == 0.0
            };
            let (mut k, mut evaluated) = (0, 0);
            for segment in walk.by_ref() {
                // This segment's samples; the last segment takes any that
                // rounding put past its end.
                let first = k;
                let end = segment.end();
                while k < samples.count && (samples.at(k) < end || segment_is_last(end, leave)) {
                    k += 1;
                }
                if k == first || (k - first > FEW_SAMPLES && transparent(&segment)) {
                    continue;
                }
                for j in first..k {
                    absorb(
                        &mut compositor,
                        segment.value_at(samples.at(j) - segment.start),
                    );
                    evaluated += 1;
                    if compositor.saturated() {
                        break;
                    }
                }
                if compositor.saturated() {
                    break;
                }
            }
            walk.work() + evaluated
        }
    };
    Traced {
        value: compositor.opacity(),
        rgba: compositor.over(shading.background),
        cost,
    }
}

/// Segments with at most this many samples are not tested for
/// transparency first: the test (the cubic's range, the transfer
/// function's largest density over it) costs about what sampling them
/// does, and a sample of zero density adds nothing either way. Most
/// segments of a fine grid hold no sample or one.
const FEW_SAMPLES: u64 = 2;

/// The walk's last segment runs to the exit (up to rounding).
fn segment_is_last(end: f64, leave: f64) -> bool {
    end >= leave - 1e-12 * leave.abs().max(1.0)
}
