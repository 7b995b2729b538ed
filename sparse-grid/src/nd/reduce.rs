//! The exact reduction of a d-dimensional grid to a 3D one: three axes
//! become the volume's x, y and z, and every other axis is either fixed at
//! a value (a slice) or integrated over `[0, 1]` (a marginal).
//!
//! Fixing `x_k = c` multiplies a basis function by its 1D factor at `c`;
//! integrating multiplies it by its 1D integral. So the surpluses of all
//! the points that share the same three volume levels and indices add up,
//! weighted by those factors, into the surplus of one 3D point: one pass
//! over the points, no resampling, no error but rounding. The 3D point set
//! is the projection of the d-dimensional one, which is closed under
//! parents again; the projection of SG++'s `regular(n)` is the 3D
//! `regular(n)`, so a regular grid reduces to the compact regular layout.

use super::NdGrid;
use crate::basis::{slot_level, Factor};
use crate::{AdaptiveGrid, Grid, GridPoint, RegularGrid, DIM};
use std::collections::HashMap;

/// What one axis of a d-dimensional grid becomes in the 3D volume.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Axis {
    /// The volume's x, y or z axis.
    X,
    Y,
    Z,
    /// Fixed at this coordinate in `[0, 1]`.
    Slice(f64),
    /// Integrated over `[0, 1]`.
    Marginal,
}

/// A reduction of a `d`-dimensional grid to 3D: one [`Axis`] per axis of
/// the grid, `X`, `Y` and `Z` each exactly once, slices inside `[0, 1]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Reduction {
    axes: Vec<Axis>,
}

/// Why a reduction does not fit its grid, naming the axis.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ReductionError {
    #[error("the reduction names {got} axes but the grid has {dim}")]
    Length { got: usize, dim: usize },
    #[error("the reduction has no volume {0} axis: three axes must be x, y and z")]
    Missing(&'static str),
    #[error("axes {first} and {second} are both the volume's {name} axis")]
    Twice {
        name: &'static str,
        first: usize,
        second: usize,
    },
    #[error("axis {axis} is fixed at {value}, outside [0, 1]")]
    OutOfRange { axis: usize, value: f64 },
    #[error("axis {axis} is fixed at {value}, not a number in [0, 1]")]
    NotFinite { axis: usize, value: f64 },
    #[error("the reduced surplus of the 3D point {point:?} is {value}: the grid's surpluses are too large to add in f64")]
    Overflow { point: GridPoint, value: f64 },
}

impl Reduction {
    /// Checks `axes` (one per axis of a grid of `axes.len()` dimensions).
    pub fn new(axes: Vec<Axis>) -> Result<Self, ReductionError> {
        let mut volume: [Option<usize>; DIM] = [None; DIM];
        for (axis, &use_) in axes.iter().enumerate() {
            let slot = match use_ {
                Axis::X => 0,
                Axis::Y => 1,
                Axis::Z => 2,
                Axis::Slice(value) if value.is_nan() || value.is_infinite() => {
                    return Err(ReductionError::NotFinite { axis, value })
                }
                Axis::Slice(value) if !(0.0..=1.0).contains(&value) => {
                    return Err(ReductionError::OutOfRange { axis, value })
                }
                Axis::Slice(_) | Axis::Marginal => continue,
            };
            if let Some(first) = volume[slot] {
                return Err(ReductionError::Twice {
                    name: NAMES[slot],
                    first,
                    second: axis,
                });
            }
            volume[slot] = Some(axis);
        }
        if let Some(missing) = (0..DIM).find(|&k| volume[k].is_none()) {
            return Err(ReductionError::Missing(NAMES[missing]));
        }
        Ok(Self { axes })
    }

    /// The first three axes as x, y and z, every other fixed at `at`.
    pub fn first_three(dim: usize, at: f64) -> Result<Self, ReductionError> {
        let axes = (0..dim)
            .map(|k| match k {
                0 => Axis::X,
                1 => Axis::Y,
                2 => Axis::Z,
                _ => Axis::Slice(at),
            })
            .collect();
        Self::new(axes)
    }

    pub fn axes(&self) -> &[Axis] {
        &self.axes
    }

    /// Which axes of the grid are the volume's x, y and z.
    pub fn volume_axes(&self) -> [usize; DIM] {
        let find = |want: Axis| self.axes.iter().position(|&a| a == want).expect("checked");
        [find(Axis::X), find(Axis::Y), find(Axis::Z)]
    }
}

const NAMES: [&str; DIM] = ["x", "y", "z"];

