//! The interpolant along a ray, exactly: a piecewise cubic polynomial.
//!
//! Along `x(s) = o + s d` every basis function of subspace `l` is a product
//! of three hats, each linear in `s` between consecutive crossings of the
//! dyadic planes `x_j = k 2^-n` (`n` the grid's level). So between two
//! crossings the interpolant is a cubic, and [`RaySegments`] yields those
//! cubics one segment at a time.
//!
//! Crossing a plane `x_j = k 2^-n` whose level is exactly `L` (`k 2^(L-n)`
//! odd) changes only the subspaces with `l_j >= L`: for `l_j = L` the plane
//! is the hat's peak (its slope flips), for `l_j > L` it is the boundary of
//! two supports (the basis function, and with it the surplus, changes; the
//! hat is zero there). Both changes vanish at the crossing, so each adds
//! `u * (quadratic)` to the segment's cubic, where `u` is the distance past
//! the crossing: about `sum_L 2^(L-1) #{l : l_j >= L}` updates per dimension
//! across the cube instead of one basis function per subspace per sample.
//!
//! Numerics: each cubic is kept in the local coordinate `u = s - start` of
//! its segment (a Taylor shift moves it on), the ray is re-based at its
//! entry so `s` stays small even for a far camera, each hat is anchored
//! where it began (exactly 0 or 1 at a crossing; at the entry, from the
//! integer cell index plus the offset inside one finest cell, so no
//! cancellation at fine levels), and the cubic is recomputed from scratch
//! every [`REFRESH_CROSSINGS`] crossings so that rounding cannot drift.
//! With [`RayTables`] that leave subspaces out, a dimension is walked at the
//! resolution of its finest kept level.

use crate::basis::{slot_level, Basis, LEFT, RIGHT, SLOTS};
use crate::regular::{RegularGrid, Subspace, DIM};
use crate::AdaptiveGrid;

pub mod cells;
mod level_set;
mod local;
pub use level_set::{Crossing, LevelCrossings};
pub use local::{
    LineTolerance, LocalOptions, LocalTables, LocalWalk, Tolerance, ADDITIVE_SHARE,
    DEFAULT_MIN_DEPTH,
};

/// Crossings between two full recomputations of the current cubic.
pub const REFRESH_CROSSINGS: u32 = 128;

/// One piece of the interpolant along a ray: for `s` in
/// `[start, start + length]`, `f(x(s)) = c[0] + c[1] u + c[2] u^2 + c[3] u^3`
/// with `u = s - start`. The length is kept apart from the start because a
/// far camera makes `start` large: `end - start` would lose digits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    pub start: f64,
    pub length: f64,
    pub cubic: [f64; 4],
}

impl Segment {
    pub fn end(&self) -> f64 {
        self.start + self.length
    }

    /// The value at local coordinate `u` (`0 <= u <= len`).
    pub fn value_at(&self, u: f64) -> f64 {
        let c = &self.cubic;
        c[0] + u * (c[1] + u * (c[2] + u * c[3]))
    }

    /// `d f / d s` at local coordinate `u`.
    pub fn derivative_at(&self, u: f64) -> f64 {
        let c = &self.cubic;
        c[1] + u * (2.0 * c[2] + u * 3.0 * c[3])
    }

    /// The exact integral over the segment.
    pub fn integral(&self) -> f64 {
        let (c, h) = (&self.cubic, self.length);
        h * (c[0] + h * (c[1] / 2.0 + h * (c[2] / 3.0 + h * c[3] / 4.0)))
    }

    /// The exact maximum over the segment: the larger end, or an interior
    /// root of the derivative.
    pub fn max(&self) -> f64 {
        self.range().1
    }

