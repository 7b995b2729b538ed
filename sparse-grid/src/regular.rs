//! The regular sparse grid of level n in any of the three bases, stored
//! without hashing: subspaces are laid out one after another and a point's
//! position is its subspace's offset plus its index packed in binary.

use crate::basis::{hat, slot_bits, slot_level, slot_of, Basis, Factor, LEFT, RIGHT, SLOTS};
use crate::GridError;

pub const DIM: usize = 3;

/// The finest level supported: level 20 already holds 200 278 015 points
/// (1.6 GB of surpluses), more than any scene on one node should need.
pub const MAX_LEVEL: u32 = 20;

/// One hierarchical subspace: all basis functions of one slot per
/// dimension ([`crate::basis`]; the slot is the level, except that
/// level 0 has two), stored at `offset..offset + num_points()`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Subspace {
    pub slot: [u8; DIM],
    pub offset: usize,
}

impl Subspace {
    /// Number of basis functions: the product of `2^(l_j - 1)` (one for a
    /// boundary slot).
    pub fn num_points(&self) -> usize {
        1usize << self.slot.iter().map(|&s| slot_bits(s)).sum::<u32>()
    }

    /// The level vector (0 in a boundary slot).
    pub fn level(&self) -> [u8; DIM] {
        self.slot.map(|s| slot_level(s) as u8)
    }

    /// `|l|_1` with level 0 counted as 1 ([`GridPoint::effective_level_sum`]).
    pub fn effective_level_sum(&self) -> u32 {
        self.slot.iter().map(|&s| slot_level(s).max(1)).sum()
    }

    /// Bit position of each dimension's index in the packed position.
    pub(crate) fn shifts(&self) -> [u32; DIM] {
        let [b0, b1, _] = self.slot.map(slot_bits);
        [0, b0, b0 + b1]
    }

    /// Position inside the subspace of the point with indices `index`:
    /// `k_j = (i_j - 1) / 2` packed with `l_j - 1` bits per dimension.
    fn local_position(&self, index: [u32; DIM]) -> usize {
        let shifts = self.shifts();
        (0..DIM)
            .map(|j| (((index[j] as usize).max(1) - 1) >> 1) << shifts[j])
            .fold(0, |a, b| a | b)
    }

    /// Inverse of [`Subspace::local_position`].
    pub(crate) fn index_at(&self, mut position: usize) -> [u32; DIM] {
        let mut index = [0u32; DIM];
        for (i, &s) in index.iter_mut().zip(&self.slot) {
            let bits = slot_bits(s);
            *i = match slot_level(s) {
                0 => (s == RIGHT) as u32,
                _ => 2 * (position & ((1 << bits) - 1)) as u32 + 1,
            };
            position >>= bits;
        }
        index
    }
}

/// A grid point: level and index per dimension (odd indices below
/// `2^level`; at level 0, index 0 or 1 for the points `x = 0` and `x = 1`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct GridPoint {
    pub level: [u8; DIM],
    pub index: [u32; DIM],
}

impl GridPoint {
    /// Its subspace's slot along every dimension ([`slot_of`]).
    pub(crate) fn slots(&self) -> [u8; DIM] {
        std::array::from_fn(|j| slot_of(self.level[j], self.index[j]))
    }

    pub fn coordinates(&self) -> [f64; DIM] {
        std::array::from_fn(|j| self.index[j] as f64 / (1u64 << self.level[j]) as f64)
    }

    /// Whether the basis has this point: odd indices below `2^l` at levels
    /// 1 to [`MAX_LEVEL`], and indices 0 and 1 at level 0 for a basis with
    /// boundary points.
    pub fn is_valid_in(&self, basis: Basis) -> bool {
        (0..DIM).all(|j| basis.has_point(self.level[j] as u64, self.index[j] as u64))
    }

