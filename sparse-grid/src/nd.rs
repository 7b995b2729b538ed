//! Sparse grids of any dimension from 2 to [`MAX_DIM`]: the same three
//! bases and the same slots as the 3D grids ([`crate::basis`]), regular and
//! adaptive point sets, hierarchization, evaluation, and the exact
//! reductions to a 3D grid ([`reduce`]: slices and marginals) that the
//! renderer draws.
//!
//! The 3D types ([`crate::RegularGrid`], [`crate::AdaptiveGrid`]) stay as
//! they are, specialised for the ray walks; a d-dimensional grid is only
//! ever evaluated pointwise or reduced, so one storage serves every
//! dimension: points grouped by subspace, a subspace either *dense* (all of
//! its `2^bits` points, in packed-index order, found by arithmetic) or
//! *sparse* (a hash map from packed index to position), as adaptive
//! refinement leaves it. A regular grid is all dense.
//!
//! Conventions are SG++'s, as in 3D: `x_j = i_j 2^-l_j`, the regular grid of
//! level `n` holds the subspaces with `|l|_1 <= n + d - 1` (level 0 counted
//! as 1), and a point's coordinates past the grid's dimension are unused
//! (level 0, index 0).

use crate::basis::{slot_bits, slot_level, slot_of, Basis, Factor, RIGHT, SLOTS};
use crate::MAX_LEVEL;
use std::collections::HashMap;

pub mod functions;
mod halves;
mod integral;
pub mod reduce;
mod refine;
pub use reduce::{Axis, Reduction, ReductionError};
pub use refine::NdRefinement;

/// The largest dimension supported.
pub const MAX_DIM: usize = 10;

/// The most points a grid may hold (about 1.6 GB of points and surpluses):
/// a bound on what a command line or a file can make this crate allocate.
pub const MAX_POINTS: usize = 1 << 27;

/// A grid point in up to [`MAX_DIM`] dimensions: level and index per
/// dimension, as [`crate::GridPoint`]; entries past the grid's dimension
/// are 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct NdPoint {
    pub level: [u8; MAX_DIM],
    pub index: [u32; MAX_DIM],
}

impl NdPoint {
    /// The point's coordinates in its first `dim` dimensions.
    pub fn coordinates(&self, dim: usize) -> Vec<f64> {
        (0..dim)
            .map(|j| self.index[j] as f64 / (1u64 << self.level[j]) as f64)
            .collect()
    }

    /// `|l|_1` over the first `dim` dimensions, level 0 counted as 1.
    pub fn effective_level_sum(&self, dim: usize) -> u32 {
        self.level[..dim].iter().map(|&l| (l as u32).max(1)).sum()
    }

    fn slots(&self, dim: usize) -> [u8; MAX_DIM] {
        std::array::from_fn(|j| match j < dim {
            true => slot_of(self.level[j], self.index[j]),
            false => 0,
        })
    }
}

/// Why a d-dimensional grid could not be built or read, naming what is wrong.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum NdError {
    #[error("dimension {0} is not supported: grids have 2 to {MAX_DIM} dimensions")]
    Dimension(usize),
    #[error("sparse-grid level {level} is out of range: supported levels are 1 to {MAX_LEVEL}")]
    Level { level: u32 },
    #[error("the grid would hold {points} points, more than the {MAX_POINTS} supported")]
    TooManyPoints { points: u128 },
    #[error("{points} points but {coefficients} coefficients")]
    Count { points: usize, coefficients: usize },
    #[error("point {k} (levels {level:?}, indices {index:?}) is not a point of the {basis} basis")]
    Invalid {
        k: usize,
        level: Vec<u8>,
        index: Vec<u32>,
        basis: Basis,
    },
    #[error("point {k} (levels {level:?}, indices {index:?}) appears twice")]
    Repeated {
        k: usize,
        level: Vec<u8>,
        index: Vec<u32>,
    },
    #[error("point {k} (levels {level:?}, indices {index:?}) has no hierarchical parent in dimension {dimension}: a grid must hold every point's ancestors (as SG++'s refinement makes them)")]
    Orphan {
        k: usize,
        level: Vec<u8>,
        index: Vec<u32>,
        dimension: usize,
    },
    #[error("coefficient {k} is {value}, not a finite number")]
    NonFinite { k: usize, value: f64 },
    #[error("the function value at x = {x:?} is {value}, not a finite number")]
    NonFiniteSample { x: Vec<f64>, value: f64 },
    #[error("the tolerance must be a positive number, got {0}")]
    Tolerance(f64),
    #[error("a point has {dim} coordinates but the grid has {expected} dimensions")]
    Coordinates { dim: usize, expected: usize },
}