    /// The larger of `best` and the segment's maximum, without the
    /// derivative's roots where a cheap bound says the segment cannot beat
    /// `best`: each term `c_k u^k` is at most `max(c_k, 0) length^k` over
    /// the segment, so their sum bounds the cubic from above (a maximum
    /// intensity projection's running maximum rarely meets a segment above
    /// it once the ray has passed its brightest part).
    pub fn max_with(&self, best: f64) -> f64 {
        let [c0, c1, c2, c3] = self.cubic;
        let h = self.length;
        let above = c0 + h * (c1.max(0.0) + h * (c2.max(0.0) + h * c3.max(0.0)));
        if above <= best {
            best
        } else {
            best.max(self.max())
        }
    }

    /// The exact minimum and maximum over the segment.
    pub fn range(&self) -> (f64, f64) {
        let (a, b) = (self.value_at(0.0), self.value_at(self.length));
        let mut range = (a.min(b), a.max(b));
        for u in self.critical_points() {
            let v = self.value_at(u);
            range = (range.0.min(v), range.1.max(v));
        }
        range
    }

    /// The roots of the derivative inside `(0, length)`, ascending: between
    /// two consecutive ones (and the ends) the cubic is monotone.
    pub fn critical_points(&self) -> impl Iterator<Item = f64> {
        let [_, c1, c2, c3] = self.cubic;
        let mut roots = quadratic_roots(3.0 * c3, 2.0 * c2, c1);
        if roots[1] < roots[0] {
            roots.swap(0, 1);
        }
        let length = self.length;
        roots.into_iter().filter(move |&u| u > 0.0 && u < length)
    }
}

/// Real roots of `a u^2 + b u + c` (degenerate cases included), by the
/// cancellation-free formula; NaN fills the places of missing roots, so
/// that the per-segment callers allocate nothing.
///
/// Coefficients far from 1 (beyond `2^±500`, where `b^2` would overflow
/// or underflow: a volume of values near 1e300 or 1e-300) are first scaled
/// by a power of two, which changes neither the roots nor any bit of the
/// arithmetic.
fn quadratic_roots(a: f64, b: f64, c: f64) -> [f64; 2] {
    const NONE: f64 = f64::NAN;
    let largest = a.abs().max(b.abs()).max(c.abs());
    if largest > 0.0
        && largest.is_finite()
        && !(0.5f64.powi(500)..2f64.powi(500)).contains(&largest)
    {
        let e = largest.log2().floor() as i32;
        // In two factors: 2^-e alone can overflow for subnormal inputs.
        let (half, rest) = (2f64.powi(-e / 2), 2f64.powi(-e - (-e / 2)));
        return quadratic_roots(a * half * rest, b * half * rest, c * half * rest);
    }
    if a == 0.0 {
        return [if b == 0.0 { NONE } else { -c / b }, NONE];
    }
    let discriminant = b * b - 4.0 * a * c;
    if discriminant < 0.0 {
        return [NONE; 2];
    }
    let q = -0.5 * (b + b.signum() * discriminant.sqrt());
    if q == 0.0 {
        return [0.0, NONE];
    }
    [q / a, c / q]
}

/// What a crossing needs of one subspace, inline: its slots, where its
/// surpluses start, and the shifts of its packed index.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Term {
    offset: usize,
    slot: [u8; DIM],
    /// Bit positions of dimensions 1 and 2 in the packed index.
    shift: [u8; 2],
}

impl Term {
    /// The level along `j` (0 in a boundary slot).
    fn level(&self, j: usize) -> u32 {
        slot_level(self.slot[j])
    }

    fn new(subspace: &Subspace) -> Self {
        let [_, b1, b2] = subspace.shifts();
        Self {
            offset: subspace.offset,
            slot: subspace.slot,
            shift: [b1 as u8, b2 as u8],
        }
    }

    /// Position inside the subspace of the basis function with packed
    /// indices `index`.
    fn local(&self, index: [usize; DIM]) -> usize {
        index[0] | index[1] << self.shift[0] | index[2] << self.shift[1]
    }
}

