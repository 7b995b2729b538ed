//! Surplus-based refinement of a d-dimensional grid: the points whose
//! `|surplus| x peak` exceeds the tolerance get their children in every
//! dimension (with any missing ancestors, so the set stays closed under
//! parents), round after round, as SG++'s `SurplusRefinementFunctor` does.
//!
//! Each round re-hierarchizes the whole grid from its nodal values: simple,
//! and fast enough for the grids of up to a few million points that
//! d-dimensional surrogates have (the 3D build's incremental scheme is what
//! volumes of real data need).

use super::{children_in, parents_in, NdError, NdGrid, NdPoint};
use crate::Basis;
use std::collections::{HashMap, HashSet};

/// How a refinement went.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NdRefinement {
    pub rounds: u32,
    /// Whether `max_points` stopped refinement before the tolerance was met.
    pub capped: bool,
}

impl NdGrid {
    /// The grid of `f` refined from the regular grid of `start_level` until
    /// every point's `|surplus| x peak` is within `tolerance` or the next
    /// round would pass `max_points`.
    pub fn refine_to_tolerance(
        dim: usize,
        basis: Basis,
        start_level: u32,
        f: impl Fn(&[f64]) -> f64,
        tolerance: f64,
        max_points: usize,
    ) -> Result<(Self, NdRefinement), NdError> {
        if !(tolerance > 0.0 && tolerance.is_finite()) {
            return Err(NdError::Tolerance(tolerance));
        }
        let start = Self::regular(dim, basis, start_level)?;
        let mut nodal: HashMap<NdPoint, f64> = HashMap::new();
        for point in start.points() {
            nodal.insert(*point, sample(&f, point, dim)?);
        }
        let mut rounds = 0;
        loop {
            let grid = hierarchized(dim, basis, &nodal)?;
            // Largest first, so that a cap keeps the refinement that matters.
            let mut candidates: Vec<(f64, &NdPoint)> = (grid.points().iter())
                .zip(grid.coefficients())
                .map(|(point, &surplus)| (surplus.abs() * peak(basis, point, dim), point))
                .filter(|&(size, _)| size > tolerance)
                .collect();
            candidates.sort_by(|a, b| b.0.total_cmp(&a.0));
            let mut new = New::default();
            let mut capped = false;
            for (_, point) in candidates {
                let before = new.order.len();
                for j in 0..dim {
                    for child in children_in(point, j) {
                        with_ancestors(basis, dim, child, &nodal, &mut new);
                    }
                }
                if nodal.len() + new.order.len() > max_points {
                    for dropped in new.order.drain(before..) {
                        new.seen.remove(&dropped);
                    }
                    capped = true;
                    break;
                }
            }
            let new = new.order;
            if new.is_empty() {
                return Ok((grid, NdRefinement { rounds, capped }));
            }
            for point in new {
                nodal.insert(point, sample(&f, &point, dim)?);
            }
            rounds += 1;
        }
    }
}

fn sample(f: &impl Fn(&[f64]) -> f64, point: &NdPoint, dim: usize) -> Result<f64, NdError> {
    let x = point.coordinates(dim);
    let value = f(&x);
    match value.is_finite() {
        true => Ok(value),
        false => Err(NdError::NonFiniteSample { x, value }),
    }
}

/// The grid of these nodal values, hierarchized, in a fixed order (sorted
/// points), so that a build is the same on every run.
fn hierarchized(
    dim: usize,
    basis: Basis,
    nodal: &HashMap<NdPoint, f64>,
) -> Result<NdGrid, NdError> {
    let mut points: Vec<NdPoint> = nodal.keys().copied().collect();
    points.sort_unstable_by_key(|p| (p.level, p.index));
    let values = points.iter().map(|p| nodal[p]).collect();
    let mut grid = NdGrid::from_points(dim, basis, points, values)?;
    grid.hierarchize();
    Ok(grid)
}

fn peak(basis: Basis, point: &NdPoint, dim: usize) -> f64 {
    (0..dim)
        .map(|j| {
            let slot = crate::basis::slot_of(point.level[j], point.index[j]);
            basis.peak(slot)
        })
        .product()
}

/// The points a round adds, in the order found.
#[derive(Default)]
struct New {
    order: Vec<NdPoint>,
    seen: HashSet<NdPoint>,
}

/// Adds `point` and its ancestors missing from `have` and `new`.
fn with_ancestors(
    basis: Basis,
    dim: usize,
    point: NdPoint,
    have: &HashMap<NdPoint, f64>,
    new: &mut New,
) {
    let mut stack = vec![(point, false)];
    while let Some((p, parents_done)) = stack.pop() {
        if have.contains_key(&p) || new.seen.contains(&p) {
            continue;
        }
        if parents_done {
            new.seen.insert(p);
            new.order.push(p);
            continue;
        }
        stack.push((p, true));
        for j in 0..dim {
            for parent in parents_in(basis, &p, j) {
                stack.push((parent, false));
            }
        }
    }
}
