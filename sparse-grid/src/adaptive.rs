//! Spatially adaptive sparse grids: any point set closed under 1D
//! hierarchical parents (what SG++'s refinement produces), in any of the
//! three bases, built to a tolerance by surplus-based refinement and thinned
//! by coarsening, so a scene keeps only the points that carry detail.
//!
//! Storage suits a sparse point set: the points and their coefficients in
//! insertion order, one hash map from point to position, and per subspace
//! present (a slot per dimension, as in [`crate::basis`]) a hash map from the
//! packed index to the position. Evaluation visits the subspaces present,
//! one look-up each; a regular grid's compact layout is faster and stays the
//! choice for regular point sets.

use crate::basis::{slot_bits, Basis, Factor, SLOTS};
use crate::regular::{GridPoint, RegularGrid, Subspace, DIM};
use crate::GridError;
/// A hash map keyed by grid data read from files: aHash, randomly seeded.
type HashMap<K, V> = std::collections::HashMap<K, V, ahash::RandomState>;

/// One subspace present in an adaptive grid and where its points are.
#[derive(Clone, Debug)]
struct Present {
    slot: [u8; DIM],
    shifts: [u32; DIM],
    positions: HashMap<usize, usize>,
}

/// An adaptive sparse grid with one coefficient per point: nodal values
/// before [`AdaptiveGrid::hierarchize`], hierarchical surpluses after.
#[derive(Clone, Debug)]
pub struct AdaptiveGrid {
    basis: Basis,
    points: Vec<GridPoint>,
    coefficients: Vec<f64>,
    position: HashMap<GridPoint, usize>,
    subspaces: Vec<Present>,
    subspace_of_slot: HashMap<[u8; DIM], usize>,
    finest: u32,
}

/// How an adaptive construction went.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Refinement {
    pub rounds: u32,
    /// The largest `|surplus| x peak` of a point that could not be refined
    /// further (its children would pass [`MAX_LEVEL`](crate::MAX_LEVEL) or `max_points`), or
    /// 0 if every point reached the tolerance.
    pub unresolved: f64,
    /// The largest `|surplus| x peak` over the tolerance of a point that
    /// [`RefineOptions::finest`] kept from refining along some dimension
    /// (and not counted in `unresolved`), or 0.
    pub floored: f64,
}

impl AdaptiveGrid {
    /// An empty grid of `basis`.
    pub fn new(basis: Basis) -> Self {
        Self {
            basis,
            points: Vec::new(),
            coefficients: Vec::new(),
            position: HashMap::default(),
            subspaces: Vec::new(),
            subspace_of_slot: HashMap::default(),
            finest: 0,
        }
    }

    /// The points of `grid` with its coefficients.
    pub fn from_regular(grid: &RegularGrid) -> Self {
        let mut adaptive = Self::new(grid.basis());
        for (position, &c) in grid.coefficients().iter().enumerate() {
            adaptive.push(grid.point_at(position), c);
        }
        adaptive
    }

    /// The grid of these points with these coefficients (hierarchical
    /// surpluses), refusing invalid points, repeats, a point whose 1D
    /// parent is missing, and non-finite coefficients, each named.
    pub fn from_points(
        basis: Basis,
        points: &[GridPoint],
        coefficients: &[f64],
    ) -> Result<Self, AdaptiveError> {
        if points.len() != coefficients.len() {
            return Err(AdaptiveError::Count {
                points: points.len(),
                coefficients: coefficients.len(),
            });
        }
        let mut grid = Self::new(basis);
        for (k, (&point, &c)) in points.iter().zip(coefficients).enumerate() {
            if !point.is_valid_in(basis) {
                return Err(AdaptiveError::Invalid { k, point, basis });
            }
            if !c.is_finite() {
                return Err(AdaptiveError::NonFinite { k, point, value: c });
            }
            if grid.position.contains_key(&point) {
                return Err(AdaptiveError::Repeated { k, point });
            }
            grid.push(point, c);
        }
        for (k, &point) in points.iter().enumerate() {
            if let Some(parent) = parents(basis, point).find(|p| !grid.position.contains_key(p)) {
                return Err(AdaptiveError::Orphan { k, point, parent });
            }
        }
        Ok(grid)
    }