/// Where a walk reads surpluses: a regular grid's compact layout (a term's
/// offset plus its packed index), or an adaptive grid's subspaces (a term's
/// offset is its subspace's number; a missing point has surplus 0).
#[derive(Clone, Copy, Debug)]
pub(crate) enum Surpluses<'g> {
    Compact(&'g [f64]),
    Adaptive(&'g AdaptiveGrid),
    /// An adaptive grid whose fuller subspaces also have dense copies.
    Dense(&'g DenseSurpluses, &'g AdaptiveGrid),
}

/// Dense copies of an adaptive grid's fuller subspaces
/// ([`AdaptiveGrid::dense_surpluses`]).
#[derive(Clone, Debug, Default)]
pub(crate) struct DenseSurpluses {
    pub(crate) values: Vec<f64>,
    /// Per subspace present, the start of its copy, `usize::MAX` if none.
    pub(crate) offsets: Vec<usize>,
}

impl DenseSurpluses {
    #[inline]
    fn get(&self, grid: &AdaptiveGrid, subspace: usize, local: usize) -> f64 {
        match self.offsets[subspace] {
            usize::MAX => grid.surplus_in(subspace, local),
            start => self.values[start + local],
        }
    }
}

/// Which subspaces a walk keeps, as positions in a list of [`Term`]s,
/// arranged for it: every kept subspace, and per dimension the kept
/// subspaces ordered by `l_j` from finest to coarsest, so that "every
/// subspace with `l_j >= L`" is a prefix. With some subspaces left out, a
/// dimension's finest kept level can drop below the grid's, and the walk
/// then crosses only the planes of that coarser resolution. Positions are
/// `u16` (a grid has fewer than `(MAX_LEVEL + 2)^3` subspaces), so the
/// local tables of many bricks stay small.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Kept {
    all: Vec<u16>,
    by_level: [Vec<u16>; DIM],
    /// `prefix[j][L]`: how many kept subspaces have `l_j >= L`.
    prefix: [Vec<u16>; DIM],
    /// Per dimension, the finest kept level (0 if nothing is kept).
    finest: [u32; DIM],
    /// Whether a kept subspace has a boundary slot (level 0).
    boundary: bool,
}

impl Kept {
    /// The terms at `kept` (positions in `terms`, in the order refreshes
    /// add them up).
    pub(crate) fn new(terms: &[Term], kept: Vec<u16>) -> Self {
        let level = |t: u16, j: usize| terms[t as usize].level(j);
        let finest = std::array::from_fn(|j| kept.iter().map(|&t| level(t, j)).max().unwrap_or(0));
        let prefix: [Vec<u16>; DIM] = std::array::from_fn(|j| {
            let mut prefix = vec![0u16; finest[j] as usize + 2];
            for &t in &kept {
                prefix[level(t, j) as usize] += 1;
            }
            for l in (0..=finest[j] as usize).rev() {
                prefix[l] += prefix[l + 1];
            }
            prefix
        });
        // Finest first, in `kept`'s order within a level: a counting sort.
        let by_level = std::array::from_fn(|j| {
            let mut next: Vec<u16> = prefix[j][1..].to_vec();
            let mut order = vec![0; kept.len()];
            for &t in &kept {
                let slot = &mut next[level(t, j) as usize];
                order[*slot as usize] = t;
                *slot += 1;
            }
            order
        });
        Self {
            boundary: kept.iter().any(|&t| (0..DIM).any(|j| level(t, j) == 0)),
            all: kept,
            by_level,
            prefix,
            finest,
        }
    }

    pub(crate) fn len(&self) -> usize {
        self.all.len()
    }

    /// Bytes on the heap.
    pub(crate) fn heap_bytes(&self) -> usize {
        2 * (self.all.len() * (1 + DIM) + self.prefix.iter().map(Vec::len).sum::<usize>())
    }
}

/// The subspaces a walk uses over the whole cube ([`Kept`] of one list of
/// terms), and the bound that leaving the others out costs.
#[derive(Clone, Debug)]
pub struct RayTables {
    terms: Vec<Term>,
    kept: Kept,
    /// Bound on `|f - f_kept|` anywhere: the sum over left-out subspaces of
    /// their largest surplus (one basis function per subspace is nonzero at
    /// a point, and it is at most 1).
    bound: f64,
}

