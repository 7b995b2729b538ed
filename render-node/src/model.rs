//! A dataset ready to render: a sparse grid and the subspaces the
//! rendering's tolerances keep for the exact walk, brick by brick ("model
//! only what a scene needs", per region); or a uniform volume's voxels,
//! walked exactly cell by cell with empty-space skipping over their bricks
//! (`sparse_grid::volume::VoxelField`), with nothing to select.

mod reduction;
mod tolerance;

use crate::camera::{Ray, WorldBox};
use sparse_grid::nd::NdGrid;
use sparse_grid::volume::{VoxelField, VoxelWalk};
use sparse_grid::{Grid, LocalTables, LocalWalk, RaySegments, RayTables, Segment, Tolerance};
use std::sync::Arc;

pub use reduction::reduce;

use tolerance::selection;

/// A dataset ready to render: a sparse grid with what its walk keeps, or
/// a volume's voxels rendered as they are.
pub struct Model {
    pub field: Field,
    /// A bound on `|f|` anywhere ([`Grid::magnitude_bound`], or the
    /// voxels' largest magnitude): the scale of tolerances relative to the
    /// data.
    pub magnitude: f64,
    /// Where the data's unit cube is in the world.
    pub world: WorldBox,
}

/// What a [`Model`] renders.
// One per model, never moved in a hot path: boxing buys nothing.
#[allow(clippy::large_enum_variant)]
pub enum Field {
    Sparse(SparseModel),
    /// A volume's voxels and their bricks' ranges: exact, nothing to
    /// select, no conversion.
    Voxels(Arc<VoxelField>),
}

/// The 3D data a scene loads: a sparse grid, or a volume's voxels.
// One per scene, never moved in a hot path: boxing buys nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Clone)]
pub enum Dataset {
    Grid(Grid),
    Voxels(Arc<VoxelField>),
}

/// A sparse grid and the subspaces the rendering's tolerances keep.
pub struct SparseModel {
    /// A regular or an adaptive grid, in any basis.
    pub grid: Grid,
    /// The subspaces the global walk keeps: those whose surpluses can
    /// change the field by more than the tolerance anywhere, all together.
    pub tables: RayTables,
    /// The local tables the exact walk uses (`None`: the global walk over
    /// `tables`, kept to compare against).
    pub local: Option<LocalTables>,
    /// What the current walk may leave out: a tolerance in data units, and
    /// for X-ray frames one of their line integrals.
    pub selection: Tolerance,
    /// Seconds it took to build the local tables, and to make their last
    /// selection (per brick, for the tolerance of a frame: a camera change
    /// pays it before the first ray of an X-ray frame; tolerance 0 is made
    /// by the first ray instead).
    pub local_build_seconds: f64,
    pub local_select_seconds: f64,
    /// Of data with more than three axes: the d-dimensional grid, and the
    /// reduction whose 3D grid `grid` is.
    pub many: Option<(Arc<NdGrid>, protocol::Reduction)>,
}

impl Model {
    /// The sparse grid, unless the model renders voxels.
    pub fn grid(&self) -> Option<&Grid> {
        match &self.field {
            Field::Sparse(sparse) => Some(&sparse.grid),
            Field::Voxels(_) => None,
        }
    }

    /// The sparse-grid part, unless the model renders voxels.
    pub fn sparse(&self) -> Option<&SparseModel> {
        match &self.field {
            Field::Sparse(sparse) => Some(sparse),
            Field::Voxels(_) => None,
        }
    }

    /// The data, as a scene loads them.
    pub fn dataset(&self) -> Dataset {
        match &self.field {
            Field::Sparse(sparse) => Dataset::Grid(sparse.grid.clone()),
            Field::Voxels(voxels) => Dataset::Voxels(voxels.clone()),
        }
    }

    /// The interpolant at `x` in the unit cube.
    pub fn evaluate(&self, x: [f64; 3]) -> f64 {
        match &self.field {
            Field::Sparse(sparse) => sparse.grid.evaluate(x),
            Field::Voxels(voxels) => voxels.evaluate(x),
        }
    }

    /// The interpolant and its gradient (unit-cube coordinates) at `x`.
    pub fn evaluate_with_gradient(&self, x: [f64; 3]) -> (f64, [f64; 3]) {
        match &self.field {
            Field::Sparse(sparse) => sparse.grid.evaluate_with_gradient(x),
            Field::Voxels(voxels) => voxels.evaluate_with_gradient(x),
        }
    }