    pub fn basis(&self) -> Basis {
        self.basis
    }

    pub fn num_points(&self) -> usize {
        self.points.len()
    }

    pub fn points(&self) -> &[GridPoint] {
        &self.points
    }

    pub fn coefficients(&self) -> &[f64] {
        &self.coefficients
    }

    /// The finest level in any dimension.
    pub fn finest_level(&self) -> u32 {
        self.finest
    }

    pub fn num_subspaces(&self) -> usize {
        self.subspaces.len()
    }

    pub fn position_of(&self, point: &GridPoint) -> Option<usize> {
        self.position.get(point).copied()
    }

    /// Appends a point known to be new and valid.
    fn push(&mut self, point: GridPoint, coefficient: f64) {
        let position = self.points.len();
        self.points.push(point);
        self.coefficients.push(coefficient);
        self.position.insert(point, position);
        self.finest = self
            .finest
            .max(point.level.iter().map(|&l| l as u32).max().unwrap_or(0));
        let slot = point.slots();
        let s = *self.subspace_of_slot.entry(slot).or_insert_with(|| {
            let [b0, b1, _] = slot.map(slot_bits);
            self.subspaces.push(Present {
                slot,
                shifts: [0, b0, b0 + b1],
                positions: HashMap::default(),
            });
            self.subspaces.len() - 1
        });
        let present = &mut self.subspaces[s];
        let local = (0..DIM)
            .map(|j| (((point.index[j] as usize).max(1) - 1) >> 1) << present.shifts[j])
            .fold(0, |a, b| a | b);
        present.positions.insert(local, position);
    }

    /// `point` and its missing ancestors, parents before children.
    #[cfg(test)]
    fn missing_closure(&self, point: GridPoint, missing: &mut Vec<GridPoint>) {
        if self.position.contains_key(&point) || missing.contains(&point) {
            return;
        }
        for parent in parents(self.basis, point) {
            self.missing_closure(parent, missing);
        }
        missing.push(point);
    }

    /// Along every dimension, `u(x) += sign * (coarse interpolant at x)`,
    /// finest level first to hierarchize (sign -1), coarsest first to undo
    /// it (sign +1): the regular grid's algorithm, on the point list.
    fn transform(&mut self, sign: f64) {
        for j in 0..DIM {
            let mut order: Vec<usize> = (0..self.points.len()).collect();
            order.sort_by_key(|&p| {
                let l = self.points[p].level[j] as i32;
                if sign < 0.0 {
                    -l
                } else {
                    l
                }
            });
            for p in order {
                let point = self.points[p];
                let (l, i) = (point.level[j] as u32, point.index[j]);
                let coarse = self.basis.coarse_interpolant(l, i, |level, index| {
                    let mut q = point;
                    (q.level[j], q.index[j]) = (level as u8, index);
                    self.position.get(&q).map_or(0.0, |&q| self.coefficients[q])
                });
                self.coefficients[p] += sign * coarse;
            }
        }
    }

    pub fn hierarchize(&mut self) {
        self.transform(-1.0);
    }

    pub fn dehierarchize(&mut self) {
        self.transform(1.0);
    }

    /// The interpolant at `x` (0 outside the unit cube): per subspace
    /// present, the one basis function whose support holds `x`, if the grid
    /// has it.
    pub fn evaluate(&self, x: [f64; DIM]) -> f64 {
        self.sum::<false>(x).0
    }

    /// The value and gradient at `x`, with the regular grid's one-sided
    /// convention on grid planes.
    pub fn evaluate_with_gradient(&self, x: [f64; DIM]) -> (f64, [f64; DIM]) {
        self.sum::<true>(x)
    }

