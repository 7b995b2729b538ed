//! Sparse grids in three dimensions: the hierarchical linear basis, compact
//! storage, hierarchization, pointwise evaluation, and the exact restriction
//! of an interpolant to a line ([`ray`]: piecewise cubic segments).
//!
//! This crate owns the numerics of sparse-grid interpolants, their native
//! file format ([`file`]), SG++'s text formats ([`sgpp`]) and uniform
//! volumes to resample ([`volume`]), and nothing else:
//! it knows nothing of cameras, pixels, shading, MPI or the network. The
//! renderer (`render-node`) builds on it.
//!
//! Conventions follow the paper and SG++'s `linear` grid: a point is a level
//! vector `l` (every `l_j >= 1`) and an odd index vector `i` with
//! `0 < i_j < 2^l_j`; its coordinate is `x_j = i_j * 2^-l_j` and its basis
//! function is the tensor product of hats `max(1 - |2^l_j x_j - i_j|, 0)`,
//! which vanish on the boundary of the unit cube. The regular grid of level
//! `n` holds every subspace with `|l|_1 <= n + 2`.
//!
//! Tolerances: all arithmetic is f64; hierarchization and evaluation are exact
//! up to rounding (relative error a small multiple of machine epsilon times the
//! number of subspaces), which the tests check at 1e-12 relative. Ray
//! segments agree with pointwise evaluation to 1e-10 of the data's value
//! range up to level 14 (tested).

pub mod adaptive;
pub mod analytic;
mod basis;
mod error;
pub mod file;
mod grid;
pub mod ray;
mod regular;
pub mod sgpp;
pub mod volume;

pub use adaptive::{AdaptiveError, AdaptiveGrid};
pub use basis::Basis;
pub use error::GridError;
pub use grid::Grid;
pub use ray::{Crossing, LevelCrossings, RaySegments, RayTables, Segment};
pub use regular::{GridPoint, RegularGrid, Subspace, DIM, MAX_LEVEL};