/// How a subspace finds a point's position from its packed index.
#[derive(Clone, Debug)]
enum Lookup {
    /// Every point of the subspace, in packed order: `start + packed`.
    Dense,
    /// The points present: `start + map[packed]`.
    Sparse(HashMap<u64, u32>),
}

/// One subspace present: a slot per dimension, where its points start, and
/// the bit position of each dimension's index in the packed index
/// (`k_j = (i_j - 1) / 2`, `l_j - 1` bits, dimension 0 lowest).
#[derive(Clone, Debug)]
struct NdSubspace {
    slot: [u8; MAX_DIM],
    shifts: [u32; MAX_DIM],
    start: usize,
    len: usize,
    lookup: Lookup,
}

impl NdSubspace {
    fn position(&self, packed: u64) -> Option<usize> {
        match &self.lookup {
            Lookup::Dense => Some(self.start + packed as usize),
            Lookup::Sparse(map) => map.get(&packed).map(|&p| self.start + p as usize),
        }
    }

    fn packed(&self, index: &[u32; MAX_DIM], dim: usize) -> u64 {
        (0..dim)
            .map(|j| ((index[j].max(1) as u64 - 1) >> 1) << self.shifts[j])
            .fold(0, |a, b| a | b)
    }
}

/// A sparse grid of dimension 2 to [`MAX_DIM`] with one coefficient per
/// point: nodal values before [`NdGrid::hierarchize`], hierarchical
/// surpluses after.
#[derive(Clone, Debug)]
pub struct NdGrid {
    dim: usize,
    basis: Basis,
    points: Vec<NdPoint>,
    coefficients: Vec<f64>,
    subspaces: Vec<NdSubspace>,
    subspace_of_slot: HashMap<[u8; MAX_DIM], u32>,
    finest: u32,
    /// `Some(n)` when the points are exactly SG++'s `regular(n)`.
    regular_level: Option<u32>,
    /// The subspaces by head and tail slot vectors, for evaluation.
    halves: halves::Halves,
}

impl NdGrid {
    /// The regular grid of `basis` and `level` in `dim` dimensions, every
    /// coefficient zero: the points of SG++'s `regular(level)`.
    pub fn regular(dim: usize, basis: Basis, level: u32) -> Result<Self, NdError> {
        check_dim(dim)?;
        if level == 0 || level > MAX_LEVEL {
            return Err(NdError::Level { level });
        }
        let points = regular_point_count(dim, basis, level);
        if points > MAX_POINTS as u128 {
            return Err(NdError::TooManyPoints { points });
        }
        let mut slots = Vec::new();
        regular_slots(dim, basis, level, &mut [0; MAX_DIM], 0, 0, &mut slots);
        let mut all = Vec::with_capacity(points as usize);
        for slot in slots {
            let bits: u32 = slot[..dim].iter().map(|&s| slot_bits(s)).sum();
            for packed in 0..1u64 << bits {
                all.push(point_of(&slot, dim, packed));
            }
        }
        let coefficients = vec![0.0; all.len()];
        let mut grid = Self::assemble(dim, basis, all, coefficients);
        grid.regular_level = Some(level);
        Ok(grid)
    }