    /// The deterministic cost of one pointwise evaluation: a basis
    /// function per subspace, or one cell of voxels.
    pub fn evaluation_cost(&self) -> u64 {
        match &self.field {
            Field::Sparse(sparse) => sparse.grid.num_subspaces() as u64,
            Field::Voxels(_) => 1,
        }
    }

    /// What a viewer is told about this dataset.
    pub fn facts(&self, description: String) -> protocol::DatasetFacts {
        let value_range = value_range(&self.dataset());
        let (basis, storage, level, points) = match &self.field {
            Field::Sparse(sparse) => (
                sparse.grid.basis().to_string(),
                match sparse.grid {
                    Grid::Regular(_) => "regular",
                    Grid::Adaptive(_) => "adaptive",
                },
                sparse.grid.level(),
                sparse.grid.num_points() as u64,
            ),
            Field::Voxels(voxels) => (
                "trilinear".to_string(),
                "voxels",
                0,
                voxels.volume().voxels() as u64,
            ),
        };
        protocol::DatasetFacts {
            description,
            basis,
            storage: storage.into(),
            level,
            points,
            value_range,
            histogram: histogram(&lattice_values(&self.dataset()), value_range),
            // Known to the scene, not the grid (see `rank::run`).
            world_box: None,
            source: None,
            fitted: None,
            axes: anatomical_axes(&self.dataset()).map(String::from),
            dimensions: self
                .sparse()
                .and_then(|s| s.many.as_ref())
                .map_or(3, |(many, _)| many.dim() as u32),
            grid_points: self
                .sparse()
                .and_then(|s| s.many.as_ref())
                .map(|(many, _)| many.num_points() as u64),
        }
    }

    /// Keeps, from now on, the subspaces `selection` needs: per brick with
    /// local tables, else over the whole cube (where a line-integral
    /// tolerance becomes the pointwise one that implies it). Voxels keep
    /// everything: they are exact, with nothing to leave out.
    pub fn select(&mut self, selection: Tolerance) {
        let Field::Sparse(sparse) = &mut self.field else {
            return;
        };
        if selection == sparse.selection {
            return;
        }
        sparse.selection = selection;
        match &mut sparse.local {
            Some(local) => {
                let started = std::time::Instant::now();
                local.select_within(selection);
                sparse.local_select_seconds = started.elapsed().as_secs_f64();
            }
            None => sparse.tables = sparse.grid.ray_tables(selection.everywhere()),
        }
    }

    /// Selects what the exact walk keeps for `rendering` seen through
    /// `view`: the stricter of its tolerance in data units and what its
    /// display tolerance allows ([`selection`]; for X-ray, a bound on the
    /// frame's line integrals, which depends on the rays' directions).
    /// Cheap when that did not change.
    /// Of higher-dimensional data, a new reduction is reduced first (and
    /// the tables built for its 3D grid).
    pub fn prepare(
        &mut self,
        rendering: &protocol::Rendering,
        view: &protocol::View,
    ) -> anyhow::Result<()> {
        if let Field::Sparse(SparseModel {
            many: Some((many, current)),
            selection,
            ..
        }) = &self.field
        {
            let wanted = reduction::or_default(rendering.reduction.as_ref(), many.dim());
            if wanted != *current {
                let grid = reduce(many, Some(&wanted))?;
                *self = Self {
                    world: self.world,
                    ..Self::reduced(many.clone(), grid, Some(wanted), *selection)
                };
            }
        }
        let camera = crate::camera::CameraRays::new(view).map_err(anyhow::Error::msg)?;
        self.select(selection(rendering, &self.world, &camera));
        Ok(())
    }

    /// A model of `grid`, the 3D grid of `many` under `reduction`. It
    /// walks the global tables: a slider moved through the data must show
    /// its first new pixels at once, and local tables take about a second
    /// to build for a level-8 grid (they pay on a frame only where detail
    /// is local, which a reduction changes anyway).
    pub fn reduced(
        many: Arc<NdGrid>,
        grid: Grid,
        reduction: Option<protocol::Reduction>,
        selection: Tolerance,
    ) -> Self {
        let reduction = reduction::or_default(reduction.as_ref(), many.dim());
        let tables = grid.ray_tables(selection.everywhere());
        let magnitude = grid.magnitude_bound();
        Self {
            field: Field::Sparse(SparseModel {
                grid,
                tables,
                local: None,
                selection,
                local_build_seconds: 0.0,
                local_select_seconds: 0.0,
                many: Some((many, reduction)),
            }),
            magnitude,
            world: WorldBox::default(),
        }
    }

