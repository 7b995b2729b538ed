//! What to render: the dataset, the first view, the shading and the
//! tolerances, read from a TOML file (see `scenes/`). Besides the data,
//! every field may be left out: it is then derived from the data
//! ([`defaults`]), so a scene written by hand needs only `dataset`. The
//! built-in default scene needs no file: three Gaussian blobs sampled on a
//! level-6 grid (1023 points, 56 subspaces), X-ray, exact.

pub mod defaults;
mod file;

use crate::camera::WorldBox;
use crate::model::{Dataset, Model};
use crate::shading::Shading;
use anyhow::{anyhow, Context, Result};
use file::SceneFile;
use protocol::{Camera, View};
use sparse_grid::nd::NdGrid;
use sparse_grid::volume::{Limits, Volume, VoxelField};
use sparse_grid::{Basis, Grid, RegularGrid, Tolerance};
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// Name of a built-in analytic function (`sparse_grid::analytic`),
    /// sampled on the regular grid of `level`; or else `dataset`.
    pub function: Option<String>,
    /// Level of the regular sparse grid the function is sampled on.
    pub level: Option<u32>,
    /// The basis the function is sampled in: `linear` (the default; zero
    /// on the boundary), `linearBoundary` or `modlinear` (SG++'s names).
    /// A grid file carries its own.
    pub basis: Option<String>,
    /// A grid file (`.sgrid`, made by `sgrid`), or a volume (NRRD:
    /// `.nrrd`, `.nhdr`) whose voxels are rendered as they are. A relative path in a scene
    /// file is relative to the scene file's folder; without a file (the
    /// built-in scene, tests), to the working directory.
    pub dataset: Option<PathBuf>,
    /// The axes of a built-in function: 3 unless a d-dimensional one
    /// (`sparse_grid::nd::functions`) is asked for. A grid file carries
    /// its own.
    pub dimensions: Option<u32>,
    /// Of data with more than three axes, the 3D volume the first frame
    /// shows (absent: the first three axes, the others at 0.5).
    pub reduction: Option<protocol::Reduction>,
    pub view: View,
    pub shading: Shading,
    /// Data units the exact renderer may deviate from the full interpolant
    /// by, at most, anywhere: subspaces whose surpluses sum to less are left
    /// out (see `Model`). 0, the default, renders the grid exactly.
    pub tolerance: f64,
    /// The largest error of a displayed 8-bit channel the renderer may
    /// make, in 8-bit steps (0.5, the default: every 8-bit pixel within 1
    /// of the exact render); 0 turns it off. `tolerance` applies as well,
    /// whichever is stricter.
    pub display_tolerance: f64,
    /// Where the dataset's unit cube is in the world the camera sees
    /// (default: the box the grid file records, else the unit cube).
    pub world_box: WorldBox,
    /// The grid, when completing the scene already loaded it (public only
    /// so that `..Scene::default()` works elsewhere; it has no API).
    pub loaded: LoadedGrid,
}

/// A grid kept so that it is read once, with the source it was read from
/// (a scene whose source is changed afterwards reads the new one); not part
/// of what a scene is.
#[derive(Clone, Default)]
pub struct LoadedGrid(Option<(SourceKey, Arc<Data>)>);

type SourceKey = (
    Option<String>,
    Option<u32>,
    Option<String>,
    Option<PathBuf>,
    Option<u32>,
    Option<protocol::Reduction>,
);

/// What a scene's data are: a 3D grid or a volume's voxels, or a
/// higher-dimensional grid and the 3D grid its reduction gives.
#[derive(Clone)]
pub enum Data {
    Three(Dataset),
    Many { grid: Grid, many: Arc<NdGrid> },
}

impl Data {
    /// The 3D data the first frame shows.
    fn three(&self) -> Dataset {
        match self {
            Data::Three(dataset) => dataset.clone(),
            Data::Many { grid, .. } => Dataset::Grid(grid.clone()),
        }
    }
}

impl PartialEq for LoadedGrid {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for LoadedGrid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.0.is_some() {
            "loaded"
        } else {
            "not loaded"
        })
    }
}