    /// The value, and with `GRADIENT` the gradient, at `x` (0 outside the
    /// unit cube): per subspace present, the one basis function whose
    /// support holds `x`, if the grid has it.
    fn sum<const GRADIENT: bool>(&self, x: [f64; DIM]) -> (f64, [f64; DIM]) {
        if x.iter().any(|c| !(0.0..=1.0).contains(c)) {
            return (0.0, [0.0; DIM]);
        }
        let mut factors = [[Factor {
            value: 0.0,
            slope: 0.0,
            packed: 0,
        }; SLOTS]; DIM];
        for (j, &xj) in x.iter().enumerate() {
            for slot in self.basis.slots(self.finest.max(1)) {
                factors[j][slot as usize] = self.basis.factor(slot, xj);
            }
        }
        let (mut value, mut gradient) = (0.0, [0.0; DIM]);
        for present in &self.subspaces {
            let [a, b, c] = std::array::from_fn(|j| factors[j][present.slot[j] as usize]);
            let local = a.packed | b.packed << present.shifts[1] | c.packed << present.shifts[2];
            let Some(&p) = present.positions.get(&local) else {
                continue;
            };
            let surplus = self.coefficients[p];
            value += a.value * b.value * c.value * surplus;
            if GRADIENT {
                gradient[0] += a.slope * b.value * c.value * surplus;
                gradient[1] += a.value * b.slope * c.value * surplus;
                gradient[2] += a.value * b.value * c.slope * surplus;
            }
        }
        (value, gradient)
    }

    /// The surplus of the point at packed position `local` of the
    /// `subspace`-th subspace present, 0 if the grid has no such point.
    #[inline]
    pub(crate) fn surplus_in(&self, subspace: usize, local: usize) -> f64 {
        self.subspaces[subspace]
            .positions
            .get(&local)
            .map_or(0.0, |&p| self.coefficients[p])
    }

    /// Per subspace present, where its surpluses start in one dense array
    /// indexed by packed position (0 where the grid has no point), for the
    /// fullest subspaces down to `min_fill` full, as long as the copies hold
    /// at most `max_per_point` values per grid point; `usize::MAX` for the
    /// others, which keep the hash look-up. Trades memory for look-ups: a
    /// dense read is an index, a hashed one costs ~4x a compact update.
    pub(crate) fn dense_surpluses(
        &self,
        min_fill: f64,
        max_per_point: usize,
    ) -> crate::ray::DenseSurpluses {
        let size = |p: &Present| 1usize << p.slot.iter().map(|&s| slot_bits(s)).sum::<u32>();
        let fill = |p: &Present| p.positions.len() as f64 / size(p) as f64;
        let mut fullest: Vec<usize> = (0..self.subspaces.len())
            .filter(|&s| fill(&self.subspaces[s]) >= min_fill)
            .collect();
        fullest.sort_by(|&a, &b| fill(&self.subspaces[b]).total_cmp(&fill(&self.subspaces[a])));
        let budget = max_per_point.saturating_mul(self.points.len());
        let mut offsets = vec![usize::MAX; self.subspaces.len()];
        let mut total = 0;
        for s in fullest {
            if total + size(&self.subspaces[s]) <= budget {
                offsets[s] = total;
                total += size(&self.subspaces[s]);
            }
        }
        // One zeroed allocation (growing it copied hundreds of megabytes).
        let mut values = vec![0.0; total];
        for (present, &start) in self.subspaces.iter().zip(&offsets) {
            if start != usize::MAX {
                for (&local, &p) in &present.positions {
                    values[start + local] = self.coefficients[p];
                }
            }
        }
        crate::ray::DenseSurpluses { values, offsets }
    }

