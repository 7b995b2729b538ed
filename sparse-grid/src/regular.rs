//! The regular sparse grid of level n with the interior linear basis, stored
//! without hashing: subspaces are laid out one after another and a point's
//! position is its subspace's offset plus its index packed in binary.

use crate::GridError;

pub const DIM: usize = 3;

/// The finest level supported: level 20 already holds 200 278 015 points
/// (1.6 GB of surpluses), more than any scene on one node should need.
pub const MAX_LEVEL: u32 = 20;

/// One hierarchical subspace `W_l`: all basis functions of level vector `l`,
/// `2^(|l|_1 - 3)` of them, stored at `offset..offset + num_points()`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Subspace {
    pub level: [u8; DIM],
    pub offset: usize,
}

impl Subspace {
    /// Number of basis functions: the product of `2^(l_j - 1)`.
    pub fn num_points(&self) -> usize {
        1usize << (self.level_sum() - DIM as u32)
    }

    fn level_sum(&self) -> u32 {
        self.level.iter().map(|&l| l as u32).sum()
    }

    /// Position inside the subspace of the point with odd indices `index`:
    /// `k_j = (i_j - 1) / 2` packed with `l_j - 1` bits per dimension.
    fn local_position(&self, index: [u32; DIM]) -> usize {
        let mut position = 0usize;
        let mut shift = 0u32;
        for (&i, &l) in index.iter().zip(&self.level) {
            position |= ((i as usize - 1) >> 1) << shift;
            shift += l as u32 - 1;
        }
        position
    }

    /// Inverse of [`Subspace::local_position`].
    fn index_at(&self, mut position: usize) -> [u32; DIM] {
        let mut index = [0u32; DIM];
        for (i, &l) in index.iter_mut().zip(&self.level) {
            let bits = l as u32 - 1;
            *i = 2 * (position & ((1 << bits) - 1)) as u32 + 1;
            position >>= bits;
        }
        index
    }
}

/// A grid point: level and odd index per dimension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GridPoint {
    pub level: [u8; DIM],
    pub index: [u32; DIM],
}

impl GridPoint {
    pub fn coordinates(&self) -> [f64; DIM] {
        std::array::from_fn(|j| self.index[j] as f64 / (1u64 << self.level[j]) as f64)
    }
}

/// A regular sparse grid with one coefficient per point: nodal values before
/// [`RegularGrid::hierarchize`], hierarchical surpluses after.
#[derive(Clone, Debug)]
pub struct RegularGrid {
    level: u32,
    subspaces: Vec<Subspace>,
    /// Dense table from a level vector to its subspace: `(n+1)^3` entries,
    /// `u32::MAX` where `|l|_1 > n + 2`. O(1) lookup, no hashing.
    subspace_of_level: Vec<u32>,
    coefficients: Vec<f64>,
    /// Every subspace, arranged for ray walks.
    pub(crate) all_subspaces: crate::ray::RayTables,
    /// Every subspace arranged for pointwise evaluation: rows of fixed
    /// `(l_0, l_1)`, each the offsets of `l_2 = 1, 2, ...` ([`EvalRow`]).
    eval_rows: Vec<EvalRow>,
    eval_offsets: Vec<usize>,
}

/// Hat tables of one point: see [`RegularGrid::hats`].
struct Hats {
    hat: [[f64; MAX_LEVEL as usize + 1]; DIM],
    slope: [[f64; MAX_LEVEL as usize + 1]; DIM],
    packed: [[usize; MAX_LEVEL as usize + 1]; DIM],
}

/// The subspaces `(l_0, l_1, 1..=len)`, whose offsets are
/// `eval_offsets[start..start + len]`: evaluation multiplies the first two
/// hats once per row.
#[derive(Clone, Copy, Debug)]
struct EvalRow {
    l0: u8,
    l1: u8,
    start: u32,
    len: u32,
}

impl RegularGrid {
    /// The grid of level `level` with every coefficient zero.
    pub fn new(level: u32) -> Result<Self, GridError> {
        if !(1..=MAX_LEVEL).contains(&level) {
            return Err(GridError::LevelOutOfRange {
                level,
                max: MAX_LEVEL,
            });
        }
        let n = level as usize;
        let mut subspaces = Vec::new();
        let mut subspace_of_level = vec![u32::MAX; (n + 1).pow(3)];
        let mut offset = 0usize;
        // Coarse subspaces first: |l|_1 = 3, 4, ..., n + 2.
        for level_sum in DIM..=n + 2 {
            for l0 in 1..=n {
                for l1 in 1..=n {
                    let Some(l2) = level_sum.checked_sub(l0 + l1) else {
                        continue;
                    };
                    if !(1..=n).contains(&l2) {
                        continue;
                    }
                    let subspace = Subspace {
                        level: [l0 as u8, l1 as u8, l2 as u8],
                        offset,
                    };
                    subspace_of_level[(l0 * (n + 1) + l1) * (n + 1) + l2] = subspaces.len() as u32;
                    offset += subspace.num_points();
                    subspaces.push(subspace);
                }
            }
        }
        let (mut eval_rows, mut eval_offsets) = (Vec::new(), Vec::new());
        for l0 in 1..=n {
            for l1 in 1..=n + 1 - l0 {
                let start = eval_offsets.len() as u32;
                for l2 in 1..=n + 2 - l0 - l1 {
                    let s = subspace_of_level[(l0 * (n + 1) + l1) * (n + 1) + l2];
                    eval_offsets.push(subspaces[s as usize].offset);
                }
                eval_rows.push(EvalRow {
                    l0: l0 as u8,
                    l1: l1 as u8,
                    start,
                    len: eval_offsets.len() as u32 - start,
                });
            }
        }
        Ok(Self {
            level,
            all_subspaces: crate::ray::RayTables::new(&subspaces, |_| true, 0.0),
            subspaces,
            subspace_of_level,
            coefficients: vec![0.0; offset],
            eval_rows,
            eval_offsets,
        })
    }

