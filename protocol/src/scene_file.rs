//! The scene file's format, once for everyone: `render-node` and the
//! relay read it (`render-node render --scene`, `relay --scene`), and the
//! viewer writes it ("Save view") and reads it back ("Open view"). Besides
//! the data (`dataset`, or `function` and `level`), every field may be left
//! out; the renderer then derives it from the data (render-node's
//! `scene::defaults`). This module holds only the format and the data types
//! it shares with the wire ([`WorldBox`], [`DataSource`]); parsing TOML is
//! the reader's business (protocol does not depend on a TOML crate).

use crate::rendering::{Colormap, ControlPoint, IsoSurface, Method, Mode, Reduction, Shading};
use crate::{Camera, PixelFormat, Rendering, View};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A scene as written. Every `Option` left out is completed from the data.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub function: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub level: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub basis: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dataset: Option<PathBuf>,
    /// The axes of a built-in function of more than three (`moving_gaussian`,
    /// the Genz family): 3 when left out.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dimensions: Option<u32>,
    /// The 3D volume of data of more than three axes ([`Reduction`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reduction: Option<Reduction>,
    #[serde(default)]
    pub tolerance: f64,
    #[serde(default = "default_display_tolerance")]
    pub display_tolerance: f64,
    #[serde(default)]
    pub view: ViewFile,
    #[serde(default)]
    pub shading: ShadingFile,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world_box: Option<WorldBox>,
}

fn default_display_tolerance() -> f64 {
    crate::rendering::DEFAULT_DISPLAY_TOLERANCE
}

/// [`View`] with every field but the pixel format optional.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViewFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub width: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height: Option<u32>,
    #[serde(default, skip_serializing_if = "PixelFormat::is_rgba8")]
    pub pixel_format: PixelFormat,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<Camera>,
}

/// [`Shading`] with every field optional.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShadingFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode: Option<Mode>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<Method>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exposure: Option<f64>,
    /// X-ray and MIP: the colour map of the grey level (grey if absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub colormap: Option<Colormap>,
    /// X-ray and MIP: 0 in the middle of the colour map, both signs shown
    /// (see `Shading::signed`; from the data if absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub signed: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub saturation: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub background: Option<[f64; 3]>,
    // Arrays of tables last: TOML writes them after the plain values.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub transfer: Option<Vec<ControlPoint>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub isosurfaces: Option<Vec<IsoSurface>>,
}

impl From<&Shading> for ShadingFile {
    /// Every field given. The pattern names each field of [`Shading`], so
    /// a field added there fails to compile here until the file carries it.
    fn from(shading: &Shading) -> Self {
        let Shading {
            mode,
            method,
            step,
            exposure,
            colormap,
            signed,
            transfer,
            isosurfaces,
            saturation,
            background,
        } = shading.clone();
        Self {
            mode: Some(mode),
            method: Some(method),
            step: Some(step),
            exposure: Some(exposure),
            colormap: Some(colormap),
            signed: Some(signed),
            transfer: Some(transfer),
            isosurfaces: Some(isosurfaces),
            saturation: Some(saturation),
            background: Some(background),
        }
    }
}

impl SceneFile {
    /// The scene of a frame: `data` seen in `view` with `rendering`, every
    /// field given, so that rendering it derives nothing from the data and
    /// gives that very frame.
    pub fn of_frame(
        data: &DataSource,
        world_box: Option<WorldBox>,
        view: &View,
        rendering: &Rendering,
    ) -> Self {
        Self {
            function: data.function.clone(),
            level: data.level,
            basis: data.basis.clone(),
            dataset: data.dataset.clone(),
            dimensions: data.dimensions,
            reduction: rendering.reduction.clone(),
            tolerance: rendering.tolerance,
            display_tolerance: rendering.display_tolerance,
            view: ViewFile {
                width: Some(view.width),
                height: Some(view.height),
                pixel_format: view.pixel_format,
                camera: Some(view.camera),
            },
            shading: ShadingFile::from(&rendering.shading),
            world_box,
        }
    }

    /// Whether completing this scene needs facts from its data.
    pub fn needs_data(&self) -> bool {
        let s = &self.shading;
        self.view.camera.is_none()
            || s.step.is_none()
            || s.exposure.is_none()
            || s.signed.is_none()
            || s.colormap.is_none()
            || s.transfer.is_none()
            || s.isosurfaces.is_none()
    }

    /// Where the data come from, as the file names them.
    pub fn data(&self) -> DataSource {
        DataSource {
            function: self.function.clone(),
            level: self.level,
            basis: self.basis.clone(),
            dataset: self.dataset.clone(),
            dimensions: self.dimensions,
        }
    }
}

/// Where a scene's data come from: a built-in function sampled on a
/// regular grid of `level` in `basis`, or a grid file `dataset` (absolute
/// when a relay sends it: what the render ranks resolved).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataSource {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub function: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub level: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub basis: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dataset: Option<PathBuf>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dimensions: Option<u32>,
}

