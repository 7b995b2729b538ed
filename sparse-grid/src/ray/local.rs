//! Local subspace tables: the walk of [`super`] made local, so that a ray
//! costs what the detail it meets costs.
//!
//! The cube is cut into bricks by a k-d tree of dyadic boxes (each split
//! halves a box along one dimension). Per brick, every subspace with a
//! point whose support meets the brick has a *local bound*: its largest
//! `|surplus|` times its basis functions' peak there. One subspace's
//! functions have disjoint supports per dimension, so at any point of the
//! brick the subspace adds at most that much to the field. A tolerance
//! leaves out, per brick, the subspaces with the smallest local bounds
//! whose sum stays within it, so the walk differs from the full interpolant
//! by at most that sum at every point of the brick ([`LocalTables::error_bound`]).
//! A subspace with no point there (adaptive grids) or only zero surpluses
//! costs nothing in that brick, also at tolerance 0, which stays exact.
//! The bounds are stored per support cell, not per brick ([`entries`]): at
//! most a byte per grid point.
//!
//! Where the tree splits: a box is split along the dimension that lowers a
//! random ray's expected walk cost the most. For isotropic random lines
//! through a convex box of volume `V` and surface `S`, the mean extent of
//! a chord along every axis is `2V/S`, and a line that meets a box meets a
//! sub-box with probability `S_sub / S` (Cauchy-Crofton); so a subspace of
//! level `l_j` costs about `2V/S 2^l_j` updates per dimension, plus one
//! term in the refresh when a ray enters the brick. Boxes are split best
//! first (largest gain times `S`) until no split gains [`SPLIT_GAIN`] or the
//! bricks reach their budget. Every tree starts from a uniform grid of
//! `2^min_depth` bricks per side, because a tolerance (not known when the
//! tree is built) needs them even where every subspace is present, and so
//! does empty-space skipping (the blobs' iso-surfaces at level 8 walk 431
//! terms a ray with 16³ bricks, 2109 with 4³). The start's bricks see the
//! points merged per half-brick cell ([`merged`]); a brick split further
//! gets the points themselves.
//!
//! The walk ([`LocalWalk`]) goes from brick to brick along the ray; runs of
//! bricks that keep the same subspaces are walked as one, so where every
//! subspace is kept the walk is today's global one, bit for bit. Entering a
//! brick with other tables starts a fresh [`RaySegments`] there: the cubic
//! is recomputed from scratch (the same local coordinates and refresh as
//! the global walk), which costs one term per kept subspace. Where a brick
//! keeps dense detail, it may instead be a nodal brick ([`nodal`]): the
//! values of what it keeps at the nodes of its full grid, one cubic per
//! cell the ray crosses, a run of its own; made per selection by the first
//! walk, within [`LocalTables::set_nodal_budget`].

mod entries;
mod merged;
mod nodal;
mod select;

use entries::{BrickEntries, Entry};
use merged::Merged;
use nodal::NodalBricks;
pub use nodal::DEFAULT_NODAL_BUDGET;

use select::Selection;
pub use select::{LineTolerance, Tolerance, ADDITIVE_SHARE};

use super::cells::CellWalk;
use super::{terms_of, DenseSurpluses, Kept, RaySegments, Segment, Surpluses, Term};
use crate::basis::Basis;
use crate::{AdaptiveGrid, Grid, GridPoint, RegularGrid, Subspace, DIM, MAX_LEVEL};
use std::collections::{BinaryHeap, HashMap};

/// Bricks per side of the uniform start: `2^DEFAULT_MIN_DEPTH`.
pub const DEFAULT_MIN_DEPTH: u32 = 4;

/// A split is made only if it lowers the expected cost of a ray through
/// the box to this fraction or less.
pub const SPLIT_GAIN: f64 = 0.85;

/// Cost of a refresh per kept term, in units of a crossing's update.
const REFRESH_COST: f64 = 1.5;
/// Cost of crossing one plane, besides its updates.
const CROSSING_COST: f64 = 2.0;

/// An adaptive grid's subspaces at least this full get dense copies of
/// their surpluses, fullest first, up to [`DENSE_PER_POINT`] values per
/// grid point (measured on the MNI152 adaptive grid: 1 % and 16 make its
/// X-ray 3.4x faster than hashing everything, for 100 B a point).
pub const DENSE_FILL: f64 = 0.01;
/// At most this many dense surplus values per grid point.
pub const DENSE_PER_POINT: usize = 16;

/// Positions along a dimension in units of `2^-MAX_LEVEL`.
const UNIT: u32 = MAX_LEVEL;

/// Bounds are stored as `scale 2^(-code / 8)`, rounded up: one byte each.
const CODE_STEPS_PER_OCTAVE: f64 = 8.0;

/// A k-d tree node: a split of its box along `dim` at `mid` (children at
/// `next` and `next + 1`), or a leaf (`dim == LEAF`, `next` its number).
#[derive(Clone, Copy, Debug)]
struct Node {
    mid: f64,
    next: u32,
    dim: u8,
}

const LEAF: u8 = u8::MAX;

