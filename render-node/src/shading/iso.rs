//! Semi-transparent iso-surfaces, lit by a headlight (the paper's Fig. 14).
//!
//! The exact method finds each surface's hits as the roots of the segment
//! cubics ([`LevelCrossings`]: robust to tangential touches and flat
//! regions, see there); the sampled method, the classic one, finds sign
//! changes between consecutive samples and places the hit by linear
//! interpolation. Both shade a hit from the interpolant's gradient there
//! and composite the hits front to back. Once the hits found so far are
//! opaque enough, the walk stops (the opacity of a set of layers does not
//! depend on their order, so hits still to come can only lie behind).

use super::composite::Compositor;
use super::{IsoSurface, Method, Samples, Shading, Traced};
use crate::camera::{GridCoordinates, Ray};
use crate::model::Model;
use sparse_grid::{Crossing, LevelCrossings};

/// Excursions past an iso-value of at most this times the data's magnitude
/// ([`Model::magnitude`]) are touches, not surfaces: well above the walk's
/// rounding (1e-10 of the value range is what its tests guarantee at level
/// 14, and they see far less), far below anything visible.
pub const TOUCH: f64 = 1e-10;

/// Headlight shading: ambient, diffuse and a white highlight.
const AMBIENT: f64 = 0.25;
const DIFFUSE: f64 = 0.75;
const SPECULAR: f64 = 0.3;
const SHININESS: i32 = 40;

/// A hit of surface `surface` at ray parameter `s`.
#[derive(Clone, Copy, Debug)]
struct Hit {
    s: f64,
    surface: usize,
}

pub fn trace(shading: &Shading, model: &Model, ray: &Ray, enter: f64, leave: f64) -> Traced {
    let surfaces = &shading.isosurfaces;
    let mut hits = Vec::new();
    // The opacity of the hits found so far, in any order.
    let mut clear = 1.0;
    let mut found = |hits: &mut Vec<Hit>, hit: Hit| {
        clear *= 1.0 - surfaces[hit.surface].opacity;
        hits.push(hit);
        1.0 - clear >= shading.saturation
    };
    let mut cost = match shading.method {
        Method::Exact => {
            let touch = TOUCH * model.magnitude;
            let mut finders: Vec<LevelCrossings> = surfaces
                .iter()
                .map(|surface| LevelCrossings::new(surface.value, touch))
                .collect();
            let mut crossings: Vec<Crossing> = Vec::new();
            // Empty-space skipping: a brick whose values stay clear of
            // every iso-value (by more than a touch) holds no hit.
            let invisible = |low: f64, high: f64| {
                (surfaces.iter()).all(|s| s.value < low - touch || s.value > high + touch)
            };
            let mut walk = model.walk_skipping(ray, enter, leave, &invisible);
            let mut opaque = false;
            for segment in walk.by_ref() {
                for (surface, finder) in finders.iter_mut().enumerate() {
                    finder.push(&segment, &mut crossings);
                    for crossing in crossings.drain(..) {
                        opaque |= found(
                            &mut hits,
                            Hit {
                                s: crossing.s,
                                surface,
                            },
                        );
                    }
                }
                if opaque {
                    break;
                }
            }
            for (surface, finder) in finders.iter_mut().enumerate() {
                finder.finish(&mut crossings);
                for crossing in crossings.drain(..) {
                    found(
                        &mut hits,
                        Hit {
                            s: crossing.s,
                            surface,
                        },
                    );
                }
            }
            walk.work()
        }
        Method::Sampled => {
            let samples = Samples::new(enter, leave, shading.step);
            let mut previous: Option<(f64, f64)> = None;
            let mut taken = 0;
            for s in samples.positions() {
                let v = model.evaluate(ray.at(s).to_array());
                taken += 1;
                let mut opaque = false;
                if let Some((s0, v0)) = previous {
                    for (surface, iso) in surfaces.iter().enumerate() {
                        let (g0, g) = (v0 - iso.value, v - iso.value);
                        if (g0 >= 0.0) != (g >= 0.0) {
                            let s = s0 + (s - s0) * g0 / (g0 - g);
                            opaque |= found(&mut hits, Hit { s, surface });
                        }
                    }
                }
                if opaque {
                    break;
                }
                previous = Some((s, v));
            }
            taken * model.evaluation_cost()
        }
    };
    hits.sort_by(|a, b| a.s.total_cmp(&b.s));
    let mut compositor = Compositor::new(shading.saturation);
    for hit in &hits {
        let surface = &surfaces[hit.surface];
        compositor.add(lit(surface, model, ray, hit.s), surface.opacity);
        cost += model.evaluation_cost();
        if compositor.saturated() {
            break;
        }
    }
    Traced {
        value: compositor.opacity(),
        rgba: compositor.over(shading.background),
        cost,
    }
}

/// The colour of `surface` at `ray.at(s)` (`ray` in grid coordinates):
/// lit from the eye, two-sided,
/// with the normal along the interpolant's gradient there (facing the eye
/// where the gradient vanishes, as on a flat patch).
pub(super) fn lit(surface: &IsoSurface, model: &Model, ray: &Ray, s: f64) -> [f64; 3] {
    let (_, gradient) = model.evaluate_with_gradient(ray.at(s).to_array());
    let normal = model.world.gradient_to_world(gradient);
    let towards_eye = -model.world.direction_to_world(ray.direction);
    let facing = if normal.length() > 0.0 {
        normal.normalize().dot(towards_eye.normalize()).abs()
    } else {
        1.0
    };
    let highlight = SPECULAR * facing.powi(SHININESS);
    surface
        .color
        .map(|c| (c * (AMBIENT + DIFFUSE * facing) + highlight).min(1.0))
}