/// The built-in scene: `scenes/blobs.toml`, completed from its data.
const BUILT_IN_SCENE: &str = include_str!("../../scenes/blobs.toml");

impl Default for Scene {
    fn default() -> Self {
        Self::from_bytes(BUILT_IN_SCENE.as_bytes()).expect("the built-in scene is valid")
    }
}

impl Scene {
    /// Parses a scene (TOML, as in `scenes/`), relative paths against the
    /// working directory; empty input is the built-in default scene.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        Self::from_bytes_in(bytes, None)
    }

    /// Parses a scene whose relative `dataset` path is relative to
    /// `folder` (the scene file's), and completes what it leaves out from
    /// its data. Errors name the field (and the line) at fault.
    pub fn from_bytes_in(bytes: &[u8], folder: Option<&Path>) -> Result<Self> {
        Self::with_dataset(bytes, folder, None)
    }

    /// [`Scene::from_bytes_in`], with `dataset` (if given) rendered instead
    /// of the scene's data: the scene's view and shading, or what the data
    /// give where it leaves them out. Without a scene (empty `bytes`),
    /// everything comes from the data.
    pub fn with_dataset(
        bytes: &[u8],
        folder: Option<&Path>,
        dataset: Option<&Path>,
    ) -> Result<Self> {
        let bytes = match (bytes.is_empty(), dataset) {
            (true, None) => BUILT_IN_SCENE.as_bytes(),
            _ => bytes,
        };
        let text = std::str::from_utf8(bytes).context("invalid scene file: not UTF-8 text")?;
        let mut file: SceneFile = toml::from_str(text).context("invalid scene file")?;
        if let (Some(folder), Some(path)) = (folder, &file.dataset) {
            file.dataset = Some(folder.join(path));
        }
        if let Some(dataset) = dataset {
            (file.function, file.level, file.basis) = (None, None, None);
            file.dataset = Some(dataset.to_path_buf());
        }
        let scene = Self::complete(file)?;
        scene
            .view
            .validate()
            .map_err(|e| anyhow!("invalid scene view: {e}"))?;
        scene
            .rendering()
            .validate()
            .and_then(|()| scene.world_box.validate())
            .map_err(|e| anyhow!("invalid scene: {e}"))?;
        Ok(scene)
    }

    /// A scene with every field the file leaves out taken from the data,
    /// which is loaded (once, and kept) only if something is left out.
    fn complete(file: SceneFile) -> Result<Self> {
        // The data alone, to check and load them; the rest is filled below.
        let source = Self {
            function: file.function.clone(),
            level: file.level,
            basis: file.basis.clone(),
            dataset: file.dataset.clone(),
            dimensions: file.dimensions,
            reduction: file.reduction.clone(),
            view: View {
                camera: Camera {
                    eye: [0.0, 0.0, 1.0],
                    target: [0.0; 3],
                    up: [0.0, 1.0, 0.0],
                    vertical_fov_deg: 26.0,
                    orthographic_height: None,
                },
                width: 1,
                height: 1,
                pixel_format: Default::default(),
            },
            shading: Shading::default(),
            tolerance: 0.0,
            display_tolerance: protocol::rendering::DEFAULT_DISPLAY_TOLERANCE,
            world_box: WorldBox::default(),
            loaded: LoadedGrid::default(),
        };
        source.source()?;
        source.basis()?;
        if let Some(world) = file.world_box {
            world
                .validate()
                .map_err(|e| anyhow!("invalid scene: {e}"))?;
        }
        let needs_data = file.needs_data() || (file.world_box.is_none() && file.dataset.is_some());
        let (loaded, facts, anatomical) = match needs_data {
            false => (LoadedGrid::default(), None, false),
            true => {
                let (data, recorded_world) = source.load_data()?;
                let world = file.world_box.or(recorded_world).unwrap_or_default();
                let three = data.three();
                let facts = crate::model::data_facts(&three, world);
                let anatomical = crate::model::anatomical_axes(&three).is_some();
                (
                    LoadedGrid(Some((source.source_key(), Arc::new(data)))),
                    Some(facts),
                    anatomical,
                )
            }
        };
        let world_box = file
            .world_box
            .or(facts.as_ref().map(|f| f.world))
            .unwrap_or_default();
        let facts = || {
            facts
                .as_ref()
                .expect("the data were loaded for what is left out")
        };
        let (view, shading) = (file.view, file.shading);
        let (width, height) = (view.width.unwrap_or(256), view.height.unwrap_or(256));
        let camera = match view.camera {
            Some(camera) => camera,
            None => {
                let framing = match (anatomical, file.dataset.is_some()) {
                    (true, _) => Framing::FromTheFront,
                    (false, true) => Framing::File,
                    (false, false) => Framing::Function,
                };
                framing_camera(&world_box, framing, width, height)?
            }
        };
        let mode = shading.mode.unwrap_or_default();
        Ok(Self {
            view: View {
                camera,
                width,
                height,
                pixel_format: view.pixel_format,
            },
            shading: Shading {
                mode,
                method: shading.method.unwrap_or_default(),
                step: shading.step.unwrap_or_else(|| defaults::step(&world_box)),
                exposure: shading
                    .exposure
                    .unwrap_or_else(|| defaults::exposure(mode, facts())),
                colormap: shading
                    .colormap
                    .unwrap_or_else(|| defaults::colormap(facts())),
                signed: shading.signed.unwrap_or_else(|| facts().is_signed()),
                transfer: shading
                    .transfer
                    .unwrap_or_else(|| defaults::transfer(facts())),
                isosurfaces: shading
                    .isosurfaces
                    .unwrap_or_else(|| defaults::isosurfaces(facts())),
                saturation: shading.saturation.unwrap_or(Shading::default().saturation),
                background: shading.background.unwrap_or_default(),
            },
            tolerance: file.tolerance,
            display_tolerance: file.display_tolerance,
            world_box,
            loaded,
            ..source
        })
    }

    /// How the scene's first frame is rendered.
    pub fn rendering(&self) -> protocol::Rendering {
        protocol::Rendering {
            shading: self.shading.clone(),
            tolerance: self.tolerance,
            display_tolerance: self.display_tolerance,
            reduction: self.reduction.clone(),
        }
    }

    /// The grid, prepared for the scene's rendering (the subspaces its
    /// tolerances keep), and where it is.
    pub fn build_model(&self) -> Result<Model> {
        let data = self.build_data()?;
        let mut model = match data {
            Data::Three(dataset) => Model::of(dataset, self.tolerance),
            Data::Many { grid, many } => Model::reduced(
                many,
                grid,
                self.reduction.clone(),
                Tolerance::pointwise(self.tolerance),
            ),
        };
        // Before `prepare`: the display tolerance's chord is the world box's.
        model.world = self.world_box;
        model.prepare(&self.rendering(), &self.view)?;
        Ok(model)
    }

    /// Where the grid comes from: a file, or a function and a level.
    fn source(&self) -> Result<Source<'_>> {
        match (&self.dataset, &self.function, self.level) {
            (Some(_), _, _) if self.basis.is_some() => Err(anyhow!(
                "invalid scene: a grid file carries its basis; basis is for function and level"
            )),
            (Some(_), _, _) if self.dimensions.is_some() => Err(anyhow!(
                "invalid scene: a grid file carries its dimensions; dimensions is for function and level"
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

    /// The scene's 3D grid (of a higher-dimensional dataset, its
    /// reduction's): the one completing it loaded, or a fresh one.
    pub fn build_grid(&self) -> Result<Grid> {
        match self.build_data()?.three() {
            Dataset::Grid(grid) => Ok(grid),
            Dataset::Voxels(_) => Err(anyhow!(
                "the scene's dataset is a volume's voxels, not a sparse grid (`sgrid build --volume` makes one)"
            )),
        }
    }

    fn build_data(&self) -> Result<Data> {
        match &self.loaded.0 {
            Some((key, data)) if *key == self.source_key() => Ok(Data::clone(data)),
            _ => Ok(self.load_data()?.0),
        }
    }

    fn source_key(&self) -> SourceKey {
        (
            self.function.clone(),
            self.level,
            self.basis.clone(),
            self.dataset.clone(),
            self.dimensions,
            self.reduction.clone(),
        )
    }

    /// Reads the dataset (and the world box its file records) or samples
    /// the function; reduces data of more than three axes.
    fn load_data(&self) -> Result<(Data, Option<WorldBox>)> {
        let (many, world) = match self.source()? {
            Source::File(path) => match load_dataset(path)
                .with_context(|| format!("reading the scene's dataset {}", path.display()))?
            {
                (Loaded::Three(dataset), world) => {
                    self.check_three_axes()?;
                    return Ok((Data::Three(dataset), world));
                }
                (Loaded::Many(many), world) => (many, world),
            },
            Source::Function(function, level) => match self.dimensions.unwrap_or(3) {
                3 => {
                    let f = sparse_grid::analytic::by_name(function).ok_or_else(|| {
                        anyhow!(
                            "unknown function {function:?} in scene: the built-in ones are {:?}",
                            sparse_grid::analytic::NAMES
                        )
                    })?;
                    self.check_three_axes()?;
                    let grid = RegularGrid::sample(self.basis()?, level, f, |_, _| {})?;
                    return Ok((Data::Three(Dataset::Grid(grid.into())), None));
                }
                dimensions => (sample_nd(function, dimensions, self.basis()?, level)?, None),
            },
        };
        let many = Arc::new(many);
        let grid = crate::model::reduce(&many, self.reduction.as_ref())?;
        Ok((Data::Many { grid, many }, world))
    }

    /// A reduction of data of three axes is none at all.
    fn check_three_axes(&self) -> Result<()> {
        self.rendering()
            .validate_for(3)
            .map_err(|e| anyhow!("invalid scene: {e}"))
    }

    /// Where the data come from, as a scene file names them, with a grid
    /// file's path made absolute (against the working directory): what a
    /// viewer's saved view names, so that it renders the same data.
    pub fn data_source(&self) -> protocol::scene_file::DataSource {
        protocol::scene_file::DataSource {
            function: self.function.clone(),
            level: self.level,
            basis: self.basis.clone(),
            dimensions: self.dimensions,
            dataset: self
                .dataset
                .as_deref()
                .map(|path| std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf())),
        }
    }

    /// Each mode's settings as the defaults take them from `model`'s data
    /// in this scene's world box (what a viewer switches to).
    pub fn fitted(&self, model: &Model) -> protocol::Fitted {
        let facts = crate::model::data_facts(&model.dataset(), self.world_box);
        use protocol::rendering::{transfer, validate_isosurfaces, Mode};
        // Data too degenerate for a valid default send none: the viewer
        // then makes its own (a Welcome the viewer refuses would be worse).
        let mut transfer = defaults::transfer(&facts);
        if transfer::validate(&transfer).is_err() {
            transfer.clear();
        }
        let mut isosurfaces = defaults::isosurfaces(&facts);
        if validate_isosurfaces(&isosurfaces).is_err() {
            isosurfaces.clear();
        }
        protocol::Fitted {
            xray_exposure: defaults::exposure(Mode::Xray, &facts),
            mip_exposure: defaults::exposure(Mode::Mip, &facts),
            transfer,
            isosurfaces,
        }
    }

    pub fn description(&self) -> String {
        match self.source() {
            Ok(Source::File(path)) if is_volume_name(path) => {
                format!("volume {} (voxels)", path.display())
            }
            Ok(Source::File(path)) => format!("grid file {}", path.display()),
            Ok(Source::Function(function, level)) => {
                let basis = self.basis().map_or("?".into(), |b| b.to_string());
                let dimensions = match self.dimensions.unwrap_or(3) {
                    3 => String::new(),
                    d => format!("{d}-dimensional "),
                };
                format!(
                    "{function} on a regular {dimensions}level-{level} sparse grid ({basis} basis)"
                )
            }
            Err(_) => "an incomplete scene".into(),
        }
    }
}

/// The camera of a scene without one: the built-in scene's direction (y
/// up) for a built-in function, z up (the usual convention of volumes and
/// simulations) for a grid file.
/// Where a scene without a camera looks from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Framing {
    /// A built-in function: y up, from the front right above.
    Function,
    /// A data file: z up (a volume's slices stack along z), from x, y, z.
    File,
    /// Data in an anatomical space (RAS): from the front (anterior, +y),
    /// a little from the right and above, superior up.
    FromTheFront,
}