    /// The grid of these points with these coefficients (hierarchical
    /// surpluses, as SG++ files them), refusing invalid points, repeats, a
    /// point whose hierarchical parent is missing and non-finite
    /// coefficients, each named. Points are regrouped by subspace: the
    /// grid's order is its own.
    pub fn from_points(
        dim: usize,
        basis: Basis,
        points: Vec<NdPoint>,
        coefficients: Vec<f64>,
    ) -> Result<Self, NdError> {
        check_dim(dim)?;
        if points.len() != coefficients.len() {
            return Err(NdError::Count {
                points: points.len(),
                coefficients: coefficients.len(),
            });
        }
        if points.len() > MAX_POINTS {
            return Err(NdError::TooManyPoints {
                points: points.len() as u128,
            });
        }
        let named = |p: &NdPoint| (p.level[..dim].to_vec(), p.index[..dim].to_vec());
        for (k, (point, &c)) in points.iter().zip(&coefficients).enumerate() {
            let valid = (0..dim)
                .all(|j| basis.has_point(point.level[j] as u64, point.index[j] as u64))
                && (dim..MAX_DIM).all(|j| point.level[j] == 0 && point.index[j] == 0);
            if !valid {
                let (level, index) = named(point);
                return Err(NdError::Invalid {
                    k,
                    level,
                    index,
                    basis,
                });
            }
            if !c.is_finite() {
                return Err(NdError::NonFinite { k, value: c });
            }
        }
        let mut seen = HashMap::with_capacity(points.len());
        for (k, point) in points.iter().enumerate() {
            if seen.insert(*point, k).is_some() {
                let (level, index) = named(point);
                return Err(NdError::Repeated { k, level, index });
            }
        }
        for (k, point) in points.iter().enumerate() {
            for dimension in 0..dim {
                if parents_in(basis, point, dimension).any(|p| !seen.contains_key(&p)) {
                    let (level, index) = named(point);
                    return Err(NdError::Orphan {
                        k,
                        level,
                        index,
                        dimension,
                    });
                }
            }
        }
        drop(seen);
        let mut grid = Self::assemble(dim, basis, points, coefficients);
        grid.regular_level = grid.detect_regular();
        Ok(grid)
    }

    /// This grid with these coefficients, in its own order (as
    /// [`NdGrid::coefficients`] gives them, and a file stores them):
    /// refused if their count differs or one is not finite.
    pub fn with_coefficients(mut self, coefficients: Vec<f64>) -> Result<Self, NdError> {
        if coefficients.len() != self.points.len() {
            return Err(NdError::Count {
                points: self.points.len(),
                coefficients: coefficients.len(),
            });
        }
        if let Some(k) = coefficients.iter().position(|c| !c.is_finite()) {
            return Err(NdError::NonFinite {
                k,
                value: coefficients[k],
            });
        }
        self.coefficients = coefficients;
        Ok(self)
    }

    /// Samples `f` at every point of `grid` and hierarchizes. Refuses NaN
    /// and infinite samples, naming the point.
    pub fn sample(mut self, f: impl Fn(&[f64]) -> f64) -> Result<Self, NdError> {
        for (point, c) in self.points.iter().zip(&mut self.coefficients) {
            let x = point.coordinates(self.dim);
            let value = f(&x);
            if !value.is_finite() {
                return Err(NdError::NonFiniteSample { x, value });
            }
            *c = value;
        }
        self.hierarchize();
        Ok(self)
    }

