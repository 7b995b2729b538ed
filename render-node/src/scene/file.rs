//! A scene file as written: besides the data (`dataset`, or `function` and
//! `level`), every field may be left out and is then taken from the data
//! ([`super::defaults`]). The completed [`super::Scene`] is what renders.

use crate::camera::WorldBox;
use protocol::rendering::{Colormap, ControlPoint, IsoSurface, Method, Mode};
use protocol::{Camera, PixelFormat};
use serde::Deserialize;
use std::path::PathBuf;

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub function: Option<String>,
    pub level: Option<u32>,
    pub basis: Option<String>,
    pub dataset: Option<PathBuf>,
    #[serde(default)]
    pub view: ViewFile,
    #[serde(default)]
    pub shading: ShadingFile,
    #[serde(default)]
    pub tolerance: f64,
    #[serde(default = "super::default_display_tolerance")]
    pub display_tolerance: f64,
    pub world_box: Option<WorldBox>,
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViewFile {
    pub camera: Option<Camera>,
    pub width: Option<u32>,
    pub height: Option<u32>,
    #[serde(default)]
    pub pixel_format: PixelFormat,
}

/// [`protocol::rendering::Shading`] with every field optional.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShadingFile {
    pub mode: Option<Mode>,
    pub method: Option<Method>,
    pub step: Option<f64>,
    pub exposure: Option<f64>,
    pub colormap: Option<Colormap>,
    pub transfer: Option<Vec<ControlPoint>>,
    pub isosurfaces: Option<Vec<IsoSurface>>,
    pub saturation: Option<f64>,
    pub background: Option<[f64; 3]>,
}

impl SceneFile {
    /// Whether completing this scene needs facts from its data.
    pub fn needs_data(&self) -> bool {
        let s = &self.shading;
        self.view.camera.is_none()
            || s.step.is_none()
            || s.exposure.is_none()
            || s.transfer.is_none()
            || s.isosurfaces.is_none()
    }
}
