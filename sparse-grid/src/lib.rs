//! Sparse grids in three dimensions: the piecewise-linear bases of SG++
//! ([`Basis`]: `linear`, `linearBoundary`, `modlinear`), regular grids in a
//! compact hash-free layout ([`RegularGrid`]), spatially adaptive grids
//! ([`AdaptiveGrid`]: refinement to a tolerance, coarsening),
//! hierarchization, pointwise evaluation with gradients, and the exact
//! restriction of an interpolant to a line ([`ray`]: piecewise cubic
//! segments).
//!
//! This crate owns the numerics of sparse-grid interpolants, their native
//! file format ([`file`]), SG++'s text formats ([`sgpp`]) and uniform
//! volumes to resample ([`volume`]), and nothing else:
//! it knows nothing of cameras, pixels, shading, MPI or the network. The
//! renderer (`render-node`) builds on it.
//!
//! Conventions follow the paper and SG++: a point is a level vector `l` and
//! an index vector `i` with `x_j = i_j 2^-l_j` (odd `i_j` below `2^l_j` for
//! `l_j >= 1`; with boundary points, level 0 holds `x = 0` and `x = 1`).
//! The regular grid of level `n` holds every subspace with `|l|_1 <= n + 2`,
//! level 0 counted as 1 (SG++'s `regular(n)`). A *slot* ([`basis`] module
//! docs) is a level, except that level 0 has two: so every basis keeps "one
//! basis function per subspace at a point", which evaluation and ray walks
//! rely on.
//!
//! Tolerances: all arithmetic is f64; hierarchization and evaluation are exact
//! up to rounding (relative error a small multiple of machine epsilon times the
//! number of subspaces), which the tests check at 1e-12 of the value range
//! against SG++ for every basis, regular and adaptive. Ray segments agree
//! with pointwise evaluation to 1e-10 of the data's value range up to level
//! 14 (tested, every basis and adaptive grids).

pub mod adaptive;
pub mod analytic;
mod basis;
mod error;
pub mod file;
mod grid;
pub mod input;
pub mod nd;
pub mod ray;
mod regular;
pub mod sgpp;
pub mod tasmanian;
pub mod volume;

pub use adaptive::{AdaptiveError, AdaptiveGrid};
pub use basis::Basis;
pub use error::GridError;
pub use grid::Grid;
pub use ray::{
    Crossing, LevelCrossings, LineTolerance, LocalOptions, LocalTables, LocalWalk, RaySegments,
    RayTables, Segment, Tolerance,
};
pub use regular::{GridPoint, RegularGrid, Subspace, DIM, MAX_LEVEL};
