//! A dataset ready to render: the sparse grid and the subspaces the scene's
//! tolerance keeps for the exact walk ("model only what a scene needs").

use crate::camera::{Ray, WorldBox};
use sparse_grid::{Grid, RaySegments, RayTables};

pub struct Model {
    /// A regular or an adaptive grid, in any basis.
    pub grid: Grid,
    /// The subspaces exact rays walk: those whose surpluses can change the
    /// field by more than the tolerance, all together.
    pub tables: RayTables,
    /// A bound on `|f|` anywhere ([`Grid::magnitude_bound`]): the
    /// scale of tolerances relative to the data.
    pub magnitude: f64,
    /// Where the grid's unit cube is in the world.
    pub world: WorldBox,
}

impl Model {
    /// What a viewer is told about this dataset.
    pub fn facts(&self, description: String) -> protocol::DatasetFacts {
        let values = self.grid.nodal_values();
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        let low = values.iter().cloned().fold(f64::INFINITY, f64::min);
        let high = values.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let value_range = [finite(low), finite(high)];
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
            histogram: self.histogram(value_range),
        }
    }

    /// Counts of the interpolant's values at the cell centres of a uniform
    /// lattice ([`protocol::HISTOGRAM_SAMPLES`]), in
    /// [`protocol::HISTOGRAM_BINS`] equal bins over `range`; values beyond
    /// it (or all of them, for an empty range) count in the nearest end bin.
    pub fn histogram(&self, range: [f64; 2]) -> Vec<u64> {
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
        let bins = protocol::HISTOGRAM_BINS;
        let mut counts = vec![0; bins];
        let width = range[1] - range[0];
        for value in self
            .grid
            .evaluate_batch(&points, crate::render::default_threads())
        {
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

    /// Keeps, from now on, the subspaces that matter above `tolerance`.
    pub fn set_tolerance(&mut self, tolerance: f64) {
        self.tables = self.grid.ray_tables(tolerance);
    }

    /// Keeps every subspace that matters above `tolerance` (data units;
    /// 0 keeps every subspace with a nonzero surplus).
    pub fn new(grid: impl Into<Grid>, tolerance: f64) -> Self {
        let grid = grid.into();
        let tables = grid.ray_tables(tolerance);
        let magnitude = grid.magnitude_bound();
        Self {
            grid,
            tables,
            magnitude,
            world: WorldBox::default(),
        }
    }

    /// The whole grid, nothing left out.
    pub fn exact(grid: impl Into<Grid>) -> Self {
        Self::new(grid, 0.0)
    }

    /// The exact segments of `ray` (in grid coordinates) over
    /// `[enter, leave]`, through the kept subspaces.
    pub fn walk(&self, ray: &Ray, enter: f64, leave: f64) -> RaySegments<'_> {
        self.grid.ray_segments_with(
            &self.tables,
            ray.origin.to_array(),
            ray.direction.to_array(),
            enter,
            leave,
        )
    }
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
        // An empty range puts everything in bin 0; values far outside a
        // range go to the end bins.
        assert_eq!(
            model.histogram([0.0, 0.0])[0] as usize,
            protocol::HISTOGRAM_SAMPLES
        );
        let below = model.histogram([10.0, 11.0]);
        assert_eq!(below[0] as usize, protocol::HISTOGRAM_SAMPLES);
        let above = model.histogram([-11.0, -10.0]);
        assert_eq!(
            above[protocol::HISTOGRAM_BINS - 1] as usize,
            protocol::HISTOGRAM_SAMPLES
        );
    }
}
