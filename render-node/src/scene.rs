//! What to render: the dataset, the first view, the shading and the
//! tolerances, read from a TOML file (see `scenes/`). The built-in default
//! scene needs no file: three Gaussian blobs sampled on a level-6 grid (1023
//! points, 56 subspaces), X-ray, exact.

use crate::camera::WorldBox;
use crate::model::Model;
use crate::shading::Shading;
use anyhow::{anyhow, Context, Result};
use protocol::{Camera, View};
use serde::{Deserialize, Serialize};
use sparse_grid::{Basis, Grid, RegularGrid};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Name of a built-in analytic function (`sparse_grid::analytic`),
    /// sampled on the regular grid of `level`; or else `dataset`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub function: Option<String>,
    /// Level of the regular sparse grid the function is sampled on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub level: Option<u32>,
    /// The basis the function is sampled in: `linear` (the default; zero
    /// on the boundary), `linearBoundary` or `modlinear` (SG++'s names).
    /// A grid file carries its own.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub basis: Option<String>,
    /// A grid file (`.sgrid`, made by `sgrid build`) instead of `function`
    /// and `level`. A relative path is relative to the working directory of
    /// the program that reads the scene (each render rank, or `render-node
    /// render`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dataset: Option<std::path::PathBuf>,
    pub view: View,
    pub shading: Shading,
    /// Data units the exact renderer may deviate from the full interpolant
    /// by, at most, anywhere: subspaces whose surpluses sum to less are left
    /// out (see `Model`). 0, the default, renders the grid exactly.
    #[serde(default)]
    pub tolerance: f64,
    /// The largest error of a displayed 8-bit channel the renderer may
    /// make, in 8-bit steps (0.5, the default: every 8-bit pixel within 1
    /// of the exact render); 0 turns it off. `tolerance` applies as well,
    /// whichever is stricter.
    #[serde(default = "default_display_tolerance")]
    pub display_tolerance: f64,
    /// Where the dataset's unit cube is in the world the camera sees
    /// (default: the unit cube).
    #[serde(default)]
    pub world_box: WorldBox,
}

impl Default for Scene {
    fn default() -> Self {
        Self {
            function: Some("blobs".into()),
            level: Some(6),
            basis: None,
            dataset: None,
            view: View {
                camera: Camera {
                    eye: [2.1, 1.5, 2.6],
                    target: [0.5, 0.5, 0.5],
                    up: [0.0, 1.0, 0.0],
                    vertical_fov_deg: 26.0,
                    orthographic_height: None,
                },
                width: 256,
                height: 256,
                pixel_format: Default::default(),
            },
            shading: Shading::default(),
            tolerance: 0.0,
            display_tolerance: protocol::rendering::DEFAULT_DISPLAY_TOLERANCE,
            world_box: WorldBox::default(),
        }
    }
}

fn default_display_tolerance() -> f64 {
    protocol::rendering::DEFAULT_DISPLAY_TOLERANCE
}