    /// Groups `points` by subspace (coarse subspaces first, packed order
    /// inside), with their coefficients; the points are known to be valid,
    /// unique and closed under parents.
    fn assemble(dim: usize, basis: Basis, points: Vec<NdPoint>, coefficients: Vec<f64>) -> Self {
        let slots: Vec<[u8; MAX_DIM]> = points.iter().map(|p| p.slots(dim)).collect();
        let shifts_of = |slot: &[u8; MAX_DIM]| {
            let mut shifts = [0u32; MAX_DIM];
            for j in 1..dim {
                shifts[j] = shifts[j - 1] + slot_bits(slot[j - 1]);
            }
            shifts
        };
        let key = |slot: &[u8; MAX_DIM]| {
            let sum: u32 = slot[..dim].iter().map(|&s| slot_level(s).max(1)).sum();
            (sum, *slot)
        };
        let packed: Vec<u64> = (points.iter().zip(&slots))
            .map(|(p, slot)| {
                let shifts = shifts_of(slot);
                (0..dim)
                    .map(|j| ((p.index[j].max(1) as u64 - 1) >> 1) << shifts[j])
                    .fold(0, |a, b| a | b)
            })
            .collect();
        let mut order: Vec<usize> = (0..points.len()).collect();
        order.sort_unstable_by_key(|&p| (key(&slots[p]), packed[p]));
        let mut grid = Self {
            dim,
            basis,
            points: Vec::with_capacity(points.len()),
            coefficients: Vec::with_capacity(points.len()),
            subspaces: Vec::new(),
            subspace_of_slot: HashMap::new(),
            finest: 0,
            regular_level: None,
            halves: Default::default(),
        };
        let mut run = 0;
        while run < order.len() {
            let slot = slots[order[run]];
            let end = run + order[run..].partition_point(|&p| slots[p] == slot);
            let bits: u32 = slot[..dim].iter().map(|&s| slot_bits(s)).sum();
            let len = end - run;
            let lookup = match bits < 64 && len as u64 == 1u64 << bits {
                true => Lookup::Dense,
                false => Lookup::Sparse(
                    (order[run..end].iter().enumerate())
                        .map(|(k, &p)| (packed[p], k as u32))
                        .collect(),
                ),
            };
            grid.subspace_of_slot
                .insert(slot, grid.subspaces.len() as u32);
            grid.subspaces.push(NdSubspace {
                slot,
                shifts: shifts_of(&slot),
                start: grid.points.len(),
                len,
                lookup,
            });
            for &p in &order[run..end] {
                grid.points.push(points[p]);
                grid.coefficients.push(coefficients[p]);
            }
            let finest = slot[..dim]
                .iter()
                .map(|&s| slot_level(s))
                .max()
                .unwrap_or(0);
            grid.finest = grid.finest.max(finest);
            run = end;
        }
        grid.halves = halves::Halves::new(dim, &grid.subspaces);
        grid
    }

    /// `Some(n)` when the points are exactly SG++'s `regular(n)`: every
    /// point within `|l|_1 <= n + d - 1`, and as many as that grid has.
    fn detect_regular(&self) -> Option<u32> {
        let sum = (self.points.iter())
            .map(|p| p.effective_level_sum(self.dim))
            .max()?;
        let level = (sum + 1).checked_sub(self.dim as u32)?;
        let complete = (1..=MAX_LEVEL).contains(&level)
            && regular_point_count(self.dim, self.basis, level) == self.points.len() as u128;
        complete.then_some(level)
    }

    pub fn dim(&self) -> usize {
        self.dim
    }

    pub fn basis(&self) -> Basis {
        self.basis
    }

    pub fn num_points(&self) -> usize {
        self.points.len()
    }

    pub fn num_subspaces(&self) -> usize {
        self.subspaces.len()
    }

    /// The points, in the grid's order (grouped by subspace).
    pub fn points(&self) -> &[NdPoint] {
        &self.points
    }

    pub fn coefficients(&self) -> &[f64] {
        &self.coefficients
    }

    /// The finest level in any dimension.
    pub fn finest_level(&self) -> u32 {
        self.finest
    }

    /// The finest level of each axis.
    pub fn finest_levels(&self) -> Vec<u32> {
        (0..self.dim)
            .map(|j| {
                (self.subspaces.iter())
                    .map(|s| slot_level(s.slot[j]))
                    .max()
                    .unwrap_or(0)
            })
            .collect()
    }

    /// `Some(n)` when the grid is SG++'s `regular(n)`.
    pub fn regular_level(&self) -> Option<u32> {
        self.regular_level
    }

    /// The position of a point, or None if the grid does not hold it.
    pub fn position_of(&self, point: &NdPoint) -> Option<usize> {
        let subspace =
            &self.subspaces[*self.subspace_of_slot.get(&point.slots(self.dim))? as usize];
        let position = subspace.position(subspace.packed(&point.index, self.dim))?;
        (self.points[position] == *point).then_some(position)
    }