    /// Every point with its subspace's number (as
    /// [`AdaptiveGrid::subspace_bounds`] numbers them) and its coefficient.
    /// Within a subspace, the points come in the order they are stored (a
    /// counting sort), so that they are read forward, not in hash order.
    pub(crate) fn points_by_subspace(&self) -> impl Iterator<Item = (usize, GridPoint, f64)> + '_ {
        let subspace: Vec<u32> = (self.points.iter())
            .map(|point| self.subspace_of_slot[&point.slots()] as u32)
            .collect();
        let mut next = vec![0usize; self.subspaces.len() + 1];
        for (s, present) in self.subspaces.iter().enumerate() {
            next[s + 1] = next[s] + present.positions.len();
        }
        let mut order = vec![0u32; self.points.len()];
        for (p, &s) in subspace.iter().enumerate() {
            order[next[s as usize]] = p as u32;
            next[s as usize] += 1;
        }
        (order.into_iter()).map(move |p| {
            let p = p as usize;
            (subspace[p] as usize, self.points[p], self.coefficients[p])
        })
    }

    /// The subspaces present (their offset is their number, as
    /// [`AdaptiveGrid::surplus_in`] takes it) and per subspace its largest
    /// `|surplus|` times its basis functions' peak: a bound on its share of
    /// `|f|` anywhere.
    pub(crate) fn subspace_bounds(&self) -> (Vec<Subspace>, Vec<f64>) {
        let bounds = (self.subspaces.iter())
            .map(|present| {
                let peak: f64 = present.slot.iter().map(|&s| self.basis.peak(s)).product();
                let largest = (present.positions.values())
                    .fold(0.0f64, |m, &p| m.max(self.coefficients[p].abs()));
                largest * peak
            })
            .collect();
        (self.present_subspaces(), bounds)
    }

    /// The subspaces present, as [`AdaptiveGrid::subspace_bounds`] numbers
    /// them.
    pub(crate) fn present_subspaces(&self) -> Vec<Subspace> {
        (self.subspaces.iter().enumerate())
            .map(|(offset, present)| Subspace {
                slot: present.slot,
                offset,
            })
            .collect()
    }

    /// A bound on `|f|` anywhere: the sum of the subspaces' bounds.
    pub fn magnitude_bound(&self) -> f64 {
        self.subspace_bounds().1.iter().sum()
    }

    /// Is `point` a leaf: none of its children in any dimension present?
    pub fn is_leaf(&self, point: &GridPoint) -> bool {
        (0..DIM).all(|j| children(*point, j).all(|c| !self.position.contains_key(&c)))
    }

    /// Surplus-based adaptive construction: starting from the regular grid
    /// of `basis` and `start_level` sampled from `f`, every point whose
    /// `|surplus|` times its basis function's peak exceeds `tolerance` gets
    /// its children in every dimension (with their missing ancestors),
    /// until no point exceeds the tolerance or refining would pass
    /// [`MAX_LEVEL`](crate::MAX_LEVEL) or `max_points`. Refuses NaN and infinite samples and
    /// surpluses that overflow, naming the point. [`AdaptiveGrid::refine`]
    /// with [`RefineOptions::new`].
    pub fn refine_to_tolerance(
        basis: Basis,
        start_level: u32,
        f: impl Fn([f64; DIM]) -> f64,
        tolerance: f64,
        max_points: usize,
    ) -> Result<(Self, Refinement), AdaptiveError> {
        Self::refine_with_progress(basis, start_level, f, tolerance, max_points, |_, _| {})
    }

    /// As [`AdaptiveGrid::refine_to_tolerance`], calling `progress(round,
    /// points)` at the start of each round and every 65 536 points (for a
    /// progress bar).
    pub fn refine_with_progress(
        basis: Basis,
        start_level: u32,
        f: impl Fn([f64; DIM]) -> f64,
        tolerance: f64,
        max_points: usize,
        mut progress: impl FnMut(u32, usize),
    ) -> Result<(Self, Refinement), AdaptiveError> {
        let options = RefineOptions {
            max_points,
            ..RefineOptions::new(basis, start_level, tolerance)
        };
        Self::refine(options, f, |p| progress(p.round, p.points))
    }

    /// Removes, repeatedly, every leaf whose `|surplus|` times its peak is
    /// below `threshold`: the interpolant changes by at most the sum of what
    /// was removed (returned with the number of points removed), and the
    /// other surpluses stay valid because a leaf is nobody's ancestor.
    pub fn coarsen(&mut self, threshold: f64) -> (usize, f64) {
        let (mut removed, mut bound) = (0, 0.0);
        loop {
            let small: Vec<usize> = (0..self.points.len())
                .filter(|&p| {
                    let point = &self.points[p];
                    self.coefficients[p].abs() * self.peak(point) < threshold && self.is_leaf(point)
                })
                .collect();
            if small.is_empty() || small.len() == self.points.len() {
                return (removed, bound);
            }
            let drop: std::collections::HashSet<usize> = small.iter().copied().collect();
            bound += small
                .iter()
                .map(|&p| self.coefficients[p].abs() * self.peak(&self.points[p]))
                .sum::<f64>();
            removed += small.len();
            let kept: Vec<(GridPoint, f64)> = (0..self.points.len())
                .filter(|p| !drop.contains(p))
                .map(|p| (self.points[p], self.coefficients[p]))
                .collect();
            *self = Self::new(self.basis);
            for (point, c) in kept {
                self.push(point, c);
            }
        }
    }

    /// The largest value of the basis function of `point`.
    fn peak(&self, point: &GridPoint) -> f64 {
        point.slots().iter().map(|&s| self.basis.peak(s)).product()
    }

    #[cfg(test)]
    fn check_finite(&self) -> Result<(), AdaptiveError> {
        match self.coefficients.iter().position(|c| !c.is_finite()) {
            None => Ok(()),
            Some(k) => Err(AdaptiveError::Grid(GridError::NonFiniteValue {
                x: self.points[k].coordinates(),
                level: self.points[k].level,
                index: self.points[k].index,
                value: self.coefficients[k],
            })),
        }
    }
}