    /// `|l|_1` with level 0 counted as 1: a regular grid of level `n` holds
    /// the points with `effective_level_sum() <= n + 2`.
    pub fn effective_level_sum(&self) -> u32 {
        self.level.iter().map(|&l| (l as u32).max(1)).sum()
    }
}

/// A regular sparse grid with one coefficient per point: nodal values before
/// [`RegularGrid::hierarchize`], hierarchical surpluses after.
#[derive(Clone, Debug)]
pub struct RegularGrid {
    basis: Basis,
    level: u32,
    subspaces: Vec<Subspace>,
    /// Dense table from a slot vector to its subspace: `(n+2)^3` entries,
    /// `u32::MAX` where the subspace is not in the grid. O(1), no hashing.
    subspace_of_slot: Vec<u32>,
    coefficients: Vec<f64>,
    /// Every subspace, arranged for ray walks.
    pub(crate) all_subspaces: crate::ray::RayTables,
    /// Every subspace arranged for pointwise evaluation: rows of fixed
    /// `(s_0, s_1)`, each the offsets of consecutive slots `s_2`
    /// ([`EvalRow`]).
    eval_rows: Vec<EvalRow>,
    eval_offsets: Vec<usize>,
}

/// Factor tables of one point: see [`RegularGrid::factors`].
struct Factors {
    value: [[f64; SLOTS]; DIM],
    slope: [[f64; SLOTS]; DIM],
    packed: [[usize; SLOTS]; DIM],
}

/// The subspaces `(s_0, s_1, first..first + len)`, whose offsets are
/// `eval_offsets[start..start + len]`: evaluation multiplies the first two
/// factors once per row.
#[derive(Clone, Copy, Debug)]
struct EvalRow {
    slot: [u8; 2],
    first: u8,
    /// Bit positions of the indices of dimensions 1 and 2.
    shift: [u8; 2],
    start: u32,
    len: u32,
}

impl RegularGrid {
    /// The `linear` grid of level `level` with every coefficient zero.
    pub fn new(level: u32) -> Result<Self, GridError> {
        Self::empty(Basis::Linear, level)
    }

    /// The grid of `basis` and `level` with every coefficient zero: the
    /// points of SG++'s `regular(level)`, `effective_level_sum <= n + 2`.
    pub fn empty(basis: Basis, level: u32) -> Result<Self, GridError> {
        check_level(level)?;
        let n = level as usize;
        let side = n + 2;
        let key = |s: u8| if s == RIGHT { n + 1 } else { s as usize };
        let effective = |s: u8| slot_level(s).max(1) as usize;
        let mut subspaces = Vec::new();
        let mut subspace_of_slot = vec![u32::MAX; side.pow(3)];
        let mut offset = 0usize;
        // Coarse subspaces first.
        for sum in DIM..=n + 2 {
            for s0 in basis.slots(level) {
                for s1 in basis.slots(level) {
                    for s2 in basis.slots(level) {
                        if effective(s0) + effective(s1) + effective(s2) != sum {
                            continue;
                        }
                        let subspace = Subspace {
                            slot: [s0, s1, s2],
                            offset,
                        };
                        subspace_of_slot[(key(s0) * side + key(s1)) * side + key(s2)] =
                            subspaces.len() as u32;
                        offset += subspace.num_points();
                        subspaces.push(subspace);
                    }
                }
            }
        }
        let (mut eval_rows, mut eval_offsets) = (Vec::new(), Vec::new());
        for s0 in basis.slots(level) {
            for s1 in basis.slots(level) {
                let Some(room) = (n + 2).checked_sub(effective(s0) + effective(s1)) else {
                    continue;
                };
                if room == 0 {
                    continue;
                }
                // Slots LEFT = 0, 1, ..., room are consecutive; RIGHT is a
                // row of its own.
                let runs: &[(u8, u8)] = if basis.has_boundary_points() {
                    &[(0, room as u8), (RIGHT, RIGHT)]
                } else {
                    &[(1, room as u8)]
                };
                for &(first, last) in runs {
                    let start = eval_offsets.len() as u32;
                    for s2 in first..=last {
                        let s = subspace_of_slot[(key(s0) * side + key(s1)) * side + key(s2)];
                        eval_offsets.push(subspaces[s as usize].offset);
                    }
                    eval_rows.push(EvalRow {
                        slot: [s0, s1],
                        first,
                        shift: [slot_bits(s0) as u8, (slot_bits(s0) + slot_bits(s1)) as u8],
                        start,
                        len: eval_offsets.len() as u32 - start,
                    });
                }
            }
        }
        Ok(Self {
            basis,
            level,
            all_subspaces: crate::ray::RayTables::new(&subspaces, |_| true, 0.0),
            subspaces,
            subspace_of_slot,
            coefficients: vec![0.0; offset],
            eval_rows,
            eval_offsets,
        })
    }