    /// Samples `f` at every grid point and hierarchizes. Refuses NaN and
    /// infinite samples, naming the point.
    pub fn from_function(level: u32, f: impl Fn([f64; DIM]) -> f64) -> Result<Self, GridError> {
        Self::from_function_with_progress(level, f, |_, _| {})
    }

    /// As [`RegularGrid::from_function`], calling `progress(done, total)`
    /// every 2^16 samples (for a progress bar on fine levels).
    pub fn from_function_with_progress(
        level: u32,
        f: impl Fn([f64; DIM]) -> f64,
        progress: impl Fn(usize, usize),
    ) -> Result<Self, GridError> {
        let mut grid = Self::new(level)?;
        let total = grid.coefficients.len();
        for position in 0..total {
            if position % (1 << 16) == 0 {
                progress(position, total);
            }
            let point = grid.point_at(position);
            let x = point.coordinates();
            let value = f(x);
            if !value.is_finite() {
                return Err(GridError::NonFiniteValue {
                    x,
                    level: point.level,
                    index: point.index,
                    value,
                });
            }
            grid.coefficients[position] = value;
        }
        progress(total, total);
        grid.hierarchize();
        Ok(grid)
    }

    /// The grid of `level` with these hierarchical surpluses (in the
    /// compact layout's order, as [`RegularGrid::coefficients`] gives them).
    pub fn from_surpluses(level: u32, surpluses: Vec<f64>) -> Result<Self, GridError> {
        let mut grid = Self::new(level)?;
        if surpluses.len() != grid.coefficients.len() {
            return Err(GridError::WrongValueCount {
                expected: grid.coefficients.len(),
                got: surpluses.len(),
            });
        }
        if let Some(position) = surpluses.iter().position(|v| !v.is_finite()) {
            let point = grid.point_at(position);
            return Err(GridError::NonFiniteValue {
                x: point.coordinates(),
                level: point.level,
                index: point.index,
                value: surpluses[position],
            });
        }
        grid.coefficients = surpluses;
        Ok(grid)
    }

