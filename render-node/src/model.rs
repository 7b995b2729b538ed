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
            value_range: [finite(low), finite(high)],
        }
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
