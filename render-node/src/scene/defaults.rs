//! What a scene leaves out, taken from its data (ParaView's "Apply"): a
//! camera that frames the world box, X-ray and MIP exposures from the
//! values and the box, a transfer function over the 2nd to 98th
//! percentiles, an iso-surface where the histogram parts the background
//! from the structure (Otsu's threshold; a signed field gets one surface
//! each side of 0, at the threshold of |value|). Every rank derives the same
//! scene from the same data (the rules are deterministic), so no rank has to
//! tell the others.

use crate::camera::WorldBox;
use glam::DVec3;
use protocol::rendering::{Colormap, ControlPoint, IsoSurface, Mode};
use protocol::Camera;

/// What the defaults are derived from.
#[derive(Clone, Debug, PartialEq)]
pub struct DataFacts {
    pub world: WorldBox,
    /// Smallest and largest value at the grid points: the range a viewer
    /// plots the transfer function over, so every default control point
    /// lies inside it.
    pub value_range: [f64; 2],
    /// The interpolant at the cell centres of a uniform lattice, sorted
    /// (non-finite values left out).
    pub sorted_samples: Vec<f64>,
}

impl DataFacts {
    pub fn new(world: WorldBox, value_range: [f64; 2], mut samples: Vec<f64>) -> Self {
        samples.retain(|v| v.is_finite());
        samples.sort_by(f64::total_cmp);
        Self {
            world,
            value_range,
            sorted_samples: samples,
        }
    }

    /// The `p`-th percentile of the samples (nearest rank), clamped into
    /// the value range; the range's middle without samples.
    pub fn percentile(&self, p: f64) -> f64 {
        let [low, high] = self.value_range;
        if self.sorted_samples.is_empty() {
            return 0.5 * (low + high);
        }
        let last = self.sorted_samples.len() - 1;
        let rank = ((p / 100.0) * last as f64).round() as usize;
        self.sorted_samples[rank.min(last)].clamp(low, high)
    }

    /// The values the transfer function spans: the 2nd to 98th
    /// percentiles, widened inside the value range when the data are
    /// (nearly) constant there, so that the control points are distinct.
    pub fn transfer_span(&self) -> [f64; 2] {
        let [low, high] = self.value_range;
        let (p2, p98) = (self.percentile(2.0), self.percentile(98.0));
        let tiny = 1e-9 * low.abs().max(high.abs()).max(f64::MIN_POSITIVE);
        if p98 - p2 > tiny {
            return [p2, p98];
        }
        if high - low > tiny {
            return [low, high];
        }
        // A constant field: any span around it shows it.
        let half = 0.5 * low.abs().max(1.0);
        [low - half, low + half]
    }

    /// Whether the field takes both signs in earnest: negative at its 2nd
    /// percentile and positive at its 98th, each tail at least a tenth of
    /// the other (a statistical map, a velocity component), rather than a
    /// few stray values of one sign (an interpolant's undershoot).
    pub fn is_signed(&self) -> bool {
        let (below, above) = (-self.percentile(2.0), self.percentile(98.0));
        below > 0.0 && above > 0.0 && below >= 0.1 * above && above >= 0.1 * below
    }

    /// The value a display scales to: the 98th percentile, of |value| for
    /// a signed field.
    fn bright(&self) -> f64 {
        match self.is_signed() {
            false => self.percentile(98.0),
            true => self.percentile(98.0).max(-self.percentile(2.0)),
        }
    }