/// One [`Term`] per subspace, in the grid's order.
pub(crate) fn terms_of(subspaces: &[Subspace]) -> Vec<Term> {
    subspaces.iter().map(Term::new).collect()
}

impl RayTables {
    pub(crate) fn new(subspaces: &[Subspace], keep: impl Fn(usize) -> bool, bound: f64) -> Self {
        let terms = terms_of(subspaces);
        let kept = (0..subspaces.len())
            .filter(|&s| keep(s))
            .map(|s| s as u16)
            .collect();
        Self {
            kept: Kept::new(&terms, kept),
            terms,
            bound,
        }
    }

    /// Bound on the difference between the kept and the full interpolant.
    pub fn error_bound(&self) -> f64 {
        self.bound
    }

    pub fn kept_subspaces(&self) -> usize {
        self.kept.len()
    }

    /// Per dimension, the finest level a walk resolves.
    pub fn finest_levels(&self) -> [u32; DIM] {
        self.kept.finest
    }

    /// Tables that leave out the subspaces with the smallest `bounds`
    /// (each a bound on the subspace's share of `|f|`), as many as keep
    /// their sum within `tolerance`.
    pub(crate) fn within(subspaces: &[Subspace], bounds: &[f64], tolerance: f64) -> Self {
        let mut by_size: Vec<usize> = (0..bounds.len()).collect();
        by_size.sort_by(|&a, &b| bounds[a].total_cmp(&bounds[b]));
        let mut left_out = vec![false; bounds.len()];
        let mut bound = 0.0;
        for s in by_size {
            if bound + bounds[s] > tolerance.max(0.0) {
                break;
            }
            bound += bounds[s];
            left_out[s] = true;
        }
        RayTables::new(subspaces, |s| !left_out[s], bound)
    }
}

impl RegularGrid {
    /// Tables that leave out the subspaces with the smallest surpluses, as
    /// many as keep the sum of their largest surpluses within `tolerance`:
    /// the walk then differs from the full interpolant by at most that sum
    /// ([`RayTables::error_bound`]) at every point, and an X-ray integral by
    /// at most the chord length times it. `tolerance = 0` leaves out only
    /// subspaces whose surpluses are all zero.
    pub fn ray_tables(&self, tolerance: f64) -> RayTables {
        RayTables::within(self.subspaces(), &self.subspace_bounds(), tolerance)
    }
}

impl AdaptiveGrid {
    /// As [`RegularGrid::ray_tables`]: the subspaces present, less the
    /// smallest ones within `tolerance`.
    pub fn ray_tables(&self, tolerance: f64) -> RayTables {
        let (subspaces, bounds) = self.subspace_bounds();
        RayTables::within(&subspaces, &bounds, tolerance)
    }

    /// As [`RegularGrid::ray_segments_with`], on the adaptive grid that
    /// made `tables` ([`AdaptiveGrid::ray_tables`]). A dimension is walked
    /// at the resolution of its finest level.
    pub fn ray_segments_with<'g>(
        &'g self,
        tables: &'g RayTables,
        origin: [f64; DIM],
        direction: [f64; DIM],
        enter: f64,
        leave: f64,
    ) -> RaySegments<'g> {
        let surpluses = Surpluses::Adaptive(self);
        RaySegments::new(
            self.basis(),
            surpluses,
            (&tables.terms, &tables.kept),
            origin,
            direction,
            [enter, leave],
            Vec::new(),
        )
    }
}

/// A linear factor on the current segment: value at the segment's start
/// and slope in `s`.
#[derive(Clone, Copy, Debug, Default)]
struct Linear {
    value: f64,
    slope: f64,
}

/// The hat of one level in one dimension on the current stretch of the ray:
/// `value + slope (s - anchor)`, exact at its anchor (the crossing where it
/// began: 0 at a support boundary, 1 at a peak), and the packed index of its
/// basis function. It changes only when the ray crosses a plane of its
/// dimension whose level is at most its own.
#[derive(Clone, Copy, Debug, Default)]
struct Piece {
    anchor: f64,
    value: f64,
    slope: f64,
    index: usize,
}

