//! A grid of either storage, for the code that reads files and answers
//! questions about any grid (the `sgrid` tool): regular grids in the
//! compact layout, adaptive ones as point sets.

use crate::{AdaptiveGrid, Basis, GridPoint, RegularGrid, DIM};

#[derive(Clone, Debug)]
pub enum Grid {
    Regular(RegularGrid),
    Adaptive(AdaptiveGrid),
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
            Grid::Adaptive(g) => points.iter().map(|&x| g.evaluate(x)).collect(),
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
}