    /// Samples `f` at every point of the `linear` grid and hierarchizes.
    /// Refuses NaN and infinite samples, naming the point.
    pub fn from_function(level: u32, f: impl Fn([f64; DIM]) -> f64) -> Result<Self, GridError> {
        Self::sample(Basis::Linear, level, f, |_, _| {})
    }

    /// Samples `f` at every point of the grid of `basis` and `level` and
    /// hierarchizes, calling `progress(done, total)` every 2^16 samples
    /// (for a progress bar on fine levels). Refuses NaN and infinite
    /// samples, naming the point.
    pub fn sample(
        basis: Basis,
        level: u32,
        f: impl Fn([f64; DIM]) -> f64,
        progress: impl Fn(usize, usize),
    ) -> Result<Self, GridError> {
        let mut grid = Self::empty(basis, level)?;
        let total = grid.coefficients.len();
        for position in 0..total {
            if position % (1 << 16) == 0 {
                progress(position, total);
            }
            let point = grid.point_at(position);
            let value = f(point.coordinates());
            grid.coefficients[position] = finite(point, value)?;
        }
        progress(total, total);
        grid.hierarchize();
        Ok(grid)
    }

    /// The grid of `basis` and `level` with these hierarchical surpluses (in
    /// the compact layout's order, as [`RegularGrid::coefficients`] gives
    /// them).
    pub fn from_surpluses(
        basis: Basis,
        level: u32,
        surpluses: Vec<f64>,
    ) -> Result<Self, GridError> {
        let mut grid = Self::empty(basis, level)?;
        if surpluses.len() != grid.coefficients.len() {
            return Err(GridError::WrongValueCount {
                expected: grid.coefficients.len(),
                got: surpluses.len(),
            });
        }
        if let Some(position) = surpluses.iter().position(|v| !v.is_finite()) {
            finite(grid.point_at(position), surpluses[position])?;
        }
        grid.coefficients = surpluses;
        Ok(grid)
    }

    /// The number of points of the regular grid of `basis` and `level`,
    /// without building it: with `c(e)` the points of one dimension at
    /// effective level `e` (`2^(e-1)`, and 3 at `e = 1` with boundary
    /// points), the sum over `e_0 + e_1 + e_2 <= n + 2` of the products.
    pub fn points_at_level(basis: Basis, level: u32) -> Result<usize, GridError> {
        check_level(level)?;
        let n = level as usize;
        let count = |e: usize| match e {
            1 if basis.has_boundary_points() => 3,
            _ => 1usize << (e - 1),
        };
        let mut total = 0;
        for e0 in 1..=n {
            for e1 in 1..=n + 1 - e0 {
                for e2 in 1..=n + 2 - e0 - e1 {
                    total += count(e0) * count(e1) * count(e2);
                }
            }
        }
        Ok(total)
    }

    pub fn basis(&self) -> Basis {
        self.basis
    }

    pub fn level(&self) -> u32 {
        self.level
    }

    pub fn num_points(&self) -> usize {
        self.coefficients.len()
    }

    pub fn subspaces(&self) -> &[Subspace] {
        &self.subspaces
    }

