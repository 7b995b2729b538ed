//! How a frame is rendered, beyond where it is seen from: the mode and its
//! parameters ([`Shading`]: transfer function, iso-surfaces, exposure,
//! colour map, ...)
//! and the tolerances, together a [`Rendering`]. These are plain data: the
//! render ranks trace rays with them (how is render-node's business), the
//! viewer edits them, and the relay checks them with
//! [`Rendering::validate`] before any rank sees them, so a bad transfer
//! function from a viewer is refused by name instead of ending the job.

pub mod colormap;
pub mod reduction;
pub mod transfer;

pub use colormap::Colormap;
pub use reduction::{AxisName, AxisUse, Reduction};
pub use transfer::ControlPoint;

use serde::{Deserialize, Serialize};

/// What a pixel shows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// The line integral of the field along the ray inside the cube.
    #[default]
    Xray,
    /// The maximum of the field along the ray inside the cube (0 for a ray
    /// that misses it).
    Mip,
    /// Emission-absorption through `transfer`, front to back.
    Volume,
    /// The `isosurfaces`, semi-transparent, lit from the eye.
    Iso,
}

impl Mode {
    pub const ALL: [Mode; 4] = [Mode::Xray, Mode::Mip, Mode::Volume, Mode::Iso];

    /// The name in scene files and on command lines.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Xray => "xray",
            Mode::Mip => "mip",
            Mode::Volume => "volume",
            Mode::Iso => "iso",
        }
    }
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Mode {
    type Err = String;

    fn from_str(name: &str) -> Result<Self, String> {
        Mode::ALL
            .into_iter()
            .find(|mode| mode.name() == name)
            .ok_or_else(|| format!("unknown mode {name:?}: the modes are xray, mip, volume, iso"))
    }
}

/// How the value is computed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// From the exact cubic segments (up to rounding).
    #[default]
    Exact,
    /// From pointwise midpoint samples with steps no longer than `step`.
    Sampled,
}

/// One surface: where the field equals `value`, in `color` (RGB in [0, 1])
/// with `opacity` in (0, 1].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IsoSurface {
    pub value: f64,
    pub color: [f64; 3],
    pub opacity: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shading {
    #[serde(default)]
    pub mode: Mode,
    #[serde(default)]
    pub method: Method,
    /// Largest sample spacing in world units: the sampled method's, and the
    /// volume mode's (both methods) for its emission-absorption sum. The
    /// ray's interval is split into equal steps no longer than this.
    pub step: f64,
    /// `k` in the grey mapping `1 - exp(-k v)` of X-ray and MIP.
    pub exposure: f64,
    /// X-ray and MIP: the colour of a grey level (grey when absent, so
    /// older scene files and peers keep their pictures).
    #[serde(default)]
    pub colormap: Colormap,
    /// X-ray and MIP of a field of both signs: 0 sits in the middle of the
    /// colour map, positive values above it and negative ones below, the
    /// same exposure both ways (a diverging map centred on 0 with a
    /// symmetric range); MIP shows the value of largest magnitude, with
    /// its sign. Absent: values below 0 show as 0.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub signed: bool,
    /// Volume mode: control points, sorted by value (see [`ControlPoint`]).
    #[serde(default)]
    pub transfer: Vec<ControlPoint>,
    /// Iso mode: the surfaces.
    #[serde(default)]
    pub isosurfaces: Vec<IsoSurface>,
    /// Volume and iso modes: a ray stops once its opacity reaches this
    /// (early ray termination; 1 never stops early). What lies behind can
    /// change the pixel by at most `1 - saturation`.
    #[serde(default = "default_saturation")]
    pub saturation: f64,
    /// Volume and iso modes: the colour behind the volume, RGB in [0, 1].
    #[serde(default)]
    pub background: [f64; 3],
}

fn default_saturation() -> f64 {
    0.99
}

/// The built-in scene's: X-ray, exact, exposure 6.
impl Default for Shading {
    fn default() -> Self {
        Self {
            mode: Mode::Xray,
            method: Method::Exact,
            step: 1.0 / 256.0,
            exposure: 6.0,
            colormap: Colormap::Grey,
            signed: false,
            transfer: Vec::new(),
            isosurfaces: Vec::new(),
            saturation: default_saturation(),
            background: [0.0; 3],
        }
    }
}

/// RGBA in [0, 1] to 8 bits, rounded.
pub fn to_rgba8(rgba: [f64; 4]) -> [u8; 4] {
    rgba.map(|c| (c * 255.0).round().clamp(0.0, 255.0) as u8)
}

/// Shortest sample spacing accepted, in world units: a ray through the unit
/// cube then takes at most about 170 000 samples, so one ray cannot hold a
/// rank (which only looks for a new view between rays) for minutes.
pub const MIN_STEP: f64 = 1e-5;

/// Most control points in a transfer function.
pub const MAX_CONTROL_POINTS: usize = 256;