impl Piece {
    fn at(&self, s: f64) -> Linear {
        Linear {
            value: self.value + self.slope * (s - self.anchor),
            slope: self.slope,
        }
    }
}

/// Per-dimension state of the walk.
#[derive(Clone, Copy, Debug)]
struct Axis {
    /// Index of the finest cell (width `2^-n`) the segment lies in.
    cell: i64,
    /// +1 or -1 along the ray, 0 if the ray is parallel to the planes.
    step: i64,
    /// Ray parameter (re-based) of the next plane crossing.
    next: f64,
}

/// The exact cubic segments of a grid's interpolant along a ray; see the
/// module documentation.
pub struct RaySegments<'g> {
    basis: Basis,
    surpluses: Surpluses<'g>,
    terms: &'g [Term],
    kept: &'g Kept,
    /// The ray re-based at its entry: `x(s') = origin + s' direction`.
    origin: [f64; DIM],
    direction: [f64; DIM],
    /// `2^-n / d_j`: the ray parameter per finest cell along `j`, signed.
    per_cell: [f64; DIM],
    entry: f64,
    /// Re-based parameters of the current segment's start and the exit.
    start: f64,
    leave: f64,
    axes: [Axis; DIM],
    cubic: [f64; 4],
    /// Per dimension and slot, the current function's factor.
    pieces: [[Piece; SLOTS]; DIM],
    /// `2^l d_j`: a level-`l` hat's slope along the ray on its rising half.
    speed: [[f64; SLOTS]; DIM],
    /// At a crossing, the index and slope each changed slot had before it.
    old: [(usize, f64); SLOTS],
    /// Per term, the surplus of its current basis function (set by the
    /// refresh, kept by the crossings): a crossing that bends a hat needs
    /// no look-up, one that moves to the next function needs one, not two.
    alphas: Vec<f64>,
    since_refresh: u32,
    work: u64,
    /// Of `work`, the terms computed by refreshes.
    refreshed: u64,
    done: bool,
}

impl RegularGrid {
    /// The segments of the interpolant along `origin + s direction` for `s`
    /// in `[enter, leave]`, which must lie inside the unit cube (clip first).
    /// An empty or inverted interval yields nothing.
    pub fn ray_segments(
        &self,
        origin: [f64; DIM],
        direction: [f64; DIM],
        enter: f64,
        leave: f64,
    ) -> RaySegments<'_> {
        self.ray_segments_with(&self.all_subspaces, origin, direction, enter, leave)
    }

    /// As [`RegularGrid::ray_segments`], walking only the subspaces `tables`
    /// keeps (made by [`RegularGrid::ray_tables`] of this grid).
    pub fn ray_segments_with<'g>(
        &'g self,
        tables: &'g RayTables,
        origin: [f64; DIM],
        direction: [f64; DIM],
        enter: f64,
        leave: f64,
    ) -> RaySegments<'g> {
        let surpluses = Surpluses::Compact(self.coefficients());
        RaySegments::new(
            self.basis(),
            surpluses,
            (&tables.terms, &tables.kept),
            origin,
            direction,
            [enter, leave],
            Vec::new(),
        )
    }
}