    /// Keeps every subspace that matters above `tolerance` (data units;
    /// 0 keeps every subspace with a nonzero surplus), with local tables.
    pub fn new(grid: impl Into<Grid>, tolerance: f64) -> Self {
        let grid = grid.into();
        let started = std::time::Instant::now();
        let mut local = grid.local_tables();
        let local_build_seconds = started.elapsed().as_secs_f64();
        local.select(tolerance);
        let tables = grid.ray_tables(tolerance);
        let magnitude = grid.magnitude_bound();
        Self {
            field: Field::Sparse(SparseModel {
                grid,
                tables,
                local: Some(local),
                selection: Tolerance::pointwise(tolerance),
                local_build_seconds,
                local_select_seconds: 0.0,
                many: None,
            }),
            magnitude,
            world: WorldBox::default(),
        }
    }

    /// A model of a volume's voxels, rendered exactly as they are.
    pub fn voxels(voxels: Arc<VoxelField>) -> Self {
        let [low, high] = voxels.value_range();
        Self {
            field: Field::Voxels(voxels),
            magnitude: low.abs().max(high.abs()),
            world: WorldBox::default(),
        }
    }

    /// A model of `dataset`: a sparse grid within `tolerance` ([`Model::new`]),
    /// or voxels, exact whatever the tolerance.
    pub fn of(dataset: Dataset, tolerance: f64) -> Self {
        match dataset {
            Dataset::Grid(grid) => Self::new(grid, tolerance),
            Dataset::Voxels(voxels) => Self::voxels(voxels),
        }
    }

    /// From now on walks over the whole cube's tables, as before local
    /// tables (to compare against them). Voxels have one walk.
    pub fn use_global_walk(&mut self) {
        if let Field::Sparse(sparse) = &mut self.field {
            if sparse.local.take().is_some() {
                sparse.tables = sparse.grid.ray_tables(sparse.selection.everywhere());
            }
        }
    }

    /// Gives nodal bricks `bytes` of memory at most from now on (sparse
    /// grids with local tables; voxels have nothing to spend it on).
    pub fn set_nodal_budget(&mut self, bytes: usize) {
        if let Field::Sparse(SparseModel {
            local: Some(local), ..
        }) = &mut self.field
        {
            local.set_nodal_budget(bytes);
        }
    }

    /// Bound on how far the walk is off the full interpolant, anywhere (0
    /// for voxels: their walk is exact).
    pub fn error_bound(&self) -> f64 {
        match &self.field {
            Field::Sparse(sparse) => match &sparse.local {
                Some(local) => local.error_bound(),
                None => sparse.tables.error_bound(),
            },
            Field::Voxels(_) => 0.0,
        }
    }

    /// What the walk keeps, in words: for reports.
    pub fn describe_walk(&self) -> String {
        match &self.field {
            Field::Sparse(sparse) => sparse.describe_walk(),
            Field::Voxels(voxels) => {
                let volume = voxels.volume();
                let [bx, by, bz] = voxels.brick_counts();
                format!(
                    "voxel walk: {:?} {} voxels, exact cubic per cell, {bx}x{by}x{bz} bricks of {}^3 cells ({:.3} B/voxel in all, voxels included), error bound 0 (a tolerance or display tolerance has nothing to drop)",
                    volume.dims,
                    volume.sample_type(),
                    sparse_grid::volume::BRICK_CELLS,
                    voxels.bytes() as f64 / volume.voxels() as f64,
                )
            }
        }
    }

    /// The whole grid, nothing left out.
    pub fn exact(grid: impl Into<Grid>) -> Self {
        Self::new(grid, 0.0)
    }