    /// Otsu's threshold of the samples (mapped by `value`): over a
    /// histogram of [`HISTOGRAM_BINS`] bins spanning them, the bin edge
    /// that maximises the variance between the classes below and above it.
    /// For a volume that is mostly background with structure in it, that
    /// is where the structure begins, not inside the background as the
    /// median is. `None` without two distinct values.
    fn otsu_threshold(&self, value: impl Fn(f64) -> f64) -> Option<f64> {
        let values: Vec<f64> = self.sorted_samples.iter().map(|&v| value(v)).collect();
        let (low, high) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                (l.min(v), h.max(v))
            });
        let width = (high - low) / HISTOGRAM_BINS as f64;
        if !(width.is_finite() && width > 0.0) {
            return None;
        }
        let mut counts = [0.0f64; HISTOGRAM_BINS];
        for v in &values {
            let bin = (((v - low) / width) as usize).min(HISTOGRAM_BINS - 1);
            counts[bin] += 1.0;
        }
        // Bin centres as the class values; the edge after `bin` parts them.
        let centre = |bin: usize| low + (bin as f64 + 0.5) * width;
        let total = values.len() as f64;
        let sum: f64 = (0..HISTOGRAM_BINS).map(|b| counts[b] * centre(b)).sum();
        let (mut below, mut sum_below) = (0.0, 0.0);
        let mut best = (f64::NEG_INFINITY, None);
        for (bin, &count) in counts.iter().enumerate().take(HISTOGRAM_BINS - 1) {
            below += count;
            sum_below += count * centre(bin);
            let above = total - below;
            if below == 0.0 || above == 0.0 {
                continue;
            }
            let gap = sum_below / below - (sum - sum_below) / above;
            let between = below * above * gap * gap;
            if between > best.0 {
                best = (between, Some(low + (bin + 1) as f64 * width));
            }
        }
        best.1
    }

    /// The mean chord of a random line through the box (Cauchy: 4V/S).
    fn mean_chord(&self) -> f64 {
        let s = DVec3::from_array(self.world.max) - DVec3::from_array(self.world.min);
        let volume = s.x * s.y * s.z;
        let surface = 2.0 * (s.x * s.y + s.y * s.z + s.z * s.x);
        4.0 * volume / surface
    }
}

/// Bins of the histogram Otsu's threshold is taken over: 8 bits' worth,
/// as a scanner's or a solver's values are shown.
const HISTOGRAM_BINS: usize = 256;

/// Grey `1 - exp(-k v)` reaches this at a typical value: bright enough to
/// see structure, far from saturated.
const TYPICAL_GREY: f64 = 0.75;

/// `k` for the grey mapping of `mode`: MIP puts the 98th percentile at
/// [`TYPICAL_GREY`], X-ray the 98th percentile over a mean chord (a ray
/// through bright matter all the way), so that bright rays stay short of
/// white. Falls back to the built-in scene's 6 when the data give no scale.
pub fn exposure(mode: Mode, facts: &DataFacts) -> f64 {
    let bright = facts.bright();
    let typical = match mode {
        Mode::Mip => bright,
        _ => bright * facts.mean_chord(),
    };
    let k = -(1.0 - TYPICAL_GREY).ln() / typical;
    if k.is_finite() && k > 0.0 {
        k
    } else {
        6.0
    }
}

/// X-ray's and MIP's colour map: grey, or for a signed field Moreland's
/// cool-to-warm, whose neutral middle is 0.
pub fn colormap(facts: &DataFacts) -> Colormap {
    match facts.is_signed() {
        true => Colormap::CoolToWarm,
        false => Colormap::Grey,
    }
}

/// Four control points over [`DataFacts::transfer_span`], dark blue and
/// clear at the low end to pale yellow at the high end; the density
/// rises linearly so that a ray through the box at the top value becomes
/// about 95 % opaque over a mean chord (3 optical depths).
pub fn transfer(facts: &DataFacts) -> Vec<ControlPoint> {
    if facts.is_signed() {
        return two_sided_transfer(facts);
    }
    let [low, high] = facts.transfer_span();
    let density = 3.0 / facts.mean_chord();
    let colors = [
        [0.05, 0.1, 0.4],
        [0.2, 0.5, 0.9],
        [0.95, 0.55, 0.2],
        [1.0, 0.95, 0.75],
    ];
    colors
        .iter()
        .enumerate()
        .map(|(i, &color)| {
            let t = i as f64 / 3.0;
            ControlPoint {
                value: if i == 3 { high } else { low + t * (high - low) },
                color,
                density: t * density,
            }
        })
        .collect()
}