fn framing_camera(world: &WorldBox, framing: Framing, width: u32, height: u32) -> Result<Camera> {
    if !(1..=View::MAX_SIDE).contains(&width) || !(1..=View::MAX_SIDE).contains(&height) {
        return Err(anyhow!(
            "invalid scene view: width and height must be 1 to {}, got {width} x {height}",
            View::MAX_SIDE
        ));
    }
    let (direction, up) = match framing {
        Framing::Function => ([1.6, 1.0, 2.1], [0.0, 1.0, 0.0]),
        Framing::File => ([1.6, 2.1, 1.0], [0.0, 0.0, 1.0]),
        Framing::FromTheFront => ([0.7, 2.4, 0.6], [0.0, 0.0, 1.0]),
    };
    Ok(defaults::framing_camera(
        world, direction, up, width, height,
    ))
}

/// A dataset file's data, 3D or not.
enum Loaded {
    Three(Dataset),
    Many(NdGrid),
}

/// Whether `path` is named as a volume, NRRD or NIfTI (for words only: the
/// data are told apart by their first bytes).
fn is_volume_name(path: &Path) -> bool {
    let name = path.to_string_lossy();
    [".nrrd", ".nhdr", ".nii", ".nii.gz"]
        .iter()
        .any(|suffix| name.ends_with(suffix))
}