/// The local subspace tables of one grid: the tree, each brick's local
/// bounds, and what the current tolerance keeps in each brick.
#[derive(Clone, Debug)]
pub struct LocalTables {
    terms: Vec<Term>,
    nodes: Vec<Node>,
    /// Per brick, its box and the subspaces present there with their
    /// local bounds.
    entries: BrickEntries,
    /// Per brick, the sum of the local bounds of the terms finer than the
    /// brick in some dimension, and bounds on the interpolant's values
    /// there, computed when first needed ([`LocalTables::ensure_ranges`]).
    finer: Vec<f64>,
    ranges: std::sync::OnceLock<Vec<[f64; 2]>>,
    /// Decoding of entry codes: the largest bound of any point.
    scale: f64,
    /// What the current tolerance keeps ([`select`]).
    selection: std::sync::OnceLock<Selection>,
    basis: Basis,
    /// The most bricks a line can cross: one more than the tree's distinct
    /// split planes.
    crossings: usize,
    /// Of an adaptive grid: dense copies of its fuller subspaces.
    dense: DenseSurpluses,
    /// The current selection's nodal bricks ([`nodal`]), made by the first
    /// walk, within `nodal_budget` bytes.
    nodal: std::sync::OnceLock<NodalBricks>,
    /// The nodal bricks of the selection before, whose blocks the next
    /// build reuses where a brick keeps the same terms.
    nodal_previous: nodal::Previous,
    nodal_budget: usize,
    /// Whether every brick is a nodal candidate, whatever the cost model
    /// says (tests).
    nodal_everywhere: bool,
}

/// A grid's points as the build needs them: per point its term, the box
/// of its support (units of `2^-MAX_LEVEL`, open) and its bound.
struct Candidate {
    low: [u32; DIM],
    high: [u32; DIM],
    term: u16,
    bound: f64,
}

impl Candidate {
    fn new(term: u16, point: &GridPoint, bound: f64) -> Self {
        let mut low = [0; DIM];
        let mut high = [1 << UNIT; DIM];
        for j in 0..DIM {
            let (l, i) = (point.level[j] as u32, point.index[j]);
            // Level 0 (and modlinear's constant level 1) spans the cube.
            if l >= 1 {
                low[j] = (i - 1) << (UNIT - l);
                high[j] = (i + 1) << (UNIT - l);
            }
        }
        Self {
            low,
            high,
            term,
            bound,
        }
    }

    /// `k` of its support's side `2^-k` along `j`: the level of its
    /// support cell, `l_j - 1` (0 for functions over the whole cube).
    fn support_level(&self, j: usize) -> u32 {
        UNIT - (self.high[j] - self.low[j]).trailing_zeros()
    }
}

/// A brick while the tree is built.
struct Brick {
    low: [u32; DIM],
    high: [u32; DIM],
    /// `2^-level[j]` is the side along `j`.
    level: [u32; DIM],
    candidates: Vec<u32>,
    /// The terms present, with their local bounds, by term (set by
    /// [`Builder::best_split`]).
    present: Vec<(u16, f64)>,
    /// Whether `candidates` are merged ones (of the uniform start).
    merged: bool,
    node: u32,
}

/// The best split of a brick, ordered by its gain.
struct Split {
    gain: f64,
    brick: usize,
    dim: usize,
}

impl PartialEq for Split {
    fn eq(&self, other: &Self) -> bool {
        self.gain == other.gain
    }
}
impl Eq for Split {}
impl PartialOrd for Split {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Split {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.gain.total_cmp(&other.gain)
    }
}

/// What the build needs to know about a grid besides its candidates.
struct Builder {
    candidates: Vec<Candidate>,
    /// Those of the uniform start, merged.
    merged: Merged,
    /// Per dimension, the finest level of any point: no brick is split
    /// finer.
    finest: [u32; DIM],
    /// Per term, its [`WalkCost::weights`].
    weights: Vec<[f64; DIM]>,
    /// Scratch: per term, the largest bound seen in the current brick.
    largest: Vec<f64>,
    /// Scratch: per term, where in the current brick's halves it is
    /// present ([`PRESENT`]).
    halves_of: Vec<u8>,
    touched: Vec<u16>,
}

impl Builder {
    /// Expected walk cost of a random ray through a box with sides
    /// `2^-level` and `present` terms of walk cost `walk`, times the box's
    /// surface (so that costs of sub-boxes add up as the chance a ray meets
    /// them).
    fn weighted_cost(level: [u32; DIM], walk: &WalkCost, present: usize) -> f64 {
        let side = level.map(|l| (-(l as f64)).exp2());
        let surface = 2.0 * (side[0] * side[1] + side[1] * side[2] + side[0] * side[2]);
        let walk = walk.per_ray(level.map(|l| l as u8));
        (walk + REFRESH_COST * present as f64) * surface
    }

    /// The two halves of `brick` along `j`, with their candidates.
    fn halves(&self, brick: &Brick, j: usize) -> [Brick; 2] {
        let mid = (brick.low[j] + brick.high[j]) / 2;
        let mut level = brick.level;
        level[j] += 1;
        // A candidate's open support meets the brick (closed), so only
        // its side of `mid` along `j` decides which halves it meets.
        // Most candidates of a fine brick meet one half only.
        let capacity = brick.candidates.len() / 2 + 16;
        let (mut lower, mut upper) = (Vec::with_capacity(capacity), Vec::with_capacity(capacity));
        for &c in &brick.candidates {
            let candidate = &self.candidates[c as usize];
            if candidate.low[j] < mid {
                lower.push(c);
            }
            if candidate.high[j] > mid {
                upper.push(c);
            }
        }
        let (mut high, mut low) = (brick.high, brick.low);
        high[j] = mid;
        low[j] = mid;
        let half = |low, high, candidates| Brick {
            low,
            high,
            level,
            candidates,
            present: Vec::new(),
            merged: false,
            node: 0,
        };
        [half(brick.low, high, lower), half(low, brick.high, upper)]
    }