impl<'g> RaySegments<'g> {
    /// The walk over what `kept` keeps of `terms`, from `enter` to `leave`;
    /// `alphas` is scratch memory for its per-term surpluses (empty, or
    /// [`RaySegments::into_scratch`] of an earlier walk).
    pub(crate) fn new(
        basis: Basis,
        surpluses: Surpluses<'g>,
        (terms, kept): (&'g [Term], &'g Kept),
        origin: [f64; DIM],
        direction: [f64; DIM],
        [enter, leave]: [f64; 2],
        mut alphas: Vec<f64>,
    ) -> Self {
        alphas.resize(terms.len(), 0.0);
        let based: [f64; DIM] = std::array::from_fn(|j| origin[j] + enter * direction[j]);
        let mut walk = RaySegments {
            basis,
            surpluses,
            terms,
            kept,
            origin: based,
            direction,
            per_cell: std::array::from_fn(|j| {
                1.0 / ((1u64 << kept.finest[j]) as f64 * direction[j])
            }),
            entry: enter,
            start: 0.0,
            leave: leave - enter,
            axes: [Axis {
                cell: 0,
                step: 0,
                next: f64::INFINITY,
            }; DIM],
            cubic: [0.0; 4],
            pieces: [[Piece::default(); SLOTS]; DIM],
            speed: std::array::from_fn(|j| {
                std::array::from_fn(|l| (1u64 << l.min(63)) as f64 * direction[j])
            }),
            old: [(0, 0.0); SLOTS],
            alphas,
            since_refresh: 0,
            work: 0,
            refreshed: 0,
            // Also done for NaN bounds.
            done: leave.partial_cmp(&enter) != Some(std::cmp::Ordering::Greater),
        };
        if !walk.done {
            for j in 0..DIM {
                walk.start_axis(j);
            }
            walk.refresh();
        }
        walk
    }

    /// The walk's scratch memory, for the next [`RaySegments::new`].
    pub(crate) fn into_scratch(self) -> Vec<f64> {
        self.alphas
    }
}