/// A dataset file and the world box it records (a volume's physical
/// extent, a Tasmanian grid's domain; none for more than three axes): a
/// grid file (`.sgrid`), or a volume (NRRD or NIfTI, told apart by its
/// first bytes, whatever its name), whose voxels are rendered as they are,
/// read within the default [`sparse_grid::volume::Limits`] (a detached
/// data file only beside its header).
fn load_dataset(path: &Path) -> Result<(Loaded, Option<WorldBox>)> {
    // A regular file only: a FIFO or device would block or never end.
    let (kind, _) = sparse_grid::file::kind_of_file(path)?;
    if sparse_grid::volume::Format::of(kind).is_some() {
        let volume = Volume::read_any_within(path, &Limits::default())?;
        for note in volume.notes() {
            eprintln!("render-node: {}: {note}", path.display());
        }
        let bounds = volume.world_bounds();
        let world = WorldBox {
            min: bounds.min,
            max: bounds.max,
        };
        let voxels = Arc::new(VoxelField::new(volume));
        return Ok((Loaded::Three(Dataset::Voxels(voxels)), Some(world)));
    }
    let bytes = sparse_grid::input::read_regular(path)?;
    if sparse_grid::file::dimension_of(&bytes)? != 3 {
        return Ok((Loaded::Many(sparse_grid::file::decode_nd(&bytes)?), None));
    }
    let dataset = sparse_grid::file::decode_dataset(&bytes)?;
    let world = dataset.world.map(|w| WorldBox {
        min: w.min,
        max: w.max,
    });
    Ok((Loaded::Three(Dataset::Grid(dataset.grid)), world))
}