/// The 1D hierarchical parents of `point` in every dimension: the coarser
/// neighbour one level up; with boundary points, level 1 has the two
/// level-0 points as parents.
pub fn parents(basis: Basis, point: GridPoint) -> impl Iterator<Item = GridPoint> {
    (0..DIM).flat_map(move |j| {
        let (l, i) = (point.level[j] as u32, point.index[j]);
        basis.parents_1d(l, i).map(move |(level, index)| {
            let mut p = point;
            (p.level[j], p.index[j]) = (level as u8, index);
            p
        })
    })
}

/// The children of `point` in dimension `j` (none past [`MAX_LEVEL`](crate::MAX_LEVEL)):
/// `(l + 1, 2i -+ 1)`, and `(1, 1)` for a level-0 point.
pub fn children(point: GridPoint, j: usize) -> impl Iterator<Item = GridPoint> {
    let (l, i) = (point.level[j] as u32, point.index[j]);
    crate::basis::children_1d(l, i).map(move |(level, index)| {
        let mut c = point;
        (c.level[j], c.index[j]) = (level as u8, index);
        c
    })
}

/// Why an adaptive grid could not be built, naming the point.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum AdaptiveError {
    #[error("{points} points but {coefficients} coefficients")]
    Count { points: usize, coefficients: usize },
    #[error("point {k} {point:?} is not a point of the {basis} basis")]
    Invalid {
        k: usize,
        point: GridPoint,
        basis: Basis,
    },
    #[error("point {k} {point:?} appears twice")]
    Repeated { k: usize, point: GridPoint },
    #[error("point {k} {point:?} has no parent {parent:?}: an adaptive grid must hold every point's hierarchical ancestors (as SG++'s refinement makes them)")]
    Orphan {
        k: usize,
        point: GridPoint,
        parent: GridPoint,
    },
    #[error("coefficient {k} of point {point:?} is {value}, not a finite number")]
    NonFinite {
        k: usize,
        point: GridPoint,
        value: f64,
    },
    #[error("the surplus of point {point:?} at {x:?} is {value}, not a finite number: the samples are too large to hierarchize in f64")]
    Overflow {
        point: GridPoint,
        x: [f64; DIM],
        value: f64,
    },
    #[error("the tolerance must be a positive number, got {0}")]
    Tolerance(f64),
    #[error(transparent)]
    Grid(#[from] GridError),
}

mod refine;
pub use refine::{voxel_levels, Progress, RefineOptions};

#[cfg(test)]
mod tests;