    /// The exact segments of `ray` (in grid coordinates) over
    /// `[enter, leave]`, through the kept subspaces (of voxels: every
    /// cell, a constant brick as one segment, which is exact).
    pub fn walk(&self, ray: &Ray, enter: f64, leave: f64) -> Walk<'_> {
        let (o, d) = (ray.origin.to_array(), ray.direction.to_array());
        let sparse = match &self.field {
            Field::Sparse(sparse) => sparse,
            Field::Voxels(voxels) => {
                return Walk::Voxels(voxels.walk_skipping(o, d, enter, leave, &nothing))
            }
        };
        let Some(local) = &sparse.local else {
            return Walk::Global(
                sparse
                    .grid
                    .ray_segments_with(&sparse.tables, o, d, enter, leave),
            );
        };
        match sparse.grid.uniform_walk(local, o, d, enter, leave) {
            Some(uniform) => Walk::Global(uniform),
            None => Walk::Local(sparse.grid.local_walk(local, o, d, enter, leave)),
        }
    }

    /// As [`Model::walk`], skipping the bricks whose value range
    /// `invisible` rules out (with local tables, see
    /// [`LocalWalk::skipping`]; of voxels, see
    /// [`VoxelField::walk_skipping`]).
    pub fn walk_skipping<'g>(
        &'g self,
        ray: &Ray,
        enter: f64,
        leave: f64,
        invisible: &'g dyn Fn(f64, f64) -> bool,
    ) -> Walk<'g> {
        let (o, d) = (ray.origin.to_array(), ray.direction.to_array());
        match &self.field {
            Field::Sparse(SparseModel {
                grid,
                local: Some(local),
                ..
            }) => {
                // Computed by the frame's first ray (the others wait), and
                // never for the modes that skip nothing.
                local.ensure_ranges(grid);
                Walk::Local(
                    grid.local_walk(local, o, d, enter, leave)
                        .skipping(invisible),
                )
            }
            Field::Voxels(voxels) => {
                Walk::Voxels(voxels.walk_skipping(o, d, enter, leave, invisible))
            }
            Field::Sparse(_) => self.walk(ray, enter, leave),
        }
    }

    /// As [`Model::walk_skipping`] where the bricks' ranges come at no
    /// cost (voxels), else as [`Model::walk`]: for the modes whose own
    /// results can rule bricks out (MIP, by the maximum so far), where
    /// building a sparse grid's ranges would not pay.
    pub fn walk_skipping_if_free<'g>(
        &'g self,
        ray: &Ray,
        enter: f64,
        leave: f64,
        invisible: &'g dyn Fn(f64, f64) -> bool,
    ) -> Walk<'g> {
        match &self.field {
            Field::Voxels(_) => self.walk_skipping(ray, enter, leave, invisible),
            Field::Sparse(_) => self.walk(ray, enter, leave),
        }
    }
}

/// Skips nothing (but constant bricks, which are exactly one segment).
fn nothing(_: f64, _: f64) -> bool {
    false
}

impl SparseModel {
    fn describe_walk(&self) -> String {
        match &self.local {
            Some(local) => format!(
                "local walk: {} bricks ({:.2} B/point of bounds, {:.2} of kept sets at this tolerance{}, built in {:.2} s, selected in {:.3} s), {:.0} subspaces walked per brick ({:.0} present: a brick on the global selection walks some that are not), {} distinct sets, {}, error bound {:.1e}{}",
                local.bricks(),
                local.bound_bytes() as f64 / self.grid.num_points() as f64,
                local.kept_bytes() as f64 / self.grid.num_points() as f64,
                match local.dense_bytes() {
                    0 => String::new(),
                    bytes => format!(
                        " and {:.1} B/point of dense surplus copies",
                        bytes as f64 / self.grid.num_points() as f64
                    ),
                },
                self.local_build_seconds,
                self.local_select_seconds,
                local.mean_kept(),
                local.mean_present(),
                local.distinct_sets(),
                match local.nodal_report() {
                    Some((0, _, _)) | None => "no nodal bricks".to_string(),
                    Some((nodal, bytes, seconds)) => format!(
                        "{nodal} nodal bricks ({:.1} B/point, built in {seconds:.2} s)",
                        bytes as f64 / self.grid.num_points() as f64
                    ),
                },
                local.error_bound(),
                match local.line_error_bound() {
                    Some(bound) => format!(" pointwise, {bound:.1e} of a line integral"),
                    None => String::new(),
                }
            ),
            None => format!(
                "global walk: {} subspaces kept (error bound {:.1e})",
                self.tables.kept_subspaces(),
                self.tables.error_bound()
            ),
        }
    }
}

/// A ray's segments by any walk.
// One lives on the stack per ray; boxing the larger would allocate per ray.
#[allow(clippy::large_enum_variant)]
pub enum Walk<'g> {
    Local(LocalWalk<'g>),
    Global(RaySegments<'g>),
    Voxels(VoxelWalk<'g>),
}

impl Walk<'_> {
    /// Subspace terms computed so far (of voxels: cells walked and bricks
    /// skipped): the walk's deterministic cost.
    pub fn work(&self) -> u64 {
        match self {
            Walk::Local(w) => w.work(),
            Walk::Global(w) => w.work(),
            Walk::Voxels(w) => w.cells(),
        }
    }

    /// Calls `f` with every remaining segment, in order, choosing the walk
    /// once per ray instead of once per segment (for the modes that read
    /// every segment).
    #[inline]
    pub fn for_each_segment(&mut self, f: impl FnMut(Segment)) {
        match self {
            Walk::Local(w) => w.by_ref().for_each(f),
            Walk::Global(w) => w.by_ref().for_each(f),
            Walk::Voxels(w) => w.for_each_segment(f),
        }
    }
}

impl Iterator for Walk<'_> {
    type Item = Segment;

    #[inline]
    fn next(&mut self) -> Option<Segment> {
        match self {
            Walk::Local(w) => w.next(),
            Walk::Global(w) => w.next(),
            Walk::Voxels(w) => w.next(),
        }
    }
}