    pub fn coefficients(&self) -> &[f64] {
        &self.coefficients
    }

    /// The point stored at `position` (0 <= position < num_points).
    pub fn point_at(&self, position: usize) -> GridPoint {
        let s = self.subspaces.partition_point(|s| s.offset <= position) - 1;
        let subspace = self.subspaces[s];
        GridPoint {
            level: subspace.level(),
            index: subspace.index_at(position - subspace.offset),
        }
    }

    fn subspace(&self, slot: [u8; DIM]) -> Option<&Subspace> {
        let n = self.level as usize;
        let side = n + 2;
        let key = |s: u8| if s == RIGHT { n + 1 } else { s as usize };
        if slot.iter().any(|&s| key(s) > n + 1) {
            return None;
        }
        match self.subspace_of_slot[(key(slot[0]) * side + key(slot[1])) * side + key(slot[2])] {
            u32::MAX => None,
            s => Some(&self.subspaces[s as usize]),
        }
    }

    /// Storage position of a point, or None if it is not in the grid.
    pub fn position_of(&self, point: GridPoint) -> Option<usize> {
        if !point.is_valid_in(self.basis) {
            return None;
        }
        self.position_of_valid(point)
    }

    /// [`RegularGrid::position_of`] for a point known to be valid in the basis.
    fn position_of_valid(&self, point: GridPoint) -> Option<usize> {
        let subspace = self.subspace(point.slots())?;
        Some(subspace.offset + subspace.local_position(point.index))
    }

    /// Applies `u(x) += sign * (coarse interpolant at x)` along every
    /// dimension. Visiting levels finest first (sign -1) keeps each point's
    /// coarser points nodal when it is updated; coarsest first (sign +1)
    /// undoes it.
    fn transform(&mut self, sign: f64) {
        for j in 0..DIM {
            // Only l_j matters along dimension j: the points an update reads
            // have a strictly smaller l_j, so equal l_j never depend on each
            // other.
            let mut by_level: Vec<usize> = (0..self.subspaces.len()).collect();
            by_level.sort_by_key(|&s| {
                let l = slot_level(self.subspaces[s].slot[j]);
                if sign < 0.0 {
                    u32::MAX - l
                } else {
                    l
                }
            });
            for &s in &by_level {
                let subspace = self.subspaces[s];
                let l = slot_level(subspace.slot[j]);
                // The subspaces of the pole through this one along j, by
                // slot: where their surpluses start and their index shifts.
                let pole: [Option<(usize, [u32; DIM])>; SLOTS] = std::array::from_fn(|slot| {
                    let mut slots = subspace.slot;
                    slots[j] = slot as u8;
                    (slot_level(slot as u8) < l || l == 0)
                        .then(|| self.subspace(slots))
                        .flatten()
                        .map(|t| (t.offset, t.shifts()))
                });
                let (shifts, bits) = (subspace.shifts(), subspace.slot.map(slot_bits));
                for local in 0..subspace.num_points() {
                    let k: [usize; DIM] =
                        std::array::from_fn(|d| (local >> shifts[d]) & ((1 << bits[d]) - 1));
                    // A coarser point of the pole: k with k_j replaced.
                    let value = |level: u32, index: u32| {
                        let Some((offset, at)) = pole[slot_of(level as u8, index) as usize] else {
                            return 0.0;
                        };
                        let mut k = k;
                        k[j] = (index.max(1) as usize - 1) >> 1;
                        self.coefficients[offset + (k[0] << at[0] | k[1] << at[1] | k[2] << at[2])]
                    };
                    let coarse = self.basis.coarse_interpolant(l, 2 * k[j] as u32 + 1, value);
                    self.coefficients[subspace.offset + local] += sign * coarse;
                }
            }
        }
    }

    /// Turns nodal values into hierarchical surpluses, dimension by dimension.
    pub fn hierarchize(&mut self) {
        self.transform(-1.0);
    }