    /// Along every dimension, `u(x) += sign * (coarse interpolant at x)`:
    /// finest level first to hierarchize (sign -1), coarsest first to undo
    /// it (sign +1), reading the coarser points of the same pole, which a
    /// grid closed under parents holds. The 3D adaptive grid's algorithm,
    /// with each pole's subspaces found once per subspace, not per point.
    fn transform(&mut self, sign: f64) {
        let dim = self.dim;
        for j in 0..dim {
            let mut order: Vec<usize> = (0..self.subspaces.len()).collect();
            order.sort_by_key(|&s| {
                let l = slot_level(self.subspaces[s].slot[j]) as i64;
                if sign < 0.0 {
                    -l
                } else {
                    l
                }
            });
            for s in order {
                let subspace = &self.subspaces[s];
                let l = slot_level(subspace.slot[j]);
                if l == 0 {
                    continue;
                }
                // The pole's coarser subspaces, by their 1D (level, index).
                let mut pole: [Option<u32>; SLOTS] = [None; SLOTS];
                let mut slot = subspace.slot;
                for coarse in self.basis.slots(l.saturating_sub(1)) {
                    if slot_level(coarse) >= l {
                        continue;
                    }
                    slot[j] = coarse;
                    pole[coarse as usize] = self.subspace_of_slot.get(&slot).copied();
                }
                let (start, len) = (subspace.start, subspace.len);
                for p in start..start + len {
                    let point = self.points[p];
                    let coefficients = &self.coefficients;
                    let subspaces = &self.subspaces;
                    let coarse =
                        self.basis
                            .coarse_interpolant(l, point.index[j], |level, index| {
                                let slot = slot_of(level as u8, index);
                                let Some(q) = pole[slot as usize] else {
                                    return 0.0;
                                };
                                let q = &subspaces[q as usize];
                                let mut at = point.index;
                                at[j] = index;
                                q.position(q.packed(&at, dim))
                                    .map_or(0.0, |q| coefficients[q])
                            });
                    self.coefficients[p] += sign * coarse;
                }
            }
        }
    }

    pub fn hierarchize(&mut self) {
        self.transform(-1.0);
    }

    pub fn dehierarchize(&mut self) {
        self.transform(1.0);
    }

    /// The interpolant at `x` (0 outside the unit cube; `x` must have
    /// [`NdGrid::dim`] coordinates): per subspace present, the one basis
    /// function whose support holds `x`, if the grid has it.
    pub fn evaluate(&self, x: &[f64]) -> Result<f64, NdError> {
        if x.len() != self.dim {
            return Err(NdError::Coordinates {
                dim: x.len(),
                expected: self.dim,
            });
        }
        if x.iter().any(|c| !(0.0..=1.0).contains(c)) {
            return Ok(0.0);
        }
        let factors = self.factors(x);
        let sparse = |s: usize, packed| {
            let position = self.subspaces[s].position(packed);
            position.map(|p| self.coefficients[p])
        };
        Ok(self
            .halves
            .sum(self.dim, &factors, &self.coefficients, sparse))
    }

    /// Values at many points (each of [`NdGrid::dim`] coordinates, one after
    /// another in `points`), on `threads` threads.
    pub fn evaluate_batch(&self, points: &[f64], threads: usize) -> Result<Vec<f64>, NdError> {
        if !points.len().is_multiple_of(self.dim) {
            return Err(NdError::Coordinates {
                dim: points.len() % self.dim,
                expected: self.dim,
            });
        }
        let per_thread = (points.len() / self.dim).div_ceil(threads.max(1)).max(1) * self.dim;
        std::thread::scope(|scope| {
            let shares: Vec<_> = (points.chunks(per_thread))
                .map(|share| {
                    scope.spawn(move || {
                        (share.chunks(self.dim))
                            .map(|x| self.evaluate(x))
                            .collect::<Result<Vec<f64>, NdError>>()
                    })
                })
                .collect();
            let mut values = Vec::with_capacity(points.len() / self.dim);
            for share in shares {
                values.extend(share.join().expect("evaluation does not panic")?);
            }
            Ok(values)
        })
    }

    /// Per dimension and slot, the factor at `x_j` of the slot's one
    /// function whose support holds it (the dimensions past `x.len()` and
    /// the slots not used are zero).
    fn factors(&self, x: &[f64]) -> halves::Factors {
        let zero = Factor {
            value: 0.0,
            slope: 0.0,
            packed: 0,
        };
        let mut factors = [[zero; SLOTS]; MAX_DIM];
        for (row, &xj) in factors.iter_mut().zip(x) {
            for slot in self.basis.slots(self.finest.max(1)) {
                row[slot as usize] = self.basis.factor(slot, xj);
            }
        }
        factors
    }

