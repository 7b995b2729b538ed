//! A dataset ready to render: the sparse grid and the subspaces the scene's
//! tolerance keeps for the exact walk ("model only what a scene needs").

use sparse_grid::{RayTables, RegularGrid};

pub struct Model {
    pub grid: RegularGrid,
    /// The subspaces exact rays walk: those whose surpluses can change the
    /// field by more than the tolerance, all together.
    pub tables: RayTables,
}

impl Model {
    /// Keeps every subspace that matters above `tolerance` (data units;
    /// 0 keeps every subspace with a nonzero surplus).
    pub fn new(grid: RegularGrid, tolerance: f64) -> Self {
        let tables = grid.ray_tables(tolerance);
        Self { grid, tables }
    }

    /// The whole grid, nothing left out.
    pub fn exact(grid: RegularGrid) -> Self {
        Self::new(grid, 0.0)
    }
}
