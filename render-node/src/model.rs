//! A dataset ready to render: the sparse grid and the subspaces the
//! rendering's tolerances keep for the exact walk, brick by brick ("model
//! only what a scene needs", per region).

mod reduction;
mod tolerance;

use crate::camera::{Ray, WorldBox};
use sparse_grid::nd::NdGrid;
use sparse_grid::{Grid, LocalTables, LocalWalk, RaySegments, RayTables, Segment, Tolerance};
use std::sync::Arc;

pub use reduction::reduce;

use tolerance::selection;

pub struct Model {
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
    /// A bound on `|f|` anywhere ([`Grid::magnitude_bound`]): the
    /// scale of tolerances relative to the data.
    pub magnitude: f64,
    /// Where the grid's unit cube is in the world.
    pub world: WorldBox,
    /// Of data with more than three axes: the d-dimensional grid, and the
    /// reduction whose 3D grid `grid` is.
    pub many: Option<(Arc<NdGrid>, protocol::Reduction)>,
}

impl Model {
    /// What a viewer is told about this dataset.
    pub fn facts(&self, description: String) -> protocol::DatasetFacts {
        let value_range = nodal_range(&self.grid);
        protocol::DatasetFacts {
            description,
            basis: self.grid.basis().to_string(),
            storage: match self.grid {
                Grid::Regular(_) => "regular",
                Grid::Adaptive(_) => "adaptive",
            }
            .into(),
            level: self.grid.level(),
            points: self.grid.num_points() as u64,
            value_range,
            histogram: histogram(&lattice_values(&self.grid), value_range),
            // Known to the scene, not the grid (see `rank::run`).
            world_box: None,
            source: None,
            dimensions: self.many.as_ref().map_or(3, |(many, _)| many.dim() as u32),
        }
    }

    /// Keeps, from now on, the subspaces `selection` needs: per brick with
    /// local tables, else over the whole cube (where a line-integral
    /// tolerance becomes the pointwise one that implies it).
    pub fn select(&mut self, selection: Tolerance) {
        if selection == self.selection {
            return;
        }
        self.selection = selection;
        match &mut self.local {
            Some(local) => {
                let started = std::time::Instant::now();
                local.select_within(selection);
                self.local_select_seconds = started.elapsed().as_secs_f64();
            }
            None => self.tables = self.grid.ray_tables(selection.everywhere()),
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
        if let Some((many, current)) = &self.many {
            let wanted = reduction::or_default(rendering.reduction.as_ref(), many.dim());
            if wanted != *current {
                let grid = reduce(many, Some(&wanted))?;
                *self = Self {
                    world: self.world,
                    ..Self::reduced(many.clone(), grid, Some(wanted), self.selection)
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
            grid,
            tables,
            local: None,
            selection,
            local_build_seconds: 0.0,
            local_select_seconds: 0.0,
            magnitude,
            world: WorldBox::default(),
            many: Some((many, reduction)),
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
            grid,
            tables,
            local: Some(local),
            selection: Tolerance::pointwise(tolerance),
            local_build_seconds,
            local_select_seconds: 0.0,
            magnitude,
            world: WorldBox::default(),
            many: None,
        }
    }

    /// From now on walks over the whole cube's tables, as before local
    /// tables (to compare against them).
    pub fn use_global_walk(&mut self) {
        if self.local.take().is_some() {
            self.tables = self.grid.ray_tables(self.selection.everywhere());
        }
    }

    /// Bound on how far the walk is off the full interpolant, anywhere.
    pub fn error_bound(&self) -> f64 {
        match &self.local {
            Some(local) => local.error_bound(),
            None => self.tables.error_bound(),
        }
    }

    /// What the walk keeps, in words: for reports.
    pub fn describe_walk(&self) -> String {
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

    /// The whole grid, nothing left out.
    pub fn exact(grid: impl Into<Grid>) -> Self {
        Self::new(grid, 0.0)
    }

    /// The exact segments of `ray` (in grid coordinates) over
    /// `[enter, leave]`, through the kept subspaces.
    pub fn walk(&self, ray: &Ray, enter: f64, leave: f64) -> Walk<'_> {
        let (o, d) = (ray.origin.to_array(), ray.direction.to_array());
        let Some(local) = &self.local else {
            return Walk::Global(
                self.grid
                    .ray_segments_with(&self.tables, o, d, enter, leave),
            );
        };
        match self.grid.uniform_walk(local, o, d, enter, leave) {
            Some(uniform) => Walk::Global(uniform),
            None => Walk::Local(self.grid.local_walk(local, o, d, enter, leave)),
        }
    }

    /// As [`Model::walk`], skipping the bricks whose value range
    /// `invisible` rules out (with local tables; see
    /// [`LocalWalk::skipping`]).
    pub fn walk_skipping<'g>(
        &'g self,
        ray: &Ray,
        enter: f64,
        leave: f64,
        invisible: &'g dyn Fn(f64, f64) -> bool,
    ) -> Walk<'g> {
        let (o, d) = (ray.origin.to_array(), ray.direction.to_array());
        match &self.local {
            Some(local) => {
                // Computed by the frame's first ray (the others wait), and
                // never for the modes that skip nothing.
                local.ensure_ranges(&self.grid);
                Walk::Local(
                    self.grid
                        .local_walk(local, o, d, enter, leave)
                        .skipping(invisible),
                )
            }
            None => self.walk(ray, enter, leave),
        }
    }
}

/// A ray's segments by either walk.
// One lives on the stack per ray; boxing the larger would allocate per ray.
#[allow(clippy::large_enum_variant)]
pub enum Walk<'g> {
    Local(LocalWalk<'g>),
    Global(RaySegments<'g>),
}

impl Walk<'_> {
    /// Subspace terms computed so far: the walk's deterministic cost.
    pub fn work(&self) -> u64 {
        match self {
            Walk::Local(w) => w.work(),
            Walk::Global(w) => w.work(),
        }
    }
}

impl Iterator for Walk<'_> {
    type Item = Segment;

    fn next(&mut self) -> Option<Segment> {
        match self {
            Walk::Local(w) => w.next(),
            Walk::Global(w) => w.next(),
        }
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
pub fn lattice_values(grid: &Grid) -> Vec<f64> {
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
    grid.evaluate_batch(&points, crate::render::default_threads())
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

/// What a scene's defaults are derived from ([`crate::scene::defaults`]).
pub fn data_facts(grid: &Grid, world: WorldBox) -> crate::scene::defaults::DataFacts {
    crate::scene::defaults::DataFacts::new(world, nodal_range(grid), lattice_values(grid))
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
        let values = super::lattice_values(&model.grid);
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
