//! What a ray shows, in four modes, each by two methods.
//!
//! Modes: the X-ray line integral of the field inside the unit cube (the
//! paper's Fig. 13); its maximum (maximum intensity projection); direct
//! volume rendering (emission-absorption through a transfer function); and
//! semi-transparent shaded iso-surfaces (the paper's Fig. 14).
//!
//! Methods: `exact` walks the interpolant's cubic segments
//! (`sparse_grid::ray`; of voxels, one cubic per cell, `ray::cells`):
//! closed-form integrals, exact maxima, volume samples taken from the
//! cubics, iso-surface hits as their roots. `sampled`, kept as the
//! reference it is measured against, evaluates the data pointwise at
//! midpoints spaced at most `step` apart. Volume and iso rendering skip
//! the bricks whose value range shows nothing; MIP on voxels skips the
//! bricks whose largest value cannot beat the maximum so far.
//!
//! Display: X-ray and MIP map a value `v` to grey `1 - exp(-k max(v, 0))`
//! (signed: `1/2 + sign(v) (1 - exp(-k |v|)) / 2`, and MIP's value is the
//! one of largest magnitude) and show the colour map's colour of that grey
//! level (float output keeps `v`); volume and iso-surfaces composite colour front
//! to back over `background` (float output keeps the composited colour).

mod composite;
mod iso;
mod volume;

pub use protocol::rendering::{
    to_rgba8, transfer, ControlPoint, IsoSurface, Method, Mode, Shading,
};

use crate::camera::{GridCoordinates, Ray};
use crate::model::Model;
use protocol::PixelFormat;

/// What one ray gives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Traced {
    /// X-ray: the integral; MIP: the maximum; volume and iso: the opacity.
    pub value: f64,
    /// The displayed colour, RGBA in [0, 1] (alpha 1: composited over the
    /// background already).
    pub rgba: [f64; 4],
    /// The deterministic cost: basis-function terms computed (samples times
    /// subspaces when sampled, subspace updates of the segment walk when
    /// exact, plus one per cubic evaluated); of voxels, cells walked, bricks
    /// skipped and pointwise evaluations.
    pub cost: u64,
}

/// Tracing rays with a [`Shading`] (the settings are protocol data; how a
/// ray is traced with them is this crate's).
pub trait Trace {
    /// What `world_ray` shows. The exact method walks the subspaces `model`
    /// keeps, so it is within `model.error_bound()` of the full
    /// interpolant pointwise (times the chord length for an integral); the
    /// sampled method evaluates the whole grid.
    fn trace(&self, model: &Model, world_ray: &Ray) -> Traced;

    /// The display bytes of a ray.
    fn shade(&self, model: &Model, ray: &Ray) -> [u8; 4] {
        to_rgba8(self.trace(model, ray).rgba)
    }

    /// A ray's pixel appended in `format`: the display bytes, and for the
    /// float format what the EXR output holds for it.
    fn shade_into(&self, model: &Model, ray: &Ray, format: PixelFormat, out: &mut Vec<u8>);

    /// The float pixel of a traced ray, as in the EXR output: the composited
    /// colour (volume, iso), or the raw value in R, G and B with alpha 1
    /// (X-ray, MIP).
    fn float_pixel(&self, traced: &Traced) -> [f32; 4];
}