/// Most iso-surfaces: each one is a root search along every segment.
pub const MAX_ISOSURFACES: usize = 16;

impl Shading {
    /// Whether the display is a colour composite (float output: colours)
    /// rather than a grey mapping of a raw value (float output: the value).
    pub fn is_composite(&self) -> bool {
        matches!(self.mode, Mode::Volume | Mode::Iso)
    }

    /// The grey level of an X-ray or MIP value, in [0, 1]: `1 - exp(-k v)`
    /// of `max(v, 0)`, or, [`Shading::signed`], `1/2 + sign(v) (1 -
    /// exp(-k |v|)) / 2` (its slope is at most `k / 2`).
    pub fn grey(&self, value: f64) -> f64 {
        let level = |v: f64| 1.0 - (-self.exposure * v).exp();
        match self.signed {
            false => level(value.max(0.0)),
            // NaN shows as 0, as unsigned.
            true if value.is_nan() => 0.5,
            true => 0.5 + 0.5 * level(value.abs()).copysign(value),
        }
    }

    /// The displayed colour of an X-ray or MIP value: the colour map of its
    /// grey level (the render ranks' pixels and the viewer's legend both).
    pub fn display_color(&self, value: f64) -> [f64; 3] {
        self.colormap.at(self.grey(value))
    }

    /// The 8-bit display of an X-ray or MIP value as it travels (f32, see
    /// [`crate::PixelFormat::Value`]): the render ranks' pixels and a
    /// viewer's mapping of the values it receives are this one function,
    /// so they agree to the bit.
    pub fn value_rgba8(&self, value: f32) -> [u8; 4] {
        let [r, g, b] = self.display_color(f64::from(value));
        to_rgba8([r, g, b, 1.0])
    }

    /// The steepest slope of a displayed channel over an X-ray or MIP
    /// value, `S k` (the colour map's steepest slope times the exposure):
    /// what turns a display tolerance into one in data units.
    pub fn display_slope(&self) -> f64 {
        self.colormap.steepest_slope() * self.exposure
    }

    /// Whether a frame shaded with `self` and one shaded with `other` hold
    /// the same values, so that one is the other mapped again: X-ray or MIP
    /// alike but for the exposure and the colour map (and, for X-ray, the
    /// signed display; signed MIP picks another value per ray).
    pub fn same_values_as(&self, other: &Shading) -> bool {
        !self.is_composite() && *other == self.with_mapping_of(other)
    }

    /// `self` displayed with `other`'s mapping of values: its exposure and
    /// colour map, and for X-ray its signed display.
    pub fn with_mapping_of(&self, other: &Shading) -> Shading {
        Shading {
            exposure: other.exposure,
            colormap: other.colormap,
            signed: match self.mode {
                Mode::Xray => other.signed,
                _ => self.signed,
            },
            ..self.clone()
        }
    }

    /// Why these settings cannot render, naming the field.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.step >= MIN_STEP && self.step.is_finite()) {
            return Err(format!(
                "shading.step must be a number >= {MIN_STEP} (world units), got {}",
                self.step
            ));
        }
        if !self.exposure.is_finite() {
            return Err(format!(
                "shading.exposure must be a finite number, got {}",
                self.exposure
            ));
        }
        if !(self.saturation > 0.0 && self.saturation <= 1.0) {
            return Err(format!(
                "shading.saturation must be in (0, 1], got {}",
                self.saturation
            ));
        }
        check_rgb("shading.background", self.background)?;
        transfer::validate(&self.transfer)?;
        validate_isosurfaces(&self.isosurfaces)?;
        match self.mode {
            Mode::Volume if self.transfer.is_empty() => Err(
                "shading.transfer is empty: volume mode needs at least one control point".into(),
            ),
            Mode::Iso if self.isosurfaces.is_empty() => {
                Err("shading.isosurfaces is empty: iso mode needs at least one surface".into())
            }
            _ => Ok(()),
        }
    }
}

/// Why these surfaces cannot be drawn, naming the field.
pub fn validate_isosurfaces(surfaces: &[IsoSurface]) -> Result<(), String> {
    if surfaces.len() > MAX_ISOSURFACES {
        return Err(format!(
            "shading.isosurfaces has {} surfaces, more than the {MAX_ISOSURFACES} allowed",
            surfaces.len()
        ));
    }
    for (i, surface) in surfaces.iter().enumerate() {
        if !surface.value.is_finite() {
            return Err(format!(
                "shading.isosurfaces[{i}].value must be finite, got {}",
                surface.value
            ));
        }
        check_rgb(&format!("shading.isosurfaces[{i}].color"), surface.color)?;
        if !(surface.opacity > 0.0 && surface.opacity <= 1.0) {
            return Err(format!(
                "shading.isosurfaces[{i}].opacity must be in (0, 1], got {}",
                surface.opacity
            ));
        }
    }
    Ok(())
}