    /// The best split of `brick`, if one gains enough. One pass over its
    /// candidates finds its present terms with their bounds
    /// ([`Brick::present`]) and which terms each of the six halves would
    /// have, so that no half is built unless it is split.
    fn best_split(&mut self, index: usize, brick: &mut Brick) -> Option<Split> {
        let mid: [u32; DIM] = std::array::from_fn(|j| (brick.low[j] + brick.high[j]) / 2);
        let pool = match brick.merged {
            true => &self.merged.candidates,
            false => &self.candidates,
        };
        for &c in &brick.candidates {
            let c = &pool[c as usize];
            let largest = &mut self.largest[c.term as usize];
            *largest = largest.max(c.bound);
            // As in `halves`.
            let mut halves = PRESENT;
            for (j, &mid) in mid.iter().enumerate() {
                halves |= ((c.low[j] < mid) as u8) << (2 * j);
                halves |= ((c.high[j] > mid) as u8) << (2 * j + 1);
            }
            let slot = &mut self.halves_of[c.term as usize];
            if *slot == 0 {
                self.touched.push(c.term);
            }
            *slot |= halves;
        }
        let mut present = std::mem::take(&mut self.touched);
        present.sort_unstable();
        brick.present = (present.iter())
            .map(|&t| (t, std::mem::take(&mut self.largest[t as usize])))
            .collect();
        // The walk costs of the brick and of its six halves (bit `k` of
        // `halves_of`), in one pass. Most terms are in every half: they are
        // added once, to all seven (sums of powers of 2 and maxima, so the
        // order of adding changes nothing).
        let mut walks = [WalkCost::default(); 1 + 2 * DIM];
        let mut counts = [0usize; 1 + 2 * DIM];
        let (mut everywhere, mut in_all) = (WalkCost::default(), 0);
        for &t in &present {
            let halves = self.halves_of[t as usize];
            if halves == PRESENT | IN_EVERY_HALF {
                everywhere.add_weights(self.weights[t as usize]);
                in_all += 1;
                continue;
            }
            for k in 0..=2 * DIM {
                if k == 0 || halves & 1 << (k - 1) != 0 {
                    walks[k].add_weights(self.weights[t as usize]);
                    counts[k] += 1;
                }
            }
        }
        for (walk, count) in walks.iter_mut().zip(&mut counts) {
            walk.add_cost(&everywhere);
            *count += in_all;
        }
        let cost = Self::weighted_cost(brick.level, &walks[0], counts[0]);
        let mut best: Option<Split> = None;
        for j in 0..DIM {
            if brick.level[j] >= self.finest[j] {
                continue;
            }
            let mut level = brick.level;
            level[j] += 1;
            let split: f64 = (0..2)
                .map(|half| {
                    let k = 1 + 2 * j + half;
                    Self::weighted_cost(level, &walks[k], counts[k])
                })
                .sum();
            let gain = cost - split;
            if split <= SPLIT_GAIN * cost && best.as_ref().is_none_or(|b| gain > b.gain) {
                best = Some(Split {
                    gain,
                    brick: index,
                    dim: j,
                });
            }
        }
        for &t in &present {
            self.halves_of[t as usize] = 0;
        }
        present.clear();
        self.touched = present;
        best
    }
}

/// In [`Builder::halves_of`]: the term is present in the brick (bits
/// `2j` and `2j + 1` say whether in its lower and upper half along `j`).
const PRESENT: u8 = 1 << 7;
const IN_EVERY_HALF: u8 = (1 << (2 * DIM)) - 1;

/// How the tree is built.
#[derive(Clone, Copy, Debug)]
pub struct LocalOptions {
    /// Bricks per side of the uniform start, as a power of 2.
    pub min_depth: u32,
    /// At most this many bricks (the uniform start counts).
    pub max_bricks: usize,
}

impl LocalOptions {
    /// The default for a grid of `points` points: 16^3 bricks to start,
    /// and at most one brick per 4 points beyond that.
    pub fn for_points(points: usize) -> Self {
        Self {
            min_depth: DEFAULT_MIN_DEPTH,
            max_bricks: (points / 4).max(1 << (3 * DEFAULT_MIN_DEPTH)),
        }
    }
}

impl LocalTables {
    fn build(
        basis: Basis,
        subspaces: &[Subspace],
        candidates: Vec<Candidate>,
        options: LocalOptions,
    ) -> Self {
        let terms = terms_of(subspaces);
        let finest = std::array::from_fn(|j| {
            (candidates.iter())
                .map(|c| (c.support_level(j) + 1).min(UNIT))
                .max()
                .unwrap_or(0)
        });
        let scale = candidates.iter().fold(0.0f64, |m, c| m.max(c.bound));
        let mut builder = Builder {
            weights: terms.iter().map(WalkCost::weights).collect(),
            largest: vec![0.0; terms.len()],
            halves_of: vec![0; terms.len()],
            touched: Vec::new(),
            finest,
            candidates,
            merged: Merged::default(),
        };
        let (nodes, bricks) = grow(&mut builder, options);
        let split_planes = (nodes.iter())
            .filter(|n| n.dim != LEAF)
            .map(|n| (n.dim, n.mid.to_bits()))
            .collect::<std::collections::HashSet<_>>()
            .len();
        let mut present = Vec::with_capacity(bricks.len());
        let mut finer = Vec::with_capacity(bricks.len());
        // Per term, the last bound encoded and its code: a coarse term has
        // one bound over many neighbouring bricks, and `encode` takes a log.
        let mut last = vec![(f64::NAN, 0u8); terms.len()];
        for brick in &bricks {
            // The terms finer than the brick in some dimension, for its
            // value range ([`LocalTables::ensure_ranges`]).
            let mut finer_bounds = 0.0;
            let mut brick_entries = Vec::with_capacity(brick.present.len());
            for &(term, bound) in &brick.present {
                let last = &mut last[term as usize];
                if last.0 != bound {
                    *last = (bound, encode(bound, scale));
                }
                brick_entries.push(Entry { term, code: last.1 });
                let t = &terms[term as usize];
                if (0..DIM).any(|j| t.level(j) > brick.level[j]) {
                    finer_bounds += bound;
                }
            }
            present.push(brick_entries);
            finer.push(finer_bounds);
        }
        let entries = BrickEntries::new(&bricks, &present, &builder.candidates, terms.len(), scale);
        Self {
            terms,
            nodes,
            entries,
            finer,
            ranges: std::sync::OnceLock::new(),
            scale,
            selection: std::sync::OnceLock::new(),
            basis,
            crossings: 1 + split_planes,
            dense: DenseSurpluses::default(),
            nodal: std::sync::OnceLock::new(),
            nodal_previous: nodal::Previous::default(),
            nodal_budget: DEFAULT_NODAL_BUDGET,
            nodal_everywhere: false,
        }
    }