impl NdGrid {
    /// The 3D grid whose interpolant is this grid's under `reduction`:
    /// `g(y) = f(x)` with `x` the volume axes at `y`, slices at their value,
    /// marginals integrated over `[0, 1]`. Regular stays regular.
    pub fn reduce(&self, reduction: &Reduction) -> Result<Grid, ReductionError> {
        if reduction.axes.len() != self.dim {
            return Err(ReductionError::Length {
                got: reduction.axes.len(),
                dim: self.dim,
            });
        }
        let volume = reduction.volume_axes();
        let project = |point: &super::NdPoint| GridPoint {
            level: volume.map(|k| point.level[k]),
            index: volume.map(|k| point.index[k]),
        };
        // Per reduced axis and slot, the factor at a slice's value.
        let slices: Vec<(usize, [Factor; crate::basis::SLOTS])> = (reduction.axes.iter())
            .enumerate()
            .filter_map(|(k, a)| match *a {
                Axis::Slice(c) => Some((k, self.factors(&[c])[0])),
                _ => None,
            })
            .collect();
        let marginals: Vec<usize> = (reduction.axes.iter().enumerate())
            .filter(|(_, a)| **a == Axis::Marginal)
            .map(|(k, _)| k)
            .collect();
        let mut target = Target::new(self, &project);
        for subspace in &self.subspaces {
            // A slice whose factor is 0 in this slot zeroes the subspace.
            let mut scale = 1.0;
            for (k, factors) in &slices {
                scale *= factors[subspace.slot[*k] as usize].value;
            }
            if scale == 0.0 {
                continue;
            }
            for p in subspace.start..subspace.start + subspace.len {
                let point = &self.points[p];
                let on_slices = slices.iter().all(|(k, factors)| {
                    let factor = factors[subspace.slot[*k] as usize];
                    slot_level(subspace.slot[*k]) == 0
                        || (point.index[*k] as usize - 1) / 2 == factor.packed
                });
                if !on_slices {
                    continue;
                }
                let mut weight = scale;
                for &k in &marginals {
                    let packed = (point.index[k].max(1) as usize - 1) / 2;
                    weight *= self.basis.integral(subspace.slot[k], packed);
                }
                target.add(project(point), weight * self.coefficients[p]);
            }
        }
        target.finish(self)
    }
}

/// Where the reduced surpluses accumulate: the compact regular layout when
/// the grid is regular, else the projected point set in first-seen order
/// (the grid's own order, so every rank builds the same grid bit for bit).
/// One lives per reduction: the regular grid is not worth a box.
#[allow(clippy::large_enum_variant)]
enum Target {
    Regular(RegularGrid, Vec<f64>),
    Adaptive {
        points: Vec<GridPoint>,
        surpluses: Vec<f64>,
        position: HashMap<GridPoint, usize>,
    },
}

impl Target {
    fn new(grid: &NdGrid, project: &impl Fn(&super::NdPoint) -> GridPoint) -> Self {
        if let Some(level) = grid.regular_level() {
            let regular = RegularGrid::empty(grid.basis(), level).expect("levels are checked");
            let zeros = vec![0.0; regular.num_points()];
            return Target::Regular(regular, zeros);
        }
        // Every projected point, even those a slice weighs 0, so that the
        // 3D point set stays closed under parents whatever the slices.
        let mut points = Vec::new();
        let mut position = HashMap::new();
        for point in grid.points() {
            let q = project(point);
            position.entry(q).or_insert_with(|| {
                points.push(q);
                points.len() - 1
            });
        }
        Target::Adaptive {
            surpluses: vec![0.0; points.len()],
            points,
            position,
        }
    }

    fn add(&mut self, point: GridPoint, value: f64) {
        match self {
            Target::Regular(grid, surpluses) => {
                let p = grid
                    .position_of(point)
                    .expect("a regular grid projects into regular(n)");
                surpluses[p] += value;
            }
            Target::Adaptive {
                surpluses,
                position,
                ..
            } => surpluses[position[&point]] += value,
        }
    }

    fn finish(self, grid: &NdGrid) -> Result<Grid, ReductionError> {
        let overflow = |point: GridPoint, value: f64| ReductionError::Overflow { point, value };
        match self {
            Target::Regular(regular, surpluses) => {
                if let Some(p) = surpluses.iter().position(|v| !v.is_finite()) {
                    return Err(overflow(regular.point_at(p), surpluses[p]));
                }
                let reduced = RegularGrid::from_surpluses(grid.basis(), regular.level(), surpluses);
                Ok(reduced.expect("finite surpluses of the right count").into())
            }
            Target::Adaptive {
                points, surpluses, ..
            } => {
                if let Some(p) = surpluses.iter().position(|v| !v.is_finite()) {
                    return Err(overflow(points[p], surpluses[p]));
                }
                let reduced = AdaptiveGrid::from_points(grid.basis(), &points, &surpluses);
                Ok(reduced
                    .expect("the projection of a grid closed under parents is closed")
                    .into())
            }
        }
    }
}