/// A signed field's transfer function: clear around 0, blue and denser
/// towards the negative tail, red towards the positive one, symmetric in
/// |value| up to the larger tail's 98th percentile (clamped into the value
/// range).
fn two_sided_transfer(facts: &DataFacts) -> Vec<ControlPoint> {
    let [low, high] = facts.value_range;
    let bright = facts.bright();
    let density = 3.0 / facts.mean_chord();
    let point = |value: f64, color, density| ControlPoint {
        value: value.clamp(low, high),
        color,
        density,
    };
    let mut points = vec![
        point(-bright, [0.15, 0.3, 0.95], density),
        point(-0.3 * bright, [0.4, 0.6, 0.95], 0.0),
        point(0.3 * bright, [0.95, 0.55, 0.4], 0.0),
        point(bright, [0.95, 0.2, 0.1], density),
    ];
    // A range narrower than the tails (clamped to the same value) keeps
    // its points distinct.
    points.dedup_by(|b, a| b.value <= a.value);
    points
}

/// The surfaces a scene without any gets: one opaque surface at Otsu's
/// threshold (the median when the samples give none); for a signed field,
/// a warm surface at +t and a cool one at -t, t the threshold of |value|
/// (as FSLeyes and nilearn threshold both signs).
pub fn isosurfaces(facts: &DataFacts) -> Vec<IsoSurface> {
    let [low, high] = facts.value_range;
    let surface = |value: f64, color| IsoSurface {
        value: value.clamp(low, high),
        color,
        opacity: 1.0,
    };
    if facts.is_signed() {
        if let Some(t) = facts.otsu_threshold(f64::abs).filter(|&t| t > 0.0) {
            return vec![
                surface(t, [0.95, 0.45, 0.2]),
                surface(-t, [0.25, 0.5, 0.95]),
            ];
        }
    }
    let value = facts
        .otsu_threshold(|v| v)
        .unwrap_or_else(|| facts.percentile(50.0));
    vec![surface(value, [0.9, 0.85, 0.7])]
}

/// The sample spacing: 1/256 of the box's shortest side (the built-in
/// scene's 1/256 on the unit cube).
pub fn step(world: &WorldBox) -> f64 {
    let s = DVec3::from_array(world.max) - DVec3::from_array(world.min);
    (s.min_element() / 256.0).max(protocol::rendering::MIN_STEP)
}

/// The vertical field of view of framed cameras, degrees.
const FRAMING_FOV_DEG: f64 = 26.0;

/// A camera looking at the box's centre from `direction` (world, towards
/// the eye) with `up`, at the nearest distance from which all eight corners
/// are inside a `width` x `height` image, plus a 5 % margin.
pub fn framing_camera(
    world: &WorldBox,
    direction: [f64; 3],
    up: [f64; 3],
    width: u32,
    height: u32,
) -> Camera {
    let (min, max) = (DVec3::from_array(world.min), DVec3::from_array(world.max));
    let centre = 0.5 * (min + max);
    let probe = Camera {
        eye: (centre + DVec3::from_array(direction)).to_array(),
        target: centre.to_array(),
        up,
        vertical_fov_deg: FRAMING_FOV_DEG,
        orthographic_height: None,
    };
    let frame = protocol::camera::CameraFrame::new(&probe, width, height)
        .expect("the framing direction is not along up");
    // A corner c (from the centre) is inside the image at eye distance d
    // when |c·right| <= half_width (d - c·back) and the same for up,
    // where back = -forward points to the eye.
    let back = -frame.forward;
    let distance = (0..8)
        .map(|k| {
            let corner = DVec3::new(
                if k & 1 == 0 { min.x } else { max.x },
                if k & 2 == 0 { min.y } else { max.y },
                if k & 4 == 0 { min.z } else { max.z },
            ) - centre;
            let depth = corner.dot(back);
            let across = corner.dot(frame.right).abs() / frame.half_width;
            let above = corner.dot(frame.up).abs() / frame.half_height;
            depth + across.max(above)
        })
        .fold(0.0, f64::max);
    Camera {
        eye: (centre + back * 1.05 * distance).to_array(),
        ..probe
    }
}

#[cfg(test)]
mod tests;