    /// A bound on `|f|` anywhere: per subspace its largest `|surplus|`
    /// times its functions' peak, summed.
    pub fn magnitude_bound(&self) -> f64 {
        (self.subspaces.iter())
            .map(|s| {
                let peak: f64 = s.slot[..self.dim]
                    .iter()
                    .map(|&t| self.basis.peak(t))
                    .product();
                let largest = (self.coefficients[s.start..s.start + s.len].iter())
                    .fold(0.0f64, |m, c| m.max(c.abs()));
                largest * peak
            })
            .sum()
    }
}

fn check_dim(dim: usize) -> Result<(), NdError> {
    match (2..=MAX_DIM).contains(&dim) {
        true => Ok(()),
        false => Err(NdError::Dimension(dim)),
    }
}

/// The point of subspace `slot` with packed index `packed`.
fn point_of(slot: &[u8; MAX_DIM], dim: usize, mut packed: u64) -> NdPoint {
    let mut point = NdPoint::default();
    for (j, &s) in slot.iter().enumerate().take(dim) {
        let bits = slot_bits(s);
        point.level[j] = slot_level(s) as u8;
        point.index[j] = match slot_level(s) {
            0 => (s == RIGHT) as u32,
            _ => 2 * (packed & ((1 << bits) - 1)) as u32 + 1,
        };
        packed >>= bits;
    }
    point
}

/// Every slot vector of SG++'s `regular(level)` in `dim` dimensions, from
/// dimension `j` on, `sum` being the effective levels of the dimensions
/// before it.
fn regular_slots(
    dim: usize,
    basis: Basis,
    level: u32,
    slot: &mut [u8; MAX_DIM],
    j: usize,
    sum: u32,
    out: &mut Vec<[u8; MAX_DIM]>,
) {
    if j == dim {
        out.push(*slot);
        return;
    }
    // What the later dimensions need at least: level 1 (or 0) each.
    let room = level + dim as u32 - 1 - sum - (dim - j - 1) as u32;
    for s in basis.slots(room) {
        if slot_level(s).max(1) > room {
            continue;
        }
        slot[j] = s;
        regular_slots(
            dim,
            basis,
            level,
            slot,
            j + 1,
            sum + slot_level(s).max(1),
            out,
        );
    }
}

/// The number of points of SG++'s `regular(level)` in `dim` dimensions,
/// without building it (exact in `u128` for every supported case).
pub fn regular_point_count(dim: usize, basis: Basis, level: u32) -> u128 {
    // ways[s]: the points of the dimensions so far with effective level sum s.
    let top = level as usize + dim - 1;
    let count = |e: usize| -> u128 {
        match e {
            1 if basis.has_boundary_points() => 3,
            _ => 1u128 << (e - 1),
        }
    };
    let mut ways = vec![0u128; top + 1];
    ways[0] = 1;
    for _ in 0..dim {
        let mut next = vec![0u128; top + 1];
        for (s, &w) in ways.iter().enumerate().filter(|(_, &w)| w > 0) {
            for e in 1..=top - s {
                next[s + e] = next[s + e].saturating_add(w.saturating_mul(count(e)));
            }
        }
        ways = next;
    }
    ways.iter().fold(0u128, |a, &w| a.saturating_add(w))
}

/// The 1D hierarchical parents of `point` in dimension `j`: the coarser
/// neighbour one level up; with boundary points, level 1 has the two
/// level-0 points.
pub fn parents_in(basis: Basis, point: &NdPoint, j: usize) -> impl Iterator<Item = NdPoint> + '_ {
    let (l, i) = (point.level[j] as u32, point.index[j]);
    basis.parents_1d(l, i).map(move |(level, index)| {
        let mut p = *point;
        (p.level[j], p.index[j]) = (level as u8, index);
        p
    })
}

/// The children of `point` in dimension `j` (none past [`MAX_LEVEL`]).
pub fn children_in(point: &NdPoint, j: usize) -> impl Iterator<Item = NdPoint> + '_ {
    let (l, i) = (point.level[j] as u32, point.index[j]);
    crate::basis::children_1d(l, i).map(move |(level, index)| {
        let mut c = *point;
        (c.level[j], c.index[j]) = (level as u8, index);
        c
    })
}

#[cfg(test)]
mod tests;