impl Scene {
    /// Parses a scene (TOML, as in `scenes/`); empty input is the built-in
    /// default scene. Errors name the field (and the line) at fault.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        if bytes.is_empty() {
            return Ok(Self::default());
        }
        let text = std::str::from_utf8(bytes).context("invalid scene file: not UTF-8 text")?;
        let scene: Scene = toml::from_str(text).context("invalid scene file")?;
        scene
            .view
            .validate()
            .map_err(|e| anyhow!("invalid scene view: {e}"))?;
        scene.source()?;
        scene.basis()?;
        scene
            .rendering()
            .validate()
            .and_then(|()| scene.world_box.validate())
            .map_err(|e| anyhow!("invalid scene: {e}"))?;
        Ok(scene)
    }

    /// How the scene's first frame is rendered.
    pub fn rendering(&self) -> protocol::Rendering {
        protocol::Rendering {
            shading: self.shading.clone(),
            tolerance: self.tolerance,
            display_tolerance: self.display_tolerance,
        }
    }

    /// The grid, prepared for the scene's rendering (the subspaces its
    /// tolerances keep), and where it is.
    pub fn build_model(&self) -> Result<Model> {
        let mut model = Model::new(self.build_grid()?, self.tolerance);
        model.prepare(&self.rendering());
        model.world = self.world_box;
        Ok(model)
    }

    /// Where the grid comes from: a file, or a function and a level.
    fn source(&self) -> Result<Source<'_>> {
        match (&self.dataset, &self.function, self.level) {
            (Some(_), _, _) if self.basis.is_some() => Err(anyhow!(
                "invalid scene: a grid file carries its basis; basis is for function and level"
            )),
            (Some(path), None, None) => Ok(Source::File(path)),
            (None, Some(function), Some(level)) => Ok(Source::Function(function, level)),
            (Some(_), _, _) => Err(anyhow!(
                "invalid scene: dataset (a grid file) replaces function and level; give one or the other"
            )),
            (None, None, _) => Err(anyhow!(
                "invalid scene: no dataset: give function and level, or dataset (a grid file)"
            )),
            (None, Some(_), None) => Err(anyhow!("invalid scene: function needs a level")),
        }
    }

    /// The basis a function is sampled in.
    fn basis(&self) -> Result<Basis> {
        match &self.basis {
            None => Ok(Basis::Linear),
            Some(name) => name
                .parse()
                .map_err(|e| anyhow!("invalid scene: basis: {e}")),
        }
    }

    pub fn build_grid(&self) -> Result<Grid> {
        match self.source()? {
            Source::File(path) => sparse_grid::file::load_any(path)
                .with_context(|| format!("reading the scene's dataset {}", path.display())),
            Source::Function(function, level) => {
                let f = sparse_grid::analytic::by_name(function).ok_or_else(|| {
                    anyhow!(
                        "unknown function {function:?} in scene: the built-in ones are {:?}",
                        sparse_grid::analytic::NAMES
                    )
                })?;
                Ok(RegularGrid::sample(self.basis()?, level, f, |_, _| {})?.into())
            }
        }
    }

    pub fn description(&self) -> String {
        match self.source() {
            Ok(Source::File(path)) => format!("grid file {}", path.display()),
            Ok(Source::Function(function, level)) => {
                let basis = self.basis().map_or("?".into(), |b| b.to_string());
                format!("{function} on a regular level-{level} sparse grid ({basis} basis)")
            }
            Err(_) => "an incomplete scene".into(),
        }
    }
}