    /// The number of points of the regular grid of `level`, without building
    /// it: `sum over k = 3..n+2 of C(k-1, 2) 2^(k-3)` (SG++'s `regular(n)`).
    pub fn points_at_level(level: u32) -> Result<usize, GridError> {
        if !(1..=MAX_LEVEL).contains(&level) {
            return Err(GridError::LevelOutOfRange {
                level,
                max: MAX_LEVEL,
            });
        }
        Ok((3..=level as usize + 2)
            .map(|k| (k - 1) * (k - 2) / 2 * (1 << (k - 3)))
            .sum())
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
            level: subspace.level,
            index: subspace.index_at(position - subspace.offset),
        }
    }

    fn subspace(&self, level: [u8; DIM]) -> Option<&Subspace> {
        let n = self.level as usize + 1;
        if level.iter().any(|&l| l as usize >= n || l == 0) {
            return None;
        }
        let key = (level[0] as usize * n + level[1] as usize) * n + level[2] as usize;
        match self.subspace_of_level[key] {
            u32::MAX => None,
            s => Some(&self.subspaces[s as usize]),
        }
    }

    /// Storage position of a point, or None if it is not in the grid.
    pub fn position_of(&self, point: GridPoint) -> Option<usize> {
        let subspace = self.subspace(point.level)?;
        let valid =
            (0..DIM).all(|j| point.index[j] % 2 == 1 && point.index[j] < 1 << point.level[j]);
        valid.then(|| subspace.offset + subspace.local_position(point.index))
    }

    /// The 1D hierarchical neighbour of `point` in dimension `j` on the side
    /// `step` (-1 left, +1 right): the coarser point at `x_j -+ 2^-l_j`, or
    /// None on the boundary, where the basis vanishes.
    fn neighbour(&self, point: GridPoint, j: usize, step: i64) -> Option<usize> {
        let i = point.index[j] as i64 + step;
        if i == 0 || i == 1 << point.level[j] {
            return None;
        }
        let zeros = (i as u32).trailing_zeros();
        let mut neighbour = point;
        neighbour.level[j] -= zeros as u8;
        neighbour.index[j] = (i as u32) >> zeros;
        self.position_of(neighbour)
    }

    /// Applies `u(x) += sign * (u(left) + u(right)) / 2` along every
    /// dimension. Visiting levels finest first (sign -1) keeps each point's
    /// 1D parents nodal when it is updated; coarsest first (sign +1) undoes it.
    fn transform(&mut self, sign: f64) {
        for j in 0..DIM {
            // Only l_j matters along dimension j: a point's 1D parents have a
            // strictly smaller l_j, so equal l_j never depend on each other.
            let mut by_level: Vec<usize> = (0..self.subspaces.len()).collect();
            by_level.sort_by_key(|&s| {
                let l = self.subspaces[s].level[j];
                if sign < 0.0 {
                    u8::MAX - l
                } else {
                    l
                }
            });
            for &s in &by_level {
                let subspace = self.subspaces[s];
                for local in 0..subspace.num_points() {
                    let point = GridPoint {
                        level: subspace.level,
                        index: subspace.index_at(local),
                    };
                    let parents: f64 = [-1, 1]
                        .into_iter()
                        .filter_map(|step| self.neighbour(point, j, step))
                        .map(|p| self.coefficients[p])
                        .sum();
                    self.coefficients[subspace.offset + local] += sign * 0.5 * parents;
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

    /// The interpolant at `x`: the sum over subspaces of the one basis
    /// function whose support contains `x`, times its surplus. Zero outside
    /// the unit cube (the basis vanishes on its boundary).
    /// A bound on `|f|` anywhere: the sum over subspaces of their largest
    /// surplus (at a point one basis function per subspace is nonzero, and
    /// it is at most 1). A scale for tolerances relative to the data.
    pub fn magnitude_bound(&self) -> f64 {
        self.subspaces
            .iter()
            .map(|s| {
                self.coefficients[s.offset..s.offset + s.num_points()]
                    .iter()
                    .fold(0.0f64, |m, c| m.max(c.abs()))
            })
            .sum()
    }

    pub fn evaluate(&self, x: [f64; DIM]) -> f64 {
        if x.iter().any(|c| !(0.0..=1.0).contains(c)) {
            return 0.0;
        }
        let Hats { hat, packed, .. } = self.hats(x);
        // sum over (l0, l1) of hat0 hat1 * (sum over l2 of hat2 * surplus):
        // one multiply-add and one load per subspace in the inner loop.
        let mut value = 0.0;
        for row in &self.eval_rows {
            let (l0, l1) = (row.l0 as usize, row.l1 as usize);
            let outer = hat[0][l0] * hat[1][l1];
            if outer == 0.0 {
                continue;
            }
            let base = packed[0][l0] | packed[1][l1] << (l0 - 1);
            let shift = l0 + l1 - 2;
            let offsets = &self.eval_offsets[row.start as usize..(row.start + row.len) as usize];
            let mut inner = 0.0;
            for (l2, &offset) in (1..).zip(offsets) {
                inner += hat[2][l2] * self.coefficients[offset + (base | packed[2][l2] << shift)];
            }
            value += outer * inner;
        }
        value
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
        let Hats { hat, slope, packed } = self.hats(x);
        let (mut value, mut gradient) = (0.0, [0.0; DIM]);
        for subspace in &self.subspaces {
            let [l0, l1, l2] = subspace.level.map(|l| l as usize);
            let (h0, h1, h2) = (hat[0][l0], hat[1][l1], hat[2][l2]);
            let position =
                packed[0][l0] | packed[1][l1] << (l0 - 1) | packed[2][l2] << (l0 + l1 - 2);
            let surplus = self.coefficients[subspace.offset + position];
            value += h0 * h1 * h2 * surplus;
            gradient[0] += slope[0][l0] * h1 * h2 * surplus;
            gradient[1] += h0 * slope[1][l1] * h2 * surplus;
            gradient[2] += h0 * h1 * slope[2][l2] * surplus;
        }
        (value, gradient)
    }

    /// Per dimension and level: the value and slope of the one hat of that
    /// level whose support holds `x_j`, and its packed index `k_j`.
    fn hats(&self, x: [f64; DIM]) -> Hats {
        let mut hats = Hats {
            hat: [[0.0; MAX_LEVEL as usize + 1]; DIM],
            slope: [[0.0; MAX_LEVEL as usize + 1]; DIM],
            packed: [[0; MAX_LEVEL as usize + 1]; DIM],
        };
        for (j, &xj) in x.iter().enumerate() {
            for l in 1..=self.level as usize {
                let scale = (1u64 << l) as f64;
                let scaled = xj * scale; // exact: a power of two
                let k = ((scaled * 0.5) as usize).min((1 << (l - 1)) - 1);
                let offset = scaled - (2 * k + 1) as f64;
                hats.hat[j][l] = (1.0 - offset.abs()).max(0.0);
                // k is the hat that holds x_j + 0 (x_j - 0 at x_j = 1), so
                // its slope there is the one-sided limit.
                hats.slope[j][l] = if offset < 0.0 { scale } else { -scale };
                hats.packed[j][l] = k;
            }
        }
        hats
    }
}

#[cfg(test)]
mod tests;