    /// The brick that holds `x` (on a face between bricks, the upper one)
    /// and the sum of the local bounds left out there: a bound on
    /// `|f - f_kept|` at `x`.
    pub fn bound_at(&self, x: [f64; DIM]) -> f64 {
        let mut node = self.nodes[0];
        while node.dim != LEAF {
            node = self.nodes[(node.next + (x[node.dim as usize] >= node.mid) as u32) as usize];
        }
        self.selection().brick_bound[node.next as usize][0]
    }

    /// Bounds on the values of the full interpolant in brick `b`, once
    /// [`LocalTables::ensure_ranges`] has computed them (infinite before,
    /// and for modlinear).
    pub fn brick_range(&self, b: usize) -> [f64; 2] {
        self.ranges
            .get()
            .map_or([f64::NEG_INFINITY, f64::INFINITY], |ranges| ranges[b])
    }

    /// Computes, once, every brick's value range from `grid` (whose tables
    /// these are): the extremes of its corner values (the terms coarser
    /// than the brick in every dimension are multilinear on it, and for
    /// hats and level 0 the finer ones vanish at its corners), widened by
    /// the finer terms' local bounds. Only renderers that skip empty space
    /// need them, so X-ray and MIP never pay for the corner evaluations.
    /// modlinear's extrapolated functions do not vanish on the cube's
    /// faces, so its bricks get no range.
    pub fn ensure_ranges(&self, grid: &Grid) {
        self.ranges.get_or_init(|| {
            if self.basis == Basis::ModLinear {
                return vec![[f64::NEG_INFINITY, f64::INFINITY]; self.bricks()];
            }
            let mut corners: HashMap<[u32; DIM], f64> = HashMap::new();
            (0..self.bricks())
                .map(|b| {
                    let (low, high) = self.entries.brick_box(b);
                    let mut range = [f64::INFINITY, f64::NEG_INFINITY];
                    for k in 0..8 {
                        let corner: [u32; DIM] =
                            std::array::from_fn(|j| if k >> j & 1 == 0 { low[j] } else { high[j] });
                        let value = *corners.entry(corner).or_insert_with(|| {
                            grid.evaluate(corner.map(|c| c as f64 / (1u64 << UNIT) as f64))
                        });
                        range = [range[0].min(value), range[1].max(value)];
                    }
                    // Rounding of the corner values and of the sum: a margin
                    // of 1e-12 of the scale.
                    let margin = self.finer[b] + 1e-12 * self.scale;
                    [range[0] - margin, range[1] + margin]
                })
                .collect()
        });
    }

    pub fn bricks(&self) -> usize {
        self.entries.bricks()
    }

    /// Subspaces present (with a nonzero surplus) per brick, on average.
    pub fn mean_present(&self) -> f64 {
        self.entries.pairs() as f64 / self.bricks() as f64
    }

    /// Subspaces walked per brick under the current tolerance, on average:
    /// its own kept set, or the global selection (which may hold subspaces
    /// with no point meeting the brick).
    pub fn mean_kept(&self) -> f64 {
        let selection = self.selection();
        let total: usize = (selection.brick_kept.iter())
            .map(|&k| selection.kept[k as usize].len())
            .sum();
        total as f64 / self.bricks() as f64
    }

    /// Distinct kept sets (bricks that keep the same subspaces share one).
    pub fn distinct_sets(&self) -> usize {
        self.selection().kept.len()
    }