    /// Turns hierarchical surpluses back into nodal values.
    pub fn dehierarchize(&mut self) {
        self.transform(1.0);
    }

    /// The largest value of any basis function of a subspace.
    pub(crate) fn peak(&self, subspace: &Subspace) -> f64 {
        subspace.slot.iter().map(|&s| self.basis.peak(s)).product()
    }

    /// Per subspace, its largest `|surplus|` times its largest basis value:
    /// a bound on its share of `|f|` anywhere (one basis function per
    /// subspace is non-zero at a point).
    pub(crate) fn subspace_bounds(&self) -> Vec<f64> {
        self.subspaces
            .iter()
            .map(|s| {
                let largest = self.coefficients[s.offset..s.offset + s.num_points()]
                    .iter()
                    .fold(0.0f64, |m, c| m.max(c.abs()));
                largest * self.peak(s)
            })
            .collect()
    }

    /// A bound on `|f|` anywhere: the sum of [`RegularGrid::subspace_bounds`].
    /// A scale for tolerances relative to the data.
    pub fn magnitude_bound(&self) -> f64 {
        self.subspace_bounds().iter().sum()
    }

    /// The interpolant at `x`: the sum over subspaces of the one basis
    /// function whose support contains `x`, times its surplus. Zero outside
    /// the unit cube.
    pub fn evaluate(&self, x: [f64; DIM]) -> f64 {
        if x.iter().any(|c| !(0.0..=1.0).contains(c)) {
            return 0.0;
        }
        let (value, packed) = self.values(x);
        // sum over (s0, s1) of phi0 phi1 * (sum over s2 of phi2 * surplus):
        // one multiply-add and one load per subspace in the inner loop.
        let mut sum = 0.0;
        for row in &self.eval_rows {
            let [s0, s1] = row.slot.map(|s| s as usize);
            let outer = value[0][s0] * value[1][s1];
            if outer == 0.0 {
                continue;
            }
            let base = packed[0][s0] | packed[1][s1] << row.shift[0];
            let shift = row.shift[1];
            let offsets = &self.eval_offsets[row.start as usize..(row.start + row.len) as usize];
            let mut inner = 0.0;
            for (s2, &offset) in (row.first as usize..).zip(offsets) {
                inner += value[2][s2] * self.coefficients[offset + (base | packed[2][s2] << shift)];
            }
            sum += outer * inner;
        }
        sum
    }

    /// [`RegularGrid::evaluate`] at every point, split into contiguous
    /// chunks over `threads` threads; the values are those of pointwise
    /// evaluation, bit for bit, in the order of `points`.
    pub fn evaluate_batch(&self, points: &[[f64; DIM]], threads: usize) -> Vec<f64> {
        let chunk = points.len().div_ceil(threads.max(1)).max(1);
        let mut values = vec![0.0; points.len()];
        std::thread::scope(|scope| {
            for (xs, out) in points.chunks(chunk).zip(values.chunks_mut(chunk)) {
                scope.spawn(move || {
                    for (x, v) in xs.iter().zip(out) {
                        *v = self.evaluate(*x);
                    }
                });
            }
        });
        values
    }

    /// The value and the gradient at `x`. The interpolant is piecewise
    /// (multi)linear, so the gradient jumps across grid planes; on a plane
    /// `x_j = k 2^-l` its component `j` is the limit from the `+x_j` side
    /// (from the `-x_j` side on the face `x_j = 1`). Outside the unit cube
    /// both are 0.
    pub fn evaluate_with_gradient(&self, x: [f64; DIM]) -> (f64, [f64; DIM]) {
        if x.iter().any(|c| !(0.0..=1.0).contains(c)) {
            return (0.0, [0.0; DIM]);
        }
        let Factors {
            value: phi,
            slope,
            packed,
        } = self.factors(x);
        let (mut value, mut gradient) = (0.0, [0.0; DIM]);
        for subspace in &self.subspaces {
            let [s0, s1, s2] = subspace.slot.map(|s| s as usize);
            let (h0, h1, h2) = (phi[0][s0], phi[1][s1], phi[2][s2]);
            let [_, shift1, shift2] = subspace.shifts();
            let position = packed[0][s0] | packed[1][s1] << shift1 | packed[2][s2] << shift2;
            let surplus = self.coefficients[subspace.offset + position];
            value += h0 * h1 * h2 * surplus;
            gradient[0] += slope[0][s0] * h1 * h2 * surplus;
            gradient[1] += h0 * slope[1][s1] * h2 * surplus;
            gradient[2] += h0 * h1 * slope[2][s2] * surplus;
        }
        (value, gradient)
    }

