//! A grid of either storage, for the code that reads files, renders and
//! answers questions about any grid: regular grids in the compact layout,
//! adaptive ones as point sets.

use crate::{AdaptiveGrid, Basis, GridPoint, RaySegments, RayTables, RegularGrid, DIM};

#[derive(Clone, Debug)]
pub enum Grid {
    Regular(RegularGrid),
    Adaptive(AdaptiveGrid),
}

impl From<RegularGrid> for Grid {
    fn from(grid: RegularGrid) -> Self {
        Grid::Regular(grid)
    }
}

impl From<AdaptiveGrid> for Grid {
    fn from(grid: AdaptiveGrid) -> Self {
        Grid::Adaptive(grid)
    }
}

impl Grid {
    pub fn basis(&self) -> Basis {
        match self {
            Grid::Regular(g) => g.basis(),
            Grid::Adaptive(g) => g.basis(),
        }
    }

    pub fn num_points(&self) -> usize {
        match self {
            Grid::Regular(g) => g.num_points(),
            Grid::Adaptive(g) => g.num_points(),
        }
    }

    /// The regular grid's level, or the adaptive grid's finest level.
    pub fn level(&self) -> u32 {
        match self {
            Grid::Regular(g) => g.level(),
            Grid::Adaptive(g) => g.finest_level(),
        }
    }

    pub fn evaluate(&self, x: [f64; DIM]) -> f64 {
        match self {
            Grid::Regular(g) => g.evaluate(x),
            Grid::Adaptive(g) => g.evaluate(x),
        }
    }

    pub fn evaluate_with_gradient(&self, x: [f64; DIM]) -> (f64, [f64; DIM]) {
        match self {
            Grid::Regular(g) => g.evaluate_with_gradient(x),
            Grid::Adaptive(g) => g.evaluate_with_gradient(x),
        }
    }

    /// Values at many points, on `threads` threads, in the order given.
    pub fn evaluate_batch(&self, points: &[[f64; DIM]], threads: usize) -> Vec<f64> {
        match self {
            Grid::Regular(g) => g.evaluate_batch(points, threads),
            // One contiguous share of the points per thread (an adaptive
            // grid has no batched evaluation of its own).
            Grid::Adaptive(g) => {
                let share = points.len().div_ceil(threads.max(1)).max(1);
                std::thread::scope(|scope| {
                    let shares: Vec<_> = points
                        .chunks(share)
                        .map(|part| {
                            scope.spawn(move || part.iter().map(|&x| g.evaluate(x)).collect())
                        })
                        .collect();
                    shares
                        .into_iter()
                        .flat_map(|share| -> Vec<f64> {
                            share.join().expect("evaluation does not panic")
                        })
                        .collect()
                })
            }
        }
    }

    /// The values at the grid points (the coefficients dehierarchized).
    pub fn nodal_values(&self) -> Vec<f64> {
        match self {
            Grid::Regular(g) => {
                let mut nodal = g.clone();
                nodal.dehierarchize();
                nodal.coefficients().to_vec()
            }
            Grid::Adaptive(g) => {
                let mut nodal = g.clone();
                nodal.dehierarchize();
                nodal.coefficients().to_vec()
            }
        }
    }

    /// Every point with its coefficient, in storage order.
    pub fn points(&self) -> Vec<(GridPoint, f64)> {
        match self {
            Grid::Regular(g) => (0..g.num_points())
                .map(|p| (g.point_at(p), g.coefficients()[p]))
                .collect(),
            Grid::Adaptive(g) => g
                .points()
                .iter()
                .copied()
                .zip(g.coefficients().iter().copied())
                .collect(),
        }
    }

    /// The subspaces a walk visits (of a regular grid, all of its level).
    pub fn num_subspaces(&self) -> usize {
        match self {
            Grid::Regular(g) => g.subspaces().len(),
            Grid::Adaptive(g) => g.num_subspaces(),
        }
    }

    /// A bound on `|f|` anywhere: a scale for tolerances.
    pub fn magnitude_bound(&self) -> f64 {
        match self {
            Grid::Regular(g) => g.magnitude_bound(),
            Grid::Adaptive(g) => g.magnitude_bound(),
        }
    }

    /// [`RegularGrid::ray_tables`] or [`AdaptiveGrid::ray_tables`].
    pub fn ray_tables(&self, tolerance: f64) -> RayTables {
        match self {
            Grid::Regular(g) => g.ray_tables(tolerance),
            Grid::Adaptive(g) => g.ray_tables(tolerance),
        }
    }

    /// The exact segments along a ray, through the subspaces `tables`
    /// (made by [`Grid::ray_tables`] of this grid) keeps.
    pub fn ray_segments_with<'g>(
        &'g self,
        tables: &'g RayTables,
        origin: [f64; DIM],
        direction: [f64; DIM],
        enter: f64,
        leave: f64,
    ) -> RaySegments<'g> {
        match self {
            Grid::Regular(g) => g.ray_segments_with(tables, origin, direction, enter, leave),
            Grid::Adaptive(g) => g.ray_segments_with(tables, origin, direction, enter, leave),
        }
    }
}