/// Smallest and largest value of the data: at the grid points (0 where
/// not finite), or of the voxels.
fn value_range(dataset: &Dataset) -> [f64; 2] {
    match dataset {
        Dataset::Grid(grid) => nodal_range(grid),
        Dataset::Voxels(voxels) => voxels.value_range(),
    }
}

/// Smallest and largest value at the grid points (0 where not finite).
fn nodal_range(grid: &Grid) -> [f64; 2] {
    let values = grid.nodal_values();
    let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
    let low = values.iter().cloned().fold(f64::INFINITY, f64::min);
    let high = values.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    [finite(low), finite(high)]
}

/// The interpolant at the cell centres of a uniform lattice
/// ([`protocol::HISTOGRAM_SAMPLES`]; never on a grid plane, where
/// sparse-grid points crowd).
pub fn lattice_values(dataset: &Dataset) -> Vec<f64> {
    let side = protocol::HISTOGRAM_SIDE;
    let centre = |k: usize| (k as f64 + 0.5) / side as f64;
    let points: Vec<[f64; 3]> = (0..side * side * side)
        .map(|k| {
            [
                centre(k % side),
                centre(k / side % side),
                centre(k / side / side),
            ]
        })
        .collect();
    match dataset {
        Dataset::Grid(grid) => grid.evaluate_batch(&points, crate::render::default_threads()),
        Dataset::Voxels(voxels) => points.iter().map(|&x| voxels.evaluate(x)).collect(),
    }
}

/// Counts of `values` in [`protocol::HISTOGRAM_BINS`] equal bins over
/// `range`; values beyond it (or all of them, for an empty range) count in
/// the nearest end bin.
pub fn histogram(values: &[f64], range: [f64; 2]) -> Vec<u64> {
    let bins = protocol::HISTOGRAM_BINS;
    let mut counts = vec![0; bins];
    let width = range[1] - range[0];
    for &value in values {
        let bin = if width > 0.0 {
            ((value - range[0]) / width * bins as f64).floor()
        } else {
            0.0
        };
        // NaN and values below the range go to bin 0.
        counts[(bin.max(0.0) as usize).min(bins - 1)] += 1;
    }
    counts
}

/// Where a volume's world axes point, if it was placed in an anatomical
/// space (a NIfTI file, an NRRD with `space`): `"RAS"`.
pub fn anatomical_axes(dataset: &Dataset) -> Option<&'static str> {
    let Dataset::Voxels(field) = dataset else {
        return None;
    };
    let axes = field.volume().orientation.as_ref()?.axes;
    protocol::relay_checks::is_anatomical(axes).then_some(axes)
}

/// What a scene's defaults are derived from ([`crate::scene::defaults`]).
pub fn data_facts(dataset: &Dataset, world: WorldBox) -> crate::scene::defaults::DataFacts {
    crate::scene::defaults::DataFacts::new(world, value_range(dataset), lattice_values(dataset))
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_histogram_counts_every_lattice_sample_once() {
        let scene = crate::scene::Scene::default();
        let model = scene.build_model().unwrap();
        let facts = model.facts(String::new());
        assert_eq!(facts.histogram.len(), protocol::HISTOGRAM_BINS);
        let total: u64 = facts.histogram.iter().sum();
        assert_eq!(total as usize, protocol::HISTOGRAM_SAMPLES);
        // The blobs are mostly empty space: the lowest bin holds the most.
        let most = facts.histogram.iter().max().unwrap();
        assert_eq!(facts.histogram[0], *most);
        let values = super::lattice_values(&model.dataset());
        // An empty range puts everything in bin 0; values far outside a
        // range go to the end bins.
        assert_eq!(
            super::histogram(&values, [0.0, 0.0])[0] as usize,
            protocol::HISTOGRAM_SAMPLES
        );
        let below = super::histogram(&values, [10.0, 11.0]);
        assert_eq!(below[0] as usize, protocol::HISTOGRAM_SAMPLES);
        let above = super::histogram(&values, [-11.0, -10.0]);
        assert_eq!(
            above[protocol::HISTOGRAM_BINS - 1] as usize,
            protocol::HISTOGRAM_SAMPLES
        );
    }
}