/// A d-dimensional built-in function sampled on the regular grid of
/// `level`.
fn sample_nd(function: &str, dimensions: u32, basis: Basis, level: u32) -> Result<NdGrid> {
    use sparse_grid::nd::functions;
    let (f, fewest) = functions::by_name(function).ok_or_else(|| {
        anyhow!(
            "unknown function {function:?} for {dimensions} dimensions: the built-in ones are {:?}",
            functions::names().collect::<Vec<_>>()
        )
    })?;
    if (dimensions as usize) < fewest {
        return Err(anyhow!(
            "invalid scene: {function} needs at least {fewest} dimensions, got {dimensions}"
        ));
    }
    let grid = NdGrid::regular(dimensions as usize, basis, level)
        .map_err(|e| anyhow!("invalid scene: {e}"))?;
    Ok(grid.sample(f)?)
}

enum Source<'a> {
    File(&'a std::path::Path),
    Function(&'a str, u32),
}

#[cfg(test)]
mod volume_tests;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_built_in_scene_is_scenes_blobs_toml_completed_from_its_data() {
        let scene = Scene::default();
        assert_eq!(Scene::from_bytes(b"").unwrap(), scene);
        assert_eq!(scene.function.as_deref(), Some("blobs"));
        assert_eq!(scene.level, Some(6));
        let rendering = scene.rendering();
        let built_in = protocol::Rendering::default();
        assert_eq!(rendering.shading.mode, built_in.shading.mode);
        assert_eq!(rendering.shading.exposure, built_in.shading.exposure);
        assert_eq!(rendering.display_tolerance, built_in.display_tolerance);
        // What blobs.toml leaves out comes from the data, ready for a
        // viewer that switches to volume or iso mode.
        assert_eq!(rendering.shading.transfer.len(), 4);
        assert_eq!(rendering.shading.isosurfaces.len(), 1);
    }

    /// What the viewer's "Save view" writes (protocol's format, every field
    /// given) reads back as the very scene, data, view and rendering alike.
    #[test]
    fn a_scene_written_from_a_frame_reads_back_as_that_scene() {
        for text in [
            include_str!("../../scenes/blobs-volume.toml"),
            include_str!("../../scenes/blobs-iso.toml"),
        ] {
            let scene = Scene::from_bytes(text.as_bytes()).unwrap();
            let file = SceneFile::of_frame(
                &scene.data_source(),
                Some(scene.world_box),
                &scene.view,
                &scene.rendering(),
            );
            assert!(!file.needs_data());
            let written = toml::to_string(&file).unwrap();
            let read = Scene::from_bytes(written.as_bytes()).unwrap();
            assert_eq!(read, scene, "{written}");
            assert_eq!(read.rendering(), scene.rendering());
        }
    }

    #[test]
    fn the_display_tolerance_is_half_a_step_unless_the_scene_says_otherwise() {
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

    /// A grid file of `f` in a fresh folder, and the folder.
    fn grid_file(name: &str) -> (std::path::PathBuf, std::path::PathBuf) {
        let folder =
            std::env::temp_dir().join(format!("sparsecast-scene-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&folder).unwrap();
        let grid = RegularGrid::sample(
            Basis::LinearBoundary,
            5,
            |x| 100.0 + 200.0 * x[0] * x[1] * x[2],
            |_, _| {},
        )
        .unwrap();
        let path = folder.join("data.sgrid");
        sparse_grid::file::save(&grid, &path).unwrap();
        (folder, path)
    }

    #[test]
    fn a_scene_needs_only_its_dataset_relative_to_the_scene_file() {
        let (folder, _) = grid_file("only-dataset");
        let scene = Scene::from_bytes_in(b"dataset = \"data.sgrid\"\n", Some(&folder)).unwrap();
        assert_eq!(
            scene.dataset.as_deref(),
            Some(folder.join("data.sgrid").as_path())
        );
        assert_eq!(scene.world_box, WorldBox::default());
        assert_eq!(scene.view.camera.target, [0.5; 3]);
        assert_eq!(scene.view.camera.up, [0.0, 0.0, 1.0]);
        let shading = &scene.shading;
        assert_eq!(shading.mode, protocol::rendering::Mode::Xray);
        let (low, high) = (shading.transfer[0].value, shading.transfer[3].value);
        assert!(
            (100.0..110.0).contains(&low) && (200.0..=300.0).contains(&high),
            "{low} {high}"
        );
        let iso = shading.isosurfaces[0].value;
        assert!(iso > low && iso < high, "{iso}");
        // The grid read to complete the scene is the one it renders.
        assert_eq!(
            scene.build_grid().unwrap().num_points(),
            sparse_grid::file::load(&folder.join("data.sgrid"))
                .unwrap()
                .num_points()
        );
        // Against the working directory, the same name is not found, and
        // the error names the file.
        let error = format!(
            "{:#}",
            Scene::from_bytes(b"dataset = \"data.sgrid\"\n").unwrap_err()
        );
        assert!(error.contains("data.sgrid"), "{error}");
        // An absolute path stays as it is.
        let absolute = format!("dataset = {:?}\n", folder.join("data.sgrid"));
        let elsewhere = std::env::temp_dir();
        assert!(Scene::from_bytes_in(absolute.as_bytes(), Some(&elsewhere)).is_ok());
        std::fs::remove_dir_all(&folder).unwrap();
    }

    #[test]
    fn what_a_scene_gives_is_kept_and_a_changed_source_is_read_again() {
        let (folder, _) = grid_file("kept");
        let text = "dataset = \"data.sgrid\"\n[view]\nwidth = 64\n[shading]\nmode = \"mip\"\nexposure = 2.5\n[world_box]\nmin = [0.0, 0.0, 0.0]\nmax = [2.0, 1.0, 1.0]\n";
        let scene = Scene::from_bytes_in(text.as_bytes(), Some(&folder)).unwrap();
        assert_eq!((scene.view.width, scene.view.height), (64, 256));
        assert_eq!(scene.shading.exposure, 2.5);
        assert_eq!(scene.view.camera.target, [1.0, 0.5, 0.5]);
        assert_eq!(scene.world_box.max, [2.0, 1.0, 1.0]);
        let mut changed = scene.clone();
        changed.dataset = None;
        changed.function = Some("blobs".into());
        changed.level = Some(3);
        assert_eq!(changed.build_grid().unwrap().level(), 3);
        std::fs::remove_dir_all(&folder).unwrap();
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
            (good.replace("level = 10", "levle = 10"), "levle"),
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
                good.replace("mode = \"xray\"", "mode = \"volume\"\ntransfer = []"),
                "shading.transfer is empty",
            ),
            (
                format!("{}transfer = []\n", &volume[..first_point]),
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
                format!(
                    "{}isosurfaces = []\n",
                    &iso[..iso.find("[[shading.isosurfaces]]").unwrap()]
                ),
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
            (good.replace("level = 10", ""), "function needs a level"),
            (
                good.replace("level = 10", "dataset = \"x.sgrid\"")
                    .replace("basis = \"linearBoundary\"", ""),
                "replaces function and level",
            ),
            (
                format!("{good}\n[world_box]\nmin = [0.0, 0.0, 0.0]\nmax = [1.0, -1.0, 1.0]\n"),
                "world_box",
            ),
            (
                good.replace("basis = \"linearBoundary\"", "basis = \"poly\""),
                "basis: unknown basis \"poly\"",
            ),
            (
                good.replace("function = \"marschner_lobb\"", "dataset = \"x.sgrid\"")
                    .replace("level = 10", "")
                    .replace("basis = \"linearBoundary\"", "basis = \"modlinear\""),
                "a grid file carries its basis",
            ),
        ];
        for (text, field) in cases.into_iter().chain(more_cases) {
            // Each case must change the file (a scene edited later would
            // otherwise turn a case into the good file).
            assert_ne!(text, good, "{field}: the case no longer edits the scene");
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

    /// The first frame's selection sees the scene's world box: an X-ray
    /// integral over a box 4 units a side has a chord of 4 sqrt 3, so the
    /// line tolerance's chord is that (not the unit cube's) and the
    /// directions' speeds are per grid unit (a quarter of the world's).
    #[test]
    fn the_first_selection_uses_the_scenes_world_box() {
        let text = "function = \"blobs\"\nlevel = 5\n[view]\nwidth = 32\nheight = 32\n\
                    [world_box]\nmin = [0.0, 0.0, 0.0]\nmax = [4.0, 4.0, 4.0]\n";
        let scene = Scene::from_bytes(text.as_bytes()).unwrap();
        let model = scene.build_model().unwrap();
        let line = model
            .sparse()
            .unwrap()
            .selection
            .line
            .expect("X-ray under a display tolerance");
        assert!((line.chord - 4.0 * 3f64.sqrt()).abs() < 1e-12, "{line:?}");
        let camera = crate::camera::CameraRays::new(&scene.view).unwrap();
        for (speed, world) in line.speed.iter().zip(camera.direction_bounds()) {
            // Rounded down to a quarter octave; 0 stays 0.
            assert!(
                *speed <= world / 4.0 && *speed >= world / 4.0 / 2f64.powf(0.25) * (1.0 - 1e-12)
            );
        }
    }
}