    /// Heap bytes of the tree and the local bounds (what stays whatever the
    /// tolerance).
    pub fn bound_bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<Node>()
            + self.entries.heap_bytes()
            + self.finer.len() * 8
            + self.ranges.get().map_or(0, Vec::len) * 16
            + self.terms.len() * std::mem::size_of::<Term>()
    }

    /// The basis of `grid` (whose tables these are) and where a walk reads
    /// its surpluses: for an adaptive grid, the dense copies where there
    /// are any.
    fn storage<'g>(&'g self, grid: &'g Grid) -> (Basis, Surpluses<'g>) {
        match grid {
            Grid::Regular(g) => (g.basis(), Surpluses::Compact(g.coefficients())),
            Grid::Adaptive(g) if self.dense.values.is_empty() => {
                (g.basis(), Surpluses::Adaptive(g))
            }
            Grid::Adaptive(g) => (g.basis(), Surpluses::Dense(&self.dense, g)),
        }
    }

    /// Heap bytes of the dense surplus copies (adaptive grids).
    pub fn dense_bytes(&self) -> usize {
        self.dense.values.len() * 8 + self.dense.offsets.len() * 8
    }

    /// At most `bytes` of nodal blocks from now on ([`nodal`]; 0: none,
    /// every brick walks its terms). The default is
    /// [`DEFAULT_NODAL_BUDGET`].
    pub fn set_nodal_budget(&mut self, bytes: usize) {
        if bytes != self.nodal_budget {
            self.nodal_budget = bytes;
            self.retire_nodal();
        }
    }

    pub fn nodal_budget(&self) -> usize {
        self.nodal_budget
    }

    /// Makes every brick nodal whose block fits the budget, whatever the
    /// cost model says (or, with `false`, only those it favours again).
    #[cfg(test)]
    fn set_nodal_everywhere(&mut self, everywhere: bool) {
        self.nodal_everywhere = everywhere;
        self.retire_nodal();
    }

    /// Drops the nodal bricks (the selection or the budget changed),
    /// keeping their blocks for the next build to reuse.
    fn retire_nodal(&mut self) {
        if let Some(old) = self.nodal.take() {
            self.nodal_previous.keep(old);
        }
    }

    /// Computes, once per selection, its nodal bricks from `grid` (whose
    /// tables these are; [`nodal`]). [`Grid::local_walk`] calls it, so the
    /// first ray of a frame pays for it (the others wait).
    fn ensure_nodal(&self, grid: &Grid) -> &NodalBricks {
        self.nodal.get_or_init(|| {
            let previous = self.nodal_previous.take();
            self.nodal_bricks(self.selection(), grid, self.nodal_budget, previous)
        })
    }

    /// Computes the current selection's nodal bricks now, as the first walk
    /// would ([`LocalTables::nodal_report`] then says what they are).
    pub fn prepare_nodal(&self, grid: &Grid) {
        self.ensure_nodal(grid);
    }

    /// Of the current selection's nodal bricks, once a walk has made them:
    /// how many, their heap bytes and the seconds they took to build.
    pub fn nodal_report(&self) -> Option<(usize, usize, f64)> {
        (self.nodal.get()).map(|n| (n.len(), n.bytes(), n.build_seconds))
    }

    /// Heap bytes of what the current tolerance keeps.
    pub fn kept_bytes(&self) -> usize {
        let selection = self.selection();
        selection.brick_kept.len() * 12 + selection.kept.iter().map(Kept::heap_bytes).sum::<usize>()
    }
}

/// The walk cost model of a set of terms ([module docs](self)): per
/// dimension, the sum of `2^l_j` over the terms and `2^n_j` for the finest.
#[derive(Clone, Copy, Default)]
struct WalkCost {
    updates: [f64; DIM],
    planes: [f64; DIM],
}

impl WalkCost {
    fn of(terms: &[Term], kept: impl IntoIterator<Item = u16>) -> Self {
        let mut cost = Self::default();
        for t in kept {
            cost.add(&terms[t as usize]);
        }
        cost
    }

    fn add(&mut self, term: &Term) {
        self.add_weights(Self::weights(term));
    }

    /// Per dimension, `2^l_j`.
    fn weights(term: &Term) -> [f64; DIM] {
        std::array::from_fn(|j| (1u64 << term.level(j)) as f64)
    }

    fn add_cost(&mut self, other: &WalkCost) {
        for j in 0..DIM {
            self.updates[j] += other.updates[j];
            self.planes[j] = self.planes[j].max(other.planes[j]);
        }
    }

    fn add_weights(&mut self, weights: [f64; DIM]) {
        for (j, weight) in weights.into_iter().enumerate() {
            self.updates[j] += weight;
            self.planes[j] = self.planes[j].max(weight);
        }
    }

    /// Expected updates and crossings of a random ray through a box with
    /// sides `2^-level`, besides the refresh.
    fn per_ray(&self, level: [u8; DIM]) -> f64 {
        let extent = mean_extent(level.map(u32::from));
        (0..DIM)
            .map(|j| extent * (self.updates[j] + CROSSING_COST * self.planes[j]))
            .sum()
    }
}

/// `2V/S`: the mean extent along any axis of a random chord of the box.
fn mean_extent(level: [u32; DIM]) -> f64 {
    let side = level.map(|l| (-(l as f64)).exp2());
    let volume = side[0] * side[1] * side[2];
    let surface = 2.0 * (side[0] * side[1] + side[1] * side[2] + side[0] * side[2]);
    2.0 * volume / surface
}

/// Best-first growth of the tree from the uniform start.
fn grow(builder: &mut Builder, options: LocalOptions) -> (Vec<Node>, Vec<Brick>) {
    let mut nodes = vec![Node {
        mid: 0.0,
        next: 0,
        dim: LEAF,
    }];
    let mut bricks = vec![Brick {
        low: [0; DIM],
        high: [1 << UNIT; DIM],
        level: [0; DIM],
        candidates: Vec::new(),
        present: Vec::new(),
        merged: false,
        node: 0,
    }];
    let split =
        |nodes: &mut Vec<Node>, bricks: &mut Vec<Brick>, b: usize, j: usize, builder: &Builder| {
            let [left, mut right] = builder.halves(&bricks[b], j);
            let node = bricks[b].node as usize;
            nodes[node] = Node {
                mid: left.high[j] as f64 / (1u64 << UNIT) as f64,
                next: nodes.len() as u32,
                dim: j as u8,
            };
            let leaf = Node {
                mid: 0.0,
                next: 0,
                dim: LEAF,
            };
            right.node = nodes.len() as u32 + 1;
            let mut left = left;
            left.node = nodes.len() as u32;
            nodes.extend([leaf, leaf]);
            bricks[b] = left;
            bricks.push(right);
            bricks.len() - 1
        };
    // The uniform start: split every brick along every dimension, in turn,
    // then hand each merged candidate to the bricks its support meets (one
    // pass instead of one per split).
    for _ in 0..options.min_depth {
        for j in 0..DIM {
            for b in 0..bricks.len() {
                if bricks[b].level[j] < builder.finest[j].max(1) {
                    split(&mut nodes, &mut bricks, b, j, builder);
                }
            }
        }
    }
    builder.merged = Merged::new(&builder.candidates, bricks[0].level);
    distribute(&mut bricks, &builder.merged.candidates);
    let mut queue: BinaryHeap<Split> = BinaryHeap::new();
    for (b, brick) in bricks.iter_mut().enumerate() {
        queue.extend(builder.best_split(b, brick));
    }
    while let Some(best) = queue.pop() {
        if bricks.len() >= options.max_bricks {
            break;
        }
        let brick = &mut bricks[best.brick];
        if brick.merged {
            brick.candidates = builder.merged.members(&brick.candidates);
            brick.merged = false;
        }
        let right = split(&mut nodes, &mut bricks, best.brick, best.dim, builder);
        for b in [best.brick, right] {
            queue.extend(builder.best_split(b, &mut bricks[b]));
        }
    }
    // Leaves are numbered as bricks.
    for (b, brick) in bricks.iter().enumerate() {
        nodes[brick.node as usize].next = b as u32;
    }
    (nodes, bricks)
}