/// Why `color` (the field `field`) is no RGB colour in [0, 1].
fn check_rgb(field: &str, color: [f64; 3]) -> Result<(), String> {
    if color.iter().all(|c| (0.0..=1.0).contains(c)) {
        Ok(())
    } else {
        Err(format!("{field} must be RGB in [0, 1], got {color:?}"))
    }
}

/// The default [`Rendering::display_tolerance`]: half an 8-bit step, so
/// every 8-bit pixel is within 1 of the exact render.
pub const DEFAULT_DISPLAY_TOLERANCE: f64 = 0.5;

/// Largest [`Rendering::display_tolerance`] accepted: the whole range of
/// an 8-bit channel.
pub const MAX_DISPLAY_TOLERANCE: f64 = 255.0;

fn default_display_tolerance() -> f64 {
    DEFAULT_DISPLAY_TOLERANCE
}

/// Everything about a frame that is not its camera, size or pixel format:
/// a change of it is a new epoch, as a change of the [`crate::View`] is.
/// The default is the built-in scene's: the full interpolant (`tolerance`
/// 0), displayed to within half an 8-bit step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rendering {
    pub shading: Shading,
    /// Data units the exact renderer may deviate from the full interpolant
    /// by, at most, anywhere: per brick, the subspaces whose local bounds
    /// sum to less are left out. 0 sets no such tolerance.
    pub tolerance: f64,
    /// The largest error of a displayed 8-bit channel the renderer may
    /// make, in 8-bit steps ([`DEFAULT_DISPLAY_TOLERANCE`], 0.5, by
    /// default: half a step, so every 8-bit pixel is within 1 of the exact
    /// render); 0 sets none. Where both tolerances are set the stricter
    /// holds; with both 0 the grid is rendered exactly. Iso-surfaces take
    /// no display tolerance (a hit moves by the error over the slope).
    #[serde(default = "default_display_tolerance")]
    pub display_tolerance: f64,
    /// Of data with more than three axes, the 3D volume shown
    /// ([`Reduction`]); absent: the first three axes, every other fixed at
    /// 0.5. Data of three axes may take one to reorder them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reduction: Option<Reduction>,
}

impl Default for Rendering {
    fn default() -> Self {
        Self {
            shading: Shading::default(),
            tolerance: 0.0,
            display_tolerance: DEFAULT_DISPLAY_TOLERANCE,
            reduction: None,
        }
    }
}

impl Rendering {
    /// Why this rendering cannot be done, naming the field.
    pub fn validate(&self) -> Result<(), String> {
        self.shading.validate()?;
        if !(self.tolerance >= 0.0 && self.tolerance.is_finite()) {
            return Err(format!(
                "tolerance must be a number >= 0, got {}",
                self.tolerance
            ));
        }
        if !(self.display_tolerance >= 0.0 && self.display_tolerance <= MAX_DISPLAY_TOLERANCE) {
            return Err(format!(
                "display_tolerance must be a number in [0, {MAX_DISPLAY_TOLERANCE}] \
                 (8-bit steps), got {}",
                self.display_tolerance
            ));
        }
        Ok(())
    }

    /// [`Rendering::validate`], and its reduction fits data of
    /// `dimensions` axes.
    pub fn validate_for(&self, dimensions: usize) -> Result<(), String> {
        self.validate()?;
        match &self.reduction {
            Some(reduction) if dimensions == 3 && *reduction != Reduction::first_three(3, 0.5) => {
                Err(
                    "reduction: data of three axes are drawn as they are: leave the reduction \
                     out (or make it [\"x\", \"y\", \"z\"])"
                        .into(),
                )
            }
            Some(reduction) => reduction.validate(dimensions),
            None => Ok(()),
        }
    }

    /// Whether `other` is `self` with another mapping of X-ray or MIP
    /// values ([`Shading::same_values_as`]) and the same tolerances and
    /// reduction: a frame of `self` in the `Value` format can be shown as
    /// one of `other` by mapping its values again.
    pub fn differs_only_in_mapping(&self, other: &Rendering) -> bool {
        self.shading.same_values_as(&other.shading)
            && Rendering {
                shading: self.shading.clone(),
                ..other.clone()
            } == *self
    }

    /// Whether a frame rendered with `self`, mapped with `other`'s
    /// exposure and colour map, keeps `other`'s display bound: the walk
    /// left out what `self`'s display tolerance allowed at `self`'s slope
    /// ([`Shading::display_slope`]), which a mapping no steeper keeps.
    pub fn mapping_keeps_bound(&self, other: &Rendering) -> bool {
        self.display_tolerance == 0.0
            || other.shading.display_slope() <= self.shading.display_slope()
    }

    /// Whether both tolerances are 0: the frame is the full interpolant,
    /// rendered exactly (up to rounding and the method).
    pub fn is_exact(&self) -> bool {
        self.tolerance == 0.0 && self.display_tolerance == 0.0
    }
}

#[cfg(test)]
mod tests;