    /// Per dimension and slot: the value and slope of the one function of
    /// the slot whose support holds `x_j`, and its packed index `k_j`.
    /// [`RegularGrid::factors`] without the slopes, for evaluation.
    #[allow(clippy::type_complexity)]
    fn values(&self, x: [f64; DIM]) -> ([[f64; SLOTS]; DIM], [[usize; SLOTS]; DIM]) {
        let (mut value, mut packed) = ([[0.0; SLOTS]; DIM], [[0; SLOTS]; DIM]);
        let n = self.level;
        for (j, &xj) in x.iter().enumerate() {
            if self.basis == Basis::Linear {
                // The paper's basis, on the hot path: every level's hat
                // from one finest-cell index, k_l = cell >> (n - l + 1)
                // (what `hat` computes level by level).
                let cell = ((xj * (1u64 << n) as f64) as usize).min((1 << n) - 1);
                for l in 1..=n {
                    let k = cell >> (n - l + 1);
                    let offset = xj * (1u64 << l) as f64 - (2 * k + 1) as f64;
                    value[j][l as usize] = (1.0 - offset.abs()).max(0.0);
                    packed[j][l as usize] = k;
                }
                continue;
            }
            for slot in 1..=n as u8 {
                let factor = self.basis.factor(slot, xj);
                (value[j][slot as usize], packed[j][slot as usize]) = (factor.value, factor.packed);
            }
            if self.basis.has_boundary_points() {
                for slot in [LEFT, RIGHT] {
                    value[j][slot as usize] = self.basis.factor(slot, xj).value;
                }
            }
        }
        (value, packed)
    }

    fn factors(&self, x: [f64; DIM]) -> Factors {
        let mut factors = Factors {
            value: [[0.0; SLOTS]; DIM],
            slope: [[0.0; SLOTS]; DIM],
            packed: [[0; SLOTS]; DIM],
        };
        let mut set = |j: usize, slot: u8, factor: Factor| {
            let s = slot as usize;
            factors.value[j][s] = factor.value;
            factors.slope[j][s] = factor.slope;
            factors.packed[j][s] = factor.packed;
        };
        for (j, &xj) in x.iter().enumerate() {
            match self.basis {
                // The paper's basis, on the hot path: hats only.
                Basis::Linear => {
                    for l in 1..=self.level {
                        set(j, l as u8, hat(l, xj));
                    }
                }
                basis => {
                    for slot in basis.slots(self.level) {
                        set(j, slot, basis.factor(slot, xj));
                    }
                }
            }
        }
        factors
    }
}

fn check_level(level: u32) -> Result<(), GridError> {
    if (1..=MAX_LEVEL).contains(&level) {
        Ok(())
    } else {
        Err(GridError::LevelOutOfRange {
            level,
            max: MAX_LEVEL,
        })
    }
}

/// `value`, or the error naming `point` if it is NaN or infinite.
fn finite(point: GridPoint, value: f64) -> Result<f64, GridError> {
    if value.is_finite() {
        return Ok(value);
    }
    Err(GridError::NonFiniteValue {
        x: point.coordinates(),
        level: point.level,
        index: point.index,
        value,
    })
}

#[cfg(test)]
mod tests;
