//! What to render: the dataset, the first view, the X-ray parameters. The
//! built-in default scene needs no file: three Gaussian blobs sampled on a
//! level-6 grid (1023 points, 56 subspaces).

use crate::xray::{Method, XRay};
use anyhow::{anyhow, Context, Result};
use protocol::{Camera, View};
use serde::{Deserialize, Serialize};
use sparse_grid::RegularGrid;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Name of a built-in analytic function (`sparse_grid::analytic`).
    pub function: String,
    /// Level of the regular sparse grid the function is sampled on.
    pub level: u32,
    pub view: View,
    pub xray: XRay,
}

impl Default for Scene {
    fn default() -> Self {
        Self {
            function: "blobs".into(),
            level: 6,
            view: View {
                camera: Camera {
                    eye: [2.1, 1.5, 2.6],
                    target: [0.5, 0.5, 0.5],
                    up: [0.0, 1.0, 0.0],
                    vertical_fov_deg: 26.0,
                },
                width: 256,
                height: 256,
            },
            xray: XRay {
                step: 1.0 / 256.0,
                exposure: 6.0,
                method: Method::Exact,
            },
        }
    }
}

impl Scene {
    /// Parses a scene (JSON); empty input is the built-in default scene.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        if bytes.is_empty() {
            return Ok(Self::default());
        }
        let scene: Scene = serde_json::from_slice(bytes).context("invalid scene file")?;
        scene
            .view
            .validate()
            .map_err(|e| anyhow!("invalid scene view: {e}"))?;
        if !(scene.xray.step > 0.0 && scene.xray.step.is_finite()) {
            return Err(anyhow!(
                "invalid scene: xray.step must be a positive number, got {}",
                scene.xray.step
            ));
        }
        Ok(scene)
    }

    pub fn build_grid(&self) -> Result<RegularGrid> {
        let f = sparse_grid::analytic::by_name(&self.function).ok_or_else(|| {
            anyhow!(
                "unknown function {:?} in scene: the built-in ones are {:?}",
                self.function,
                sparse_grid::analytic::NAMES
            )
        })?;
        Ok(RegularGrid::from_function(self.level, f)?)
    }

    pub fn description(&self) -> String {
        format!(
            "{} on a regular level-{} sparse grid (linear basis)",
            self.function, self.level
        )
    }
}