enum Source<'a> {
    File(&'a std::path::Path),
    Function(&'a str, u32),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_built_in_scene_is_scenes_blobs_toml() {
        let file = include_bytes!("../../scenes/blobs.toml");
        assert_eq!(Scene::from_bytes(file).unwrap(), Scene::default());
    }

    #[test]
    fn the_display_tolerance_is_half_a_step_unless_the_scene_says_otherwise() {
        assert_eq!(Scene::default().rendering(), protocol::Rendering::default());
        let good = include_str!("../../scenes/marschner-lobb.toml");
        let scene = Scene::from_bytes(good.as_bytes()).unwrap();
        assert_eq!(scene.rendering().display_tolerance, 0.5);
        let without = good.replace("display_tolerance = 0.5", "");
        assert_ne!(without, good);
        let scene = Scene::from_bytes(without.as_bytes()).unwrap();
        assert_eq!(
            scene.display_tolerance,
            protocol::rendering::DEFAULT_DISPLAY_TOLERANCE
        );
        let off = good.replace("display_tolerance = 0.5", "display_tolerance = 0.0");
        let scene = Scene::from_bytes(off.as_bytes()).unwrap();
        assert_eq!(scene.rendering().display_tolerance, 0.0);
        assert_eq!(scene.rendering().tolerance, scene.tolerance);
    }

    #[test]
    fn the_committed_scenes_parse_and_bad_ones_name_their_field() {
        for entry in std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes")).unwrap() {
            let path = entry.unwrap().path();
            let scene = Scene::from_bytes(&std::fs::read(&path).unwrap());
            assert!(scene.is_ok(), "{}: {:?}", path.display(), scene.err());
        }
        let good = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenes/marschner-lobb.toml"
        ))
        .unwrap();
        let cases = [
            (good.replace("mode = \"xray\"", "mode = \"glow\""), "mode"),
            (good.replace("width = 512", "width = 0"), "view"),
            (
                good.replace("step = 0.00390625", "step = -1.0"),
                "shading.step",
            ),
            (
                good.replace("eye = [2.1, 1.5, 2.6]", "eye = [0.5, 0.5, 0.5]"),
                "view",
            ),
            (good.replace("level = 7", "levle = 7"), "levle"),
            (
                good.replace("tolerance = 0.0", "tolerance = -1.0"),
                "tolerance",
            ),
            (
                good.replace("display_tolerance = 0.5", "display_tolerance = -1.0"),
                "display_tolerance",
            ),
            (
                good.replace("display_tolerance = 0.5", "display_tolerance = nan"),
                "display_tolerance",
            ),
            (
                good.replace("display_tolerance = 0.5", "display_tolerance = 300.0"),
                "display_tolerance",
            ),
            (
                good.replace("display_tolerance = 0.5", "display_tolerance = \"half\""),
                "display_tolerance",
            ),
        ];
        let volume = include_str!("../../scenes/blobs-volume.toml");
        let iso = include_str!("../../scenes/blobs-iso.toml");
        let first_point = volume.find("[[shading.transfer]]").unwrap();
        let more_cases = [
            (
                good.replace("mode = \"xray\"", "mode = \"volume\""),
                "shading.transfer is empty",
            ),
            (
                volume[..first_point].to_string(),
                "shading.transfer is empty",
            ),
            (
                volume.replace("value = 0.3", "value = 0.95"),
                "shading.transfer is not sorted",
            ),
            (
                volume.replace("density = 3.0", "density = -3.0"),
                "shading.transfer[1].density",
            ),
            (
                iso.replace("opacity = 0.3", "opacity = 0.0"),
                "shading.isosurfaces[0].opacity",
            ),
            (
                iso[..iso.find("[[shading.isosurfaces]]").unwrap()].to_string(),
                "shading.isosurfaces is empty",
            ),
            (
                iso.replace("saturation = 0.99", "saturation = 1.5"),
                "shading.saturation",
            ),
            (
                iso.replace(
                    "background = [0.05, 0.05, 0.08]",
                    "background = [0.05, 2.0, 0.08]",
                ),
                "shading.background",
            ),
            (
                good.replace("function = \"marschner_lobb\"", ""),
                "no dataset",
            ),
            (good.replace("level = 7", ""), "function needs a level"),
            (
                good.replace("level = 7", "dataset = \"x.sgrid\""),
                "replaces function and level",
            ),
            (
                format!("{good}\n[world_box]\nmin = [0.0, 0.0, 0.0]\nmax = [1.0, -1.0, 1.0]\n"),
                "world_box",
            ),
            (
                good.replace("level = 7", "level = 7\nbasis = \"poly\""),
                "basis: unknown basis \"poly\"",
            ),
            (
                good.replace("function = \"marschner_lobb\"", "dataset = \"x.sgrid\"")
                    .replace("level = 7", "basis = \"modlinear\""),
                "a grid file carries its basis",
            ),
        ];
        for (text, field) in cases.into_iter().chain(more_cases) {
            let error = format!("{:#}", Scene::from_bytes(text.as_bytes()).unwrap_err());
            assert!(error.contains(field), "{field}: {error}");
        }
        let unknown = Scene {
            function: Some("nothing".into()),
            ..Scene::default()
        };
        let error = unknown.build_grid().unwrap_err().to_string();
        assert!(
            error.contains("nothing") && error.contains("blobs"),
            "{error}"
        );
        assert!(Scene::from_bytes(b"\xff\xfe").is_err());
        let modlinear = Scene {
            basis: Some("modlinear".into()),
            ..Scene::default()
        };
        assert_eq!(
            modlinear.build_grid().unwrap().basis(),
            sparse_grid::Basis::ModLinear
        );
        assert!(modlinear.description().contains("modlinear basis"));
    }
}