/// Gives each brick of a uniform grid of `bricks` the merged `candidates`
/// (by number, in order) whose open supports meet it (closed), as
/// splitting the cube down to them would.
fn distribute(bricks: &mut [Brick], candidates: &[Candidate]) {
    let level = bricks[0].level;
    let side = level.map(|l| 1usize << l);
    let cell_of = |low: [u32; DIM]| {
        let cell: [usize; DIM] = std::array::from_fn(|j| (low[j] >> (UNIT - level[j])) as usize);
        (cell[0] * side[1] + cell[1]) * side[2] + cell[2]
    };
    let mut brick_at = vec![0u32; side.iter().product()];
    for (b, brick) in bricks.iter().enumerate() {
        brick_at[cell_of(brick.low)] = b as u32;
    }
    for brick in bricks.iter_mut() {
        brick.merged = true;
    }
    for (c, candidate) in candidates.iter().enumerate() {
        // Cells `k` with `low < (k + 1) w` and `high > k w`.
        let [x, y, z] = std::array::from_fn(|j| {
            let shift = UNIT - level[j];
            (candidate.low[j] >> shift) as usize..=((candidate.high[j] - 1) >> shift) as usize
        });
        for i in x {
            for k in y.clone() {
                for m in z.clone() {
                    let b = brick_at[(i * side[1] + k) * side[2] + m];
                    bricks[b as usize].candidates.push(c as u32);
                }
            }
        }
    }
}

/// The code of `bound`: the smallest `k` with `scale 2^(-k/8) >= bound`
/// (254 for anything smaller than `scale 2^(-254/8)`, decoded as that).
fn encode(bound: f64, scale: f64) -> u8 {
    if !(bound > 0.0 && scale > 0.0) {
        return 0;
    }
    let mut code = ((scale / bound).log2() * CODE_STEPS_PER_OCTAVE)
        .floor()
        .clamp(0.0, 254.0) as u8;
    while code > 0 && decode(code, scale) < bound {
        code -= 1;
    }
    code
}

fn decode(code: u8, scale: f64) -> f64 {
    scale * CODE_FACTORS[code as usize]
}

/// `2^(-code / 8)` for every code: decoding is on the selection's hot path.
static CODE_FACTORS: std::sync::LazyLock<[f64; 256]> = std::sync::LazyLock::new(|| {
    std::array::from_fn(|code| (-(code as f64) / CODE_STEPS_PER_OCTAVE).exp2())
});

/// The candidates of `points` (subspace, point, surplus): those with a
/// nonzero surplus, with their bounds.
fn candidates(
    basis: Basis,
    subspaces: &[Subspace],
    points: impl Iterator<Item = (usize, GridPoint, f64)>,
) -> Vec<Candidate> {
    let peak = |s: &Subspace| s.slot.iter().map(|&s| basis.peak(s)).product::<f64>();
    points
        .filter(|(_, _, c)| *c != 0.0)
        .map(|(s, point, c)| Candidate::new(s as u16, &point, c.abs() * peak(&subspaces[s])))
        .collect()
}

impl RegularGrid {
    /// The local tables of this grid ([`LocalTables`]), keeping everything.
    pub fn local_tables(&self, options: LocalOptions) -> LocalTables {
        LocalTables::build(
            self.basis(),
            self.subspaces(),
            self.local_candidates(),
            options,
        )
    }

    fn local_candidates(&self) -> Vec<Candidate> {
        candidates(self.basis(), self.subspaces(), self.points_by_subspace())
    }

    /// Every point with its subspace's number and its surplus, subspace by
    /// subspace (as [`AdaptiveGrid::points_by_subspace`]).
    fn points_by_subspace(&self) -> impl Iterator<Item = (usize, GridPoint, f64)> + '_ {
        let coefficients = self.coefficients();
        (self.subspaces().iter().enumerate()).flat_map(move |(s, subspace)| {
            (0..subspace.num_points()).map(move |local| {
                let point = GridPoint {
                    level: subspace.level(),
                    index: subspace.index_at(local),
                };
                (s, point, coefficients[subspace.offset + local])
            })
        })
    }
}

impl AdaptiveGrid {
    /// As [`RegularGrid::local_tables`].
    pub fn local_tables(&self, options: LocalOptions) -> LocalTables {
        let subspaces = self.present_subspaces();
        let candidates = self.local_candidates(&subspaces);
        let mut tables = LocalTables::build(self.basis(), &subspaces, candidates, options);
        tables.dense = self.dense_surpluses(DENSE_FILL, DENSE_PER_POINT);
        tables
    }