impl DataSource {
    /// A short name for file names: the function, or the grid file's stem.
    pub fn short_name(&self) -> Option<String> {
        match (&self.function, &self.dataset) {
            (Some(function), _) => Some(function.clone()),
            (None, Some(path)) => path.file_stem().map(|s| s.to_string_lossy().into_owned()),
            (None, None) => None,
        }
    }
}

/// The axis-aligned box in world coordinates that the dataset's unit cube
/// maps to (default: the unit cube itself). World lengths are what X-ray
/// integrals, sample steps and densities are measured in.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldBox {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Default for WorldBox {
    fn default() -> Self {
        Self {
            min: [0.0; 3],
            max: [1.0; 3],
        }
    }
}

impl WorldBox {
    /// The box's extent per axis.
    pub fn size(&self) -> glam::DVec3 {
        glam::DVec3::from_array(self.max) - glam::DVec3::from_array(self.min)
    }

    /// The 8 corners; corner `i` takes `max` in axis `j` where bit `j` of
    /// `i` is set.
    pub fn corners(&self) -> [glam::DVec3; 8] {
        std::array::from_fn(|i| {
            glam::DVec3::from_array(std::array::from_fn(|j| match i >> j & 1 {
                0 => self.min[j],
                _ => self.max[j],
            }))
        })
    }

    /// The 12 edges as pairs of [`WorldBox::corners`] indices: the corners
    /// that differ in one bit.
    pub fn edges() -> [(usize, usize); 12] {
        let mut edges = [(0, 0); 12];
        let mut n = 0;
        for a in 0..8 {
            for j in 0..3 {
                let b = a | 1 << j;
                if b != a {
                    edges[n] = (a, b);
                    n += 1;
                }
            }
        }
        edges
    }

    /// Why this is no box: a non-finite coordinate, or an axis whose
    /// extent is not positive.
    pub fn validate(&self) -> Result<(), String> {
        let ordered = (0..3).all(|j| self.min[j] < self.max[j]);
        let finite = self.min.iter().chain(&self.max).all(|c| c.is_finite());
        if !(ordered && finite && self.size().is_finite()) {
            return Err(format!(
                "world_box must have finite min < max in every axis, got min {:?}, max {:?}",
                self.min, self.max
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_edges_join_corners_one_axis_apart_once_each() {
        let edges = WorldBox::edges();
        let mut seen = std::collections::HashSet::new();
        for (a, b) in edges {
            assert_eq!((a ^ b).count_ones(), 1);
            assert!(seen.insert((a, b)));
        }
        let corners = WorldBox::default().corners();
        assert_eq!(corners[0].to_array(), [0.0; 3]);
        assert_eq!(corners[7].to_array(), [1.0; 3]);
        assert_eq!(corners[2].to_array(), [0.0, 1.0, 0.0]);
    }

    #[test]
    fn boxes_without_volume_or_finite_corners_are_refused() {
        assert!(WorldBox::default().validate().is_ok());
        for (min, max) in [
            ([0.0; 3], [1.0, 0.0, 1.0]),
            ([0.0; 3], [1.0, f64::NAN, 1.0]),
            ([f64::NEG_INFINITY, 0.0, 0.0], [1.0; 3]),
            // Finite corners, but an extent that overflows.
            ([-f64::MAX, 0.0, 0.0], [f64::MAX, 1.0, 1.0]),
        ] {
            let error = WorldBox { min, max }.validate().unwrap_err();
            assert!(error.contains("world_box"), "{error}");
        }
    }

    #[test]
    fn a_frame_scene_gives_every_field_of_the_view_and_rendering() {
        let view = View {
            camera: Camera {
                eye: [2.0, 1.0, 3.0],
                target: [0.5; 3],
                up: [0.0, 1.0, 0.0],
                vertical_fov_deg: 30.0,
                orthographic_height: None,
            },
            width: 64,
            height: 32,
            pixel_format: PixelFormat::Rgba8,
        };
        let rendering = Rendering::default();
        let data = DataSource {
            function: Some("blobs".into()),
            level: Some(6),
            ..Default::default()
        };
        let file = SceneFile::of_frame(&data, Some(WorldBox::default()), &view, &rendering);
        assert!(!file.needs_data());
        assert_eq!(file.data(), data);
        assert_eq!(file.view.camera, Some(view.camera));
        assert_eq!(file.shading.exposure, Some(rendering.shading.exposure));
        // The wire's JSON carries it unchanged too.
        let json = serde_json::to_string(&file).unwrap();
        assert_eq!(serde_json::from_str::<SceneFile>(&json).unwrap(), file);
        assert_eq!(data.short_name().as_deref(), Some("blobs"));
        let file = DataSource {
            dataset: Some("/data/head.sgrid".into()),
            ..Default::default()
        };
        assert_eq!(file.short_name().as_deref(), Some("head"));
    }
}