impl RaySegments<'_> {
    /// Subspace terms computed so far (full recomputations count every
    /// subspace, crossings the changed ones): the walk's deterministic cost.
    pub fn work(&self) -> u64 {
        self.work
    }

    /// Of [`RaySegments::work`], the terms computed by full recomputations
    /// (at the start and every [`REFRESH_CROSSINGS`]).
    pub fn refreshed(&self) -> u64 {
        self.refreshed
    }

    /// The finest level resolved along `j`.
    fn finest(&self, j: usize) -> u32 {
        self.kept.finest[j]
    }

    /// The cell the ray starts in along `j` and every slot's factor there,
    /// from the cell index and the offset inside the finest cell.
    fn start_axis(&mut self, j: usize) {
        let n = self.finest(j);
        let cells = 1i64 << n;
        let scaled = (self.origin[j] * cells as f64).clamp(0.0, cells as f64);
        let step = (self.direction[j] > 0.0) as i64 - (self.direction[j] < 0.0) as i64;
        let floor = scaled.floor();
        // On a plane, take the cell the ray moves into.
        let cell = if step < 0 && floor == scaled {
            floor as i64 - 1
        } else {
            floor as i64
        }
        .clamp(0, cells - 1);
        self.axes[j] = Axis {
            cell,
            step,
            next: f64::INFINITY,
        };
        self.axes[j].next = self.next_crossing(j);
        // Offset inside the finest cell, in units of the cell: [0, 1].
        let offset = (scaled - cell as f64).clamp(0.0, 1.0);
        let basis = self.basis;
        for l in 1..=n {
            let shift = n - l + 1;
            let k = cell >> shift;
            let cells_per_half = (1u64 << (n - l)) as f64;
            let rising = self.rising(j, cell, l);
            let hat = if rising {
                ((cell - (k << shift)) as f64 + offset) / cells_per_half
            } else {
                ((((k + 1) << shift) - cell) as f64 - offset) / cells_per_half
            };
            let slot = l as u8;
            let value = match basis {
                Basis::ModLinear if l == 1 => 1.0,
                // On the half facing the boundary, 2 - hat.
                _ if basis.extrapolates(slot, k as usize) && rising == (k == 0) => 2.0 - hat,
                _ => hat,
            };
            self.pieces[j][slot as usize] = self.piece(j, slot, cell, 0.0, value);
        }
        if self.kept.boundary {
            let x = self.origin[j].clamp(0.0, 1.0);
            self.pieces[j][LEFT as usize] = self.piece(j, LEFT, cell, 0.0, 1.0 - x);
            self.pieces[j][RIGHT as usize] = self.piece(j, RIGHT, cell, 0.0, x);
        }
    }

    /// Is `cell` of dimension `j` in the rising (left) half of its level-`l` hat?
    fn rising(&self, j: usize, cell: i64, l: u32) -> bool {
        (cell >> (self.finest(j) - l)) & 1 == 0
    }

    /// The factor of `slot` along `j` in `cell`, with `value` at `anchor`.
    fn piece(&self, j: usize, slot: u8, cell: i64, anchor: f64, value: f64) -> Piece {
        let l = slot_level(slot);
        let index = match l {
            0 => 0,
            _ => (cell >> (self.finest(j) - l + 1)) as usize,
        };
        let rising = l > 0 && self.rising(j, cell, l);
        let slope = match self.basis {
            // Hats: +-2^l along x, so +-2^l d_j along the ray.
            Basis::Linear | Basis::LinearBoundary if l > 0 => {
                let speed = self.speed[j][slot as usize];
                if rising {
                    speed
                } else {
                    -speed
                }
            }
            basis => basis.slope(slot, index, rising) * self.direction[j],
        };
        Piece {
            anchor,
            value,
            slope,
            index,
        }
    }

    /// Re-based parameter where the ray leaves the current cell along `j`.
    fn next_crossing(&self, j: usize) -> f64 {
        let axis = &self.axes[j];
        if axis.step == 0 {
            return f64::INFINITY;
        }
        let plane = axis.cell + (axis.step > 0) as i64;
        let cells = (1u64 << self.finest(j)) as f64;
        (plane as f64 - self.origin[j] * cells) * self.per_cell[j]
    }

    fn indices(&self, term: &Term) -> [usize; DIM] {
        std::array::from_fn(|j| self.pieces[j][term.slot[j] as usize].index)
    }

    /// The current segment's cubic from scratch: every subspace's basis
    /// function, a product of three linear factors, times its surplus.
    fn refresh(&mut self) {
        // One loop per storage, so the hot loops do not branch on it.
        match self.surpluses {
            Surpluses::Compact(c) => self.refresh_with(|t, i| c[t.offset + t.local(i)]),
            Surpluses::Adaptive(g) => self.refresh_with(|t, i| g.surplus_in(t.offset, t.local(i))),
            Surpluses::Dense(d, g) => self.refresh_with(|t, i| d.get(g, t.offset, t.local(i))),
        }
    }

    fn refresh_with(&mut self, surplus: impl Fn(&Term, [usize; DIM]) -> f64) {
        let mut cubic = [0.0; 4];
        for &t in &self.kept.all {
            let term = &self.terms[t as usize];
            let [a, b, c] =
                std::array::from_fn(|j| self.pieces[j][term.slot[j] as usize].at(self.start));
            let q = quadratic(a, b);
            let alpha = surplus(term, self.indices(term));
            self.alphas[t as usize] = alpha;
            cubic[0] += alpha * q[0] * c.value;
            cubic[1] += alpha * (q[0] * c.slope + q[1] * c.value);
            cubic[2] += alpha * (q[1] * c.slope + q[2] * c.value);
            cubic[3] += alpha * q[2] * c.slope;
        }
        self.cubic = cubic;
        self.since_refresh = 0;
        self.work += self.kept.all.len() as u64;
        self.refreshed += self.kept.all.len() as u64;
    }

    /// Moves the cubic's origin forward by `delta` (a Taylor shift).
    fn shift(&mut self, delta: f64) {
        let [c0, c1, c2, c3] = self.cubic;
        self.cubic = [
            c0 + delta * (c1 + delta * (c2 + delta * c3)),
            c1 + delta * (2.0 * c2 + delta * 3.0 * c3),
            c2 + delta * 3.0 * c3,
            c3,
        ];
    }

    /// Crosses the next plane along `j` at re-based `s`: moves the cell,
    /// starts the new hats of levels `>= L`, and adds the change of every
    /// subspace with `l_j >= L`.
    fn cross(&mut self, j: usize, s: f64) {
        let n = self.finest(j);
        let axis = self.axes[j];
        let plane = axis.cell + (axis.step > 0) as i64;
        let plane_level = n - plane.trailing_zeros();
        let cell = axis.cell + axis.step;
        self.axes[j].cell = cell;
        self.axes[j].next = self.next_crossing(j);
        // The factors of levels >= L start again: at 1 on the plane that is
        // their grid point (level L), at 0 where two supports meet (finer).
        for l in plane_level..=n {
            let slot = l as u8;
            let piece = &self.pieces[j][slot as usize];
            self.old[slot as usize] = (piece.index, piece.slope);
            let value = if l == plane_level { 1.0 } else { 0.0 };
            self.pieces[j][slot as usize] = self.piece(j, slot, cell, s, value);
        }
        self.shift(s - self.start);
        self.start = s;
        self.since_refresh += 1;
        if self.since_refresh >= REFRESH_CROSSINGS {
            self.refresh();
            return;
        }
        match self.surpluses {
            Surpluses::Compact(c) => {
                self.add_changes(j, s, plane_level, |t, i| c[t.offset + t.local(i)])
            }
            Surpluses::Adaptive(g) => {
                self.add_changes(j, s, plane_level, |t, i| g.surplus_in(t.offset, t.local(i)))
            }
            Surpluses::Dense(d, g) => {
                self.add_changes(j, s, plane_level, |t, i| d.get(g, t.offset, t.local(i)))
            }
        }
    }

    /// Adds to the cubic the change at the crossing of every subspace with
    /// `l_j >= plane_level`.
    fn add_changes(
        &mut self,
        j: usize,
        s: f64,
        plane_level: u32,
        surplus: impl Fn(&Term, [usize; DIM]) -> f64,
    ) {
        let (i1, i2) = match j {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        let (terms, kept) = (self.terms, self.kept);
        let changed = kept.prefix[j][plane_level as usize] as usize;
        self.work += changed as u64;
        let mut added = [0.0; 3];
        for &t in &kept.by_level[j][..changed] {
            let term = &terms[t as usize];
            // The factor along j is continuous at the crossing, so the
            // subspace's term changes by (new slope x new surplus - old
            // slope x old surplus) u times the other two factors.
            let slot = term.slot[j] as usize;
            let (old_index, old_slope) = self.old[slot];
            let piece = &self.pieces[j][slot];
            let old_alpha = self.alphas[t as usize];
            let weight = if old_index == piece.index {
                // Its grid point: the same function bends (hats) or not.
                (piece.slope - old_slope) * old_alpha
            } else {
                let alpha = surplus(term, self.indices(term));
                self.alphas[t as usize] = alpha;
                piece.slope * alpha - old_slope * old_alpha
            };
            let q = quadratic(
                self.pieces[i1][term.slot[i1] as usize].at(s),
                self.pieces[i2][term.slot[i2] as usize].at(s),
            );
            for (a, q) in added.iter_mut().zip(q) {
                *a += weight * q;
            }
        }
        for (c, a) in self.cubic[1..].iter_mut().zip(added) {
            *c += a;
        }
    }
}

/// `(a.value + a.slope u) (b.value + b.slope u)` as coefficients in `u`.
fn quadratic(a: Linear, b: Linear) -> [f64; 3] {
    [
        a.value * b.value,
        a.value * b.slope + a.slope * b.value,
        a.slope * b.slope,
    ]
}

impl Iterator for RaySegments<'_> {
    type Item = Segment;

    fn next(&mut self) -> Option<Segment> {
        if self.done {
            return None;
        }
        let (j, s) = (0..DIM)
            .map(|j| (j, self.axes[j].next))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .expect("three axes");
        let cells = 1i64 << self.finest(j);
        let next_cell = self.axes[j].cell + self.axes[j].step;
        // The last segment runs to the exit, also when rounding puts the
        // cube's boundary plane a hair before it.
        let last = s >= self.leave || !(0..cells).contains(&next_cell);
        let end = if last { self.leave } else { s }.max(self.start);
        let segment = Segment {
            start: self.entry + self.start,
            length: end - self.start,
            cubic: self.cubic,
        };
        if last {
            self.done = true;
        } else {
            self.cross(j, end);
        }
        Some(segment)
    }
}

#[cfg(test)]
pub(crate) mod tests;