    /// The candidates of this grid's points, whose `subspaces` (from
    /// [`AdaptiveGrid::subspace_bounds`]) are given.
    fn local_candidates(&self, subspaces: &[Subspace]) -> Vec<Candidate> {
        candidates(self.basis(), subspaces, self.points_by_subspace())
    }
}

impl Grid {
    /// The local tables of this grid, keeping everything, built with the
    /// default options for its size.
    pub fn local_tables(&self) -> LocalTables {
        self.local_tables_with(LocalOptions::for_points(self.num_points()))
    }

    /// The local tables of this grid, keeping everything, built with
    /// `options`.
    pub fn local_tables_with(&self, options: LocalOptions) -> LocalTables {
        match self {
            Grid::Regular(g) => g.local_tables(options),
            Grid::Adaptive(g) => g.local_tables(options),
        }
    }

    /// Where every brick keeps the same subspaces (a regular grid at
    /// tolerance 0, say), the local walk is one run: this is it as a plain
    /// [`RaySegments`], without the brick traversal and its per-segment
    /// overhead. `None` otherwise.
    pub fn uniform_walk<'g>(
        &'g self,
        tables: &'g LocalTables,
        origin: [f64; DIM],
        direction: [f64; DIM],
        enter: f64,
        leave: f64,
    ) -> Option<RaySegments<'g>> {
        let [kept] = tables.selection().kept.as_slice() else {
            return None;
        };
        if tables.ensure_nodal(self).len() > 0 {
            return None;
        }
        let (basis, surpluses) = tables.storage(self);
        Some(RaySegments::new(
            basis,
            surpluses,
            (&tables.terms, kept),
            origin,
            direction,
            [enter, leave],
            Vec::new(),
        ))
    }

    /// The exact segments along a ray through what `tables` (made by
    /// [`Grid::local_tables`] of this grid) keeps, brick by brick.
    pub fn local_walk<'g>(
        &'g self,
        tables: &'g LocalTables,
        origin: [f64; DIM],
        direction: [f64; DIM],
        enter: f64,
        leave: f64,
    ) -> LocalWalk<'g> {
        let nodal = tables.ensure_nodal(self);
        let (basis, surpluses) = tables.storage(self);
        LocalWalk::new(
            basis,
            surpluses,
            tables,
            nodal,
            origin,
            direction,
            [enter, leave],
        )
    }
}

/// Deepest stack a traversal needs: one pending half per split level.
const STACK: usize = 3 * (MAX_LEVEL as usize + 1) + 1;

/// The segments of a ray through [`LocalTables`]; see the module docs.
pub struct LocalWalk<'g> {
    basis: Basis,
    surpluses: Surpluses<'g>,
    tables: &'g LocalTables,
    selection: &'g Selection,
    nodal: &'g NodalBricks,
    /// The ray re-based at its entry, and the entry.
    origin: [f64; DIM],
    direction: [f64; DIM],
    entry: f64,
    /// Nodes still to visit with their parameter intervals, the next on top.
    stack: [(u32, f64, f64); STACK],
    depth: usize,
    /// The brick after the current run (and its interval), found while
    /// extending the run.
    pending: Option<(u32, f64, f64)>,
    segments: Option<RaySegments<'g>>,
    /// The current nodal brick's walk.
    cells: Option<CellWalk<'g, f64>>,
    /// The last run's scratch memory, for the next.
    scratch: Option<Vec<f64>>,
    /// Bricks whose value range this says nothing can be seen in are not
    /// walked.
    skip: Option<&'g dyn Fn(f64, f64) -> bool>,
    /// Work of the runs walked to the end (terms, and cells of nodal
    /// bricks), and of it their refreshes'.
    work: u64,
    refreshed: u64,
    runs: u32,
}

impl<'g> LocalWalk<'g> {
    fn new(
        basis: Basis,
        surpluses: Surpluses<'g>,
        tables: &'g LocalTables,
        nodal: &'g NodalBricks,
        origin: [f64; DIM],
        direction: [f64; DIM],
        [enter, leave]: [f64; 2],
    ) -> Self {
        let mut walk = Self {
            basis,
            surpluses,
            tables,
            selection: tables.selection(),
            nodal,
            origin: std::array::from_fn(|j| origin[j] + enter * direction[j]),
            direction,
            entry: enter,
            stack: [(0, 0.0, 0.0); STACK],
            depth: 0,
            pending: None,
            segments: None,
            cells: None,
            scratch: None,
            skip: None,
            work: 0,
            refreshed: 0,
            runs: 0,
        };
        // Also nothing for NaN bounds.
        if leave.partial_cmp(&enter) == Some(std::cmp::Ordering::Greater) {
            walk.stack[0] = (0, 0.0, leave - enter);
            walk.depth = 1;
        }
        walk
    }

    /// Subspace terms computed so far, as [`RaySegments::work`], and cells
    /// of nodal bricks walked ([`CellWalk::cells`]).
    pub fn work(&self) -> u64 {
        self.work
            + self.segments.as_ref().map_or(0, RaySegments::work)
            + self.cells.as_ref().map_or(0, CellWalk::cells)
    }

    /// Of [`LocalWalk::work`], the terms computed by refreshes (one per
    /// kept subspace where a run starts, and periodically).
    pub fn refreshed(&self) -> u64 {
        self.refreshed + self.segments.as_ref().map_or(0, RaySegments::refreshed)
    }