impl Trace for Shading {
    fn trace(&self, model: &Model, world_ray: &Ray) -> Traced {
        // From here on the ray is in grid coordinates, its parameter still
        // world distance.
        let ray = &model.world.to_grid(world_ray);
        let Some((enter, leave)) = ray.clip_to_unit_cube() else {
            return nothing(self);
        };
        let (value, cost) = match (self.mode, self.method) {
            (Mode::Volume, _) => {
                return volume::trace(self, model, ray, enter, leave);
            }
            (Mode::Iso, _) => {
                return iso::trace(self, model, ray, enter, leave);
            }
            (mode, Method::Exact) => {
                if mode == Mode::Xray {
                    let mut walk = model.walk(ray, enter, leave);
                    // As `Iterator::sum` adds, from -0.
                    let mut value = -0.0;
                    walk.for_each_segment(|segment| value += segment.integral());
                    (value, walk.work())
                } else if self.signed {
                    // Both extremes; a brick inside the range so far
                    // changes neither.
                    let range = std::cell::Cell::new((f64::MAX, f64::MIN));
                    let inside = |low: f64, high: f64| {
                        let (least, most) = range.get();
                        low >= least && high <= most
                    };
                    let mut walk = model.walk_skipping_if_free(ray, enter, leave, &inside);
                    walk.for_each_segment(|segment| {
                        let ((least, most), (low, high)) = (range.get(), segment.range());
                        range.set((least.min(low), most.max(high)));
                    });
                    let (least, most) = range.get();
                    (largest_magnitude(least, most), walk.work())
                } else {
                    // A brick whose largest value cannot beat the maximum so
                    // far changes nothing (where its range is free to ask).
                    let most = std::cell::Cell::new(f64::MIN);
                    let beaten = |_: f64, high: f64| high <= most.get();
                    let mut walk = model.walk_skipping_if_free(ray, enter, leave, &beaten);
                    walk.for_each_segment(|segment| most.set(segment.max_with(most.get())));
                    (most.get(), walk.work())
                }
            }
            (mode, Method::Sampled) => {
                let samples = Samples::new(enter, leave, self.step);
                let values = samples
                    .positions()
                    .map(|s| model.evaluate(ray.at(s).to_array()));
                let value = match (mode, self.signed) {
                    (Mode::Xray, _) => values.sum::<f64>() * samples.spacing,
                    (_, false) => values.fold(f64::MIN, f64::max),
                    (_, true) => {
                        let (least, most) =
                            values.fold((f64::MAX, f64::MIN), |(l, m), v| (l.min(v), m.max(v)));
                        largest_magnitude(least, most)
                    }
                };
                (value, samples.count * model.evaluation_cost())
            }
        };
        // The colour of the value as it travels (f32): a viewer that maps
        // the values it receives (`PixelFormat::Value`) shows these bytes.
        let [r, g, b] = self.display_color(f64::from(value as f32));
        Traced {
            value,
            rgba: [r, g, b, 1.0],
            cost,
        }
    }

    fn shade_into(&self, model: &Model, ray: &Ray, format: PixelFormat, out: &mut Vec<u8>) {
        let traced = self.trace(model, ray);
        if format.carries_values(self) {
            out.extend_from_slice(&(traced.value as f32).to_le_bytes());
        } else {
            format.push(to_rgba8(traced.rgba), self.float_pixel(&traced), out);
        }
    }

    fn float_pixel(&self, traced: &Traced) -> [f32; 4] {
        if self.is_composite() {
            traced.rgba.map(|c| c as f32)
        } else {
            let v = traced.value as f32;
            [v, v, v, 1.0]
        }
    }
}

/// Signed MIP's value of a ray whose values span `[least, most]`: the one
/// of larger magnitude, with its sign (the maximum on a tie).
fn largest_magnitude(least: f64, most: f64) -> f64 {
    match -least > most {
        true => least,
        false => most,
    }
}

/// A ray that misses the cube: the colour of the value 0 for X-ray and MIP
/// (the map's low end, black for grey; its middle when signed), the
/// background otherwise.
fn nothing(shading: &Shading) -> Traced {
    let [r, g, b] = match shading.mode {
        Mode::Xray | Mode::Mip => shading.display_color(0.0),
        Mode::Volume | Mode::Iso => shading.background,
    };
    Traced {
        value: 0.0,
        rgba: [r, g, b, 1.0],
        cost: 0,
    }
}

/// Equally spaced midpoints filling `[enter, leave]`, at most `step` apart:
/// the sampled method's, and the volume mode's for both methods.
#[derive(Clone, Copy, Debug)]
struct Samples {
    enter: f64,
    spacing: f64,
    count: u64,
}

impl Samples {
    fn new(enter: f64, leave: f64, step: f64) -> Self {
        let count = ((leave - enter) / step).ceil().max(1.0) as u64;
        Self {
            enter,
            spacing: (leave - enter) / count as f64,
            count,
        }
    }

    fn at(&self, k: u64) -> f64 {
        self.enter + (k as f64 + 0.5) * self.spacing
    }

    fn positions(&self) -> impl Iterator<Item = f64> + '_ {
        (0..self.count).map(|k| self.at(k))
    }
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod voxels_tests;