    /// Skips, from now on, every brick whose value range `[low, high]`
    /// ([`LocalTables::brick_range`]) `invisible` says nothing can be seen
    /// in (empty-space skipping): such a brick is yielded as one constant
    /// segment at `low`, a value inside the range, without walking it. Only
    /// for renderers that read nothing but what `invisible` rules out (a
    /// transfer function's zero density, the absence of an iso-value).
    /// Until [`LocalTables::ensure_ranges`] has run, no brick is skipped.
    pub fn skipping(mut self, invisible: &'g dyn Fn(f64, f64) -> bool) -> Self {
        self.skip = Some(invisible);
        self
    }

    /// Runs of bricks walked so far (each started with a refresh, or a
    /// nodal brick).
    pub fn runs(&self) -> u32 {
        self.runs
    }

    /// The next brick along the ray and its re-based interval.
    fn next_brick(&mut self) -> Option<(u32, f64, f64)> {
        let nodes = &self.tables.nodes;
        while self.depth > 0 {
            self.depth -= 1;
            let (n, a, b) = self.stack[self.depth];
            let node = nodes[n as usize];
            if node.dim == LEAF {
                return Some((node.next, a, b));
            }
            let j = node.dim as usize;
            let (o, d) = (self.origin[j], self.direction[j]);
            let t = (node.mid - o) / d;
            let side = |s: f64| (o + s * d >= node.mid) as u32;
            if t > a && t < b {
                // Near half first: pushed last.
                let (first, second) = if d > 0.0 { (0, 1) } else { (1, 0) };
                self.stack[self.depth] = (node.next + second, t, b);
                self.stack[self.depth + 1] = (node.next + first, a, t);
                self.depth += 2;
            } else {
                self.stack[self.depth] = (node.next + side(0.5 * (a + b)), a, b);
                self.depth += 1;
            }
        }
        None
    }

    fn invisible(&self, brick: u32) -> bool {
        self.skip.is_some_and(|skip| {
            let [low, high] = self.tables.brick_range(brick as usize);
            skip(low, high)
        })
    }

    /// The next run: consecutive bricks that keep the same subspaces, or
    /// one brick to skip, or one nodal brick.
    fn next_run(&mut self) -> Option<Run> {
        let (brick, a, mut b) = self.pending.take().or_else(|| self.next_brick())?;
        if self.invisible(brick) {
            let low = self.tables.brick_range(brick as usize)[0].max(-f64::MAX);
            return Some(Run::Skip { low, a, b });
        }
        if self.nodal.block(brick).is_some() {
            return Some(Run::Nodal { brick, a, b });
        }
        let set = self.selection.brick_kept[brick as usize];
        while let Some((next, c, d)) = self.next_brick() {
            if self.selection.brick_kept[next as usize] != set
                || self.invisible(next)
                || self.nodal.block(next).is_some()
            {
                self.pending = Some((next, c, d));
                break;
            }
            b = d;
        }
        Some(Run::Walk { set, a, b })
    }
}

/// What the walk does next: walk bricks with one kept set over `[a, b]`,
/// or skip one brick whose values are at least `low`, or walk the cells of
/// one nodal brick.
enum Run {
    Walk { set: u32, a: f64, b: f64 },
    Skip { low: f64, a: f64, b: f64 },
    Nodal { brick: u32, a: f64, b: f64 },
}

impl Iterator for LocalWalk<'_> {
    type Item = Segment;

    fn next(&mut self) -> Option<Segment> {
        loop {
            if let Some(segments) = &mut self.segments {
                if let Some(mut segment) = segments.next() {
                    segment.start += self.entry;
                    return Some(segment);
                }
                self.work += segments.work();
                self.refreshed += segments.refreshed();
                self.scratch = self.segments.take().map(RaySegments::into_scratch);
            }
            if let Some(cells) = &mut self.cells {
                if let Some(mut segment) = cells.next() {
                    segment.start += self.entry;
                    return Some(segment);
                }
                self.work += cells.cells();
                self.cells = None;
            }
            let (set, a, b) = match self.next_run()? {
                Run::Walk { set, a, b } => (set, a, b),
                Run::Nodal { brick, a, b } => {
                    self.runs += 1;
                    let block = self.nodal.block(brick).expect("a nodal brick");
                    let (low, high) = self.tables.entries.brick_box(brick as usize);
                    let unit = |c: [u32; DIM]| c.map(|c| c as f64 / (1u64 << UNIT) as f64);
                    let lattice = block.lattice(unit(low), unit(high));
                    self.cells = Some(lattice.walk(self.origin, self.direction, a, b));
                    continue;
                }
                Run::Skip { low, a, b } if b > a => {
                    return Some(Segment {
                        start: self.entry + a,
                        length: b - a,
                        cubic: [low, 0.0, 0.0, 0.0],
                    })
                }
                Run::Skip { .. } => continue,
            };
            if b <= a {
                continue;
            }
            self.runs += 1;
            let tables = self.tables;
            self.segments = Some(RaySegments::new(
                self.basis,
                self.surpluses,
                (&tables.terms, &self.selection.kept[set as usize]),
                self.origin,
                self.direction,
                [a, b],
                self.scratch.take().unwrap_or_default(),
            ));
        }
    }
}

/// For tests: an adaptive grid refined along a plane jump (sparse
/// subspaces, and a tree that splits deeper than its start).
#[cfg(test)]
fn jump_grid() -> AdaptiveGrid {
    let step = |x: [f64; 3]| if x[0] + 0.5 * x[1] > 0.6 { 1.0 } else { 0.0 };
    AdaptiveGrid::refine_to_tolerance(Basis::LinearBoundary, 2, step, 1e-3, 20_000)
        .unwrap()
        .0
}

#[cfg(test)]
mod tests;
