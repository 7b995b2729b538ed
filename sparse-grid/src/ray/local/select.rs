//! What a tolerance leaves out, brick by brick ([`LocalTables::select_within`]).
//!
//! A pointwise tolerance `t` drops, per brick, the subspaces with the
//! smallest local bounds `beta` whose sum stays within `t`: the walked field
//! is then within `t` of the full interpolant at every point.
//!
//! A line-integral tolerance (X-ray) asks less: only `∫ (f - f_kept) ds`
//! along each ray of a frame must stay within `E`. A dropped subspace adds
//! at most `beta prod_j H_j(x_j)` to the error at `x`, where `H_j` is the sum
//! of its normalised 1D factors along `j`: for a hat level `l_j >= 1`, a
//! periodic tent of period `w_j = 2^(1 - l_j)`. Along a segment of length
//! `L` through a brick, for a set `F` of `p` such dimensions that the rays
//! cross with speed at least `v_j = |dx_j/ds|` (Hölder, then the mean of
//! the `p` factors):
//!
//! `∫ prod_{j in F} H_j ds <= (1/p) sum_j ∫ H_j^p ds <= L/(p+1) + kappa_p sum_j w_j / v_j`,
//!
//! since a window of `m` whole periods and a rest holds at most `w/(p+1)`
//! per period and `kappa_p p w` more in the rest ([`window_excess`]). So a
//! dropped subspace costs a ray `c L + e` per brick it crosses, with
//! `c = 1/(p+1)` (1 for `F` empty) and `e = kappa_p sum_{j in F} w_j / v_j`;
//! each subspace takes the `F` that uses the least of the two budgets
//! below. Summed over the bricks a ray crosses (at most one more than the
//! tree's distinct split planes), the error is at most
//! `chord max_b sum c beta + crossings max_b sum e beta`; the selection keeps
//! the first within `(1 - ADDITIVE_SHARE) E / chord` and the second within
//! `ADDITIVE_SHARE E / crossings` in every brick.
//!
//! Which subspaces go first: those that use the least of the budgets per
//! update they save a ray (`1 + sum_j 2^l_j`, the knapsack's greedy order),
//! not merely the smallest. A level-12 subspace costs a ray a thousand times
//! the updates of a level-2 one; on the blobs at level 12 (256², display
//! tolerance) this order walks 12 % fewer terms than smallest-first for the
//! same bound, and the line-integral budget another 8 %.
//!
//! Which bricks share a set: every brick's own set differs a little from its
//! neighbours', and each distinct set costs memory (8 bytes per term: the
//! blobs at level 12 had 4056 sets, 31 bytes per grid point). So bricks
//! below one node of the tree (three, two or one splits up, largest group
//! first) take their group's union of own sets where the cost model says it
//! is worth it, counting a quarter of the union's refresh (a ray walks a
//! group's bricks in one run). A union keeps more than each brick needs, so
//! each brick's own bound still holds, and is recomputed for what it keeps.
//! Measured (BENCHMARKS.md): blobs level 12 938 sets, 7.4 B/point, 2.4 %
//! more terms per ray and the same frame time.

use super::{decode, Entry, LocalTables, WalkCost, REFRESH_COST};
use crate::basis::{slot_level, Basis};
use crate::ray::{Kept, Term};
use crate::DIM;
use std::collections::HashMap;

/// The share of a line-integral tolerance that goes to the per-brick
/// constants `e` (the rest goes to the part that grows with the chord).
pub const ADDITIVE_SHARE: f64 = 0.25;

/// What a selection may leave out.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    /// `|f - f_kept|` at most this at every point (data units); 0 keeps
    /// every subspace with a nonzero surplus, infinity sets no pointwise
    /// limit.
    pub pointwise: f64,
    /// A bound on line integrals along the rays of a frame, if asked for.
    pub line: Option<LineTolerance>,
}

impl Tolerance {
    /// Within `t` at every point.
    pub fn pointwise(t: f64) -> Self {
        Self {
            pointwise: t.max(0.0),
            line: None,
        }
    }

    /// The pointwise tolerance that implies this one (a line integral
    /// within `integral` if the field is within `integral / chord`): what a
    /// walk without local tables can use.
    pub fn everywhere(&self) -> f64 {
        match self.line {
            Some(line) => self.pointwise.min(line.integral / line.chord),
            None => self.pointwise,
        }
    }
}

/// What a tolerance keeps: per brick, its kept set (index into `kept`)
/// and what the bounds it leaves out use of the tolerance's budgets
/// (pointwise, per unit of chord, per brick crossed).
#[derive(Clone, Debug)]
pub(super) struct Selection {
    pub tolerance: Tolerance,
    pub brick_kept: Vec<u32>,
    pub brick_bound: Vec<[f64; 3]>,
    pub kept: Vec<Kept>,
}

/// A bound on `∫ (f - f_kept) ds` along every ray of a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineTolerance {
    /// The largest error of the integral (data units times ray parameter).
    pub integral: f64,
    /// The longest stretch of a ray inside the unit cube, in ray
    /// parameter (the cube's diagonal, if nothing better is known).
    pub chord: f64,
    /// Per dimension, a lower bound on `|dx_j / ds|` over the frame's rays
    /// (grid units per ray parameter; 0 where a ray may run along the
    /// planes `x_j = const`).
    pub speed: [f64; DIM],
}

/// `kappa_p`: of the `p`-th power of a tent of period `w`, a window holds
/// at most `length / (p + 1) + p kappa_p w`. The window's whole periods
/// hold `w / (p + 1)` each; the rest, of length `r = (1 - y) w`, holds at
/// most what is centred on a peak, `w (1 - y^(p+1)) / (p + 1)`, which
/// exceeds `r / (p + 1)` by `w (y - y^(p+1)) / (p + 1)`, largest at
/// `y^p = 1 / (p + 1)`.
pub(crate) fn window_excess(p: usize) -> f64 {
    let p = p as f64;
    let y = (p + 1.0).powf(-1.0 / p);
    y / ((p + 1.0) * (p + 1.0))
}

/// Per term, what dropping it with local bound 1 costs each budget:
/// pointwise, per unit of chord, and per brick crossed.
struct Budget {
    weights: Vec<[f64; 3]>,
    limits: [f64; 3],
    /// Per term, what walking it costs a ray, about (updates per unit of
    /// chord along every dimension): the selection drops the terms that
    /// use the least budget per cost first.
    costs: Vec<f64>,
}

impl Budget {
    fn new(tables: &LocalTables, tolerance: Tolerance) -> Self {
        let costs = (tables.terms.iter())
            .map(|t| 1.0 + (0..DIM).map(|j| (t.level(j) as f64).exp2()).sum::<f64>())
            .collect();
        let Some(line) = tolerance.line else {
            return Self {
                weights: vec![[1.0, 0.0, 0.0]; tables.terms.len()],
                limits: [tolerance.pointwise, f64::INFINITY, f64::INFINITY],
                costs,
            };
        };
        let limits = [
            tolerance.pointwise,
            (1.0 - ADDITIVE_SHARE) * line.integral / line.chord,
            ADDITIVE_SHARE * line.integral / tables.crossings as f64,
        ];
        let weights = (tables.terms.iter())
            .map(|term| line_weights(tables.basis, term, &line.speed, &limits))
            .collect();
        Self {
            weights,
            limits,
            costs,
        }
    }

    /// How much of the budgets dropping `bound` of `term` uses, in all,
    /// per unit of the walk's cost it saves.
    fn share(&self, term: u16, bound: f64) -> f64 {
        let w = &self.weights[term as usize];
        let used: f64 = (0..3).map(|i| ratio(bound * w[i], self.limits[i])).sum();
        used / self.costs[term as usize]
    }

    /// Keeps, of these `(bound, term)` pairs (positive bounds), those that
    /// the budgets cannot drop, cheapest to drop first; returns the kept
    /// terms, by term.
    fn keep(&self, pairs: impl Iterator<Item = (f64, u16)>) -> Vec<u16> {
        if self.drops_nothing() {
            let mut kept: Vec<u16> = pairs.map(|(_, term)| term).collect();
            kept.sort_unstable();
            return kept;
        }
        let pairs = by_share(self, pairs.map(|(bound, term)| (bound, term, ())));
        self.drop_in_order(pairs.into_iter().map(|(bound, term, ())| (bound, term)))
    }

    /// Whether these budgets keep every positive bound: every weight of the
    /// pointwise budget is 1, so a pointwise tolerance of 0 drops nothing
    /// (and nothing needs ordering).
    fn drops_nothing(&self) -> bool {
        self.limits[0] == 0.0
    }

    /// Drops `(bound, term)` pairs in the order given while every budget
    /// holds; returns the kept terms, by term.
    fn drop_in_order(&self, by_share: impl IntoIterator<Item = (f64, u16)>) -> Vec<u16> {
        let mut dropped = [0.0f64; 3];
        let mut kept: Vec<u16> = Vec::new();
        for (bound, term) in by_share {
            let w = &self.weights[term as usize];
            let after: [f64; 3] = std::array::from_fn(|i| dropped[i] + bound * w[i]);
            if (0..3).all(|i| after[i] <= self.limits[i]) {
                dropped = after;
            } else {
                kept.push(term);
            }
        }
        kept.sort_unstable();
        kept
    }

    /// The budgets used by dropping `bound` of `term`.
    fn used(&self, term: u16, bound: f64) -> [f64; 3] {
        self.weights[term as usize].map(|w| bound * w)
    }
}

/// `used / limit`, 0 for nothing used (also of a zero or infinite limit).
fn ratio(used: f64, limit: f64) -> f64 {
    if used == 0.0 {
        0.0
    } else {
        used / limit
    }
}

/// A term's weights `[1, c, e]` ([module docs](self)) for the subset `F`
/// of its hat dimensions (crossed at a known speed) that uses the least of
/// the budgets `limits`.
fn line_weights(basis: Basis, term: &Term, speed: &[f64; DIM], limits: &[f64; 3]) -> [f64; 3] {
    let hats: Vec<usize> = (0..DIM)
        .filter(|&j| {
            let l = slot_level(term.slot[j]);
            // modlinear's functions next to the boundary are not tents.
            l >= 1 && basis != Basis::ModLinear && speed[j] > 0.0
        })
        .collect();
    let mut best = [1.0, 1.0, 0.0];
    let cost = |w: &[f64; 3]| ratio(w[1], limits[1]) + ratio(w[2], limits[2]);
    for subset in 1u32..1 << hats.len() {
        let dims: Vec<usize> = (0..hats.len())
            .filter(|&k| subset >> k & 1 == 1)
            .map(|k| hats[k])
            .collect();
        let p = dims.len();
        let per_brick: f64 = (dims.iter())
            .map(|&j| (1.0 - slot_level(term.slot[j]) as f64).exp2() / speed[j])
            .sum();
        let weights = [1.0, 1.0 / (p as f64 + 1.0), window_excess(p) * per_brick];
        if cost(&weights) < cost(&best) {
            best = weights;
        }
    }
    best
}

impl LocalTables {
    /// Keeps, per brick, every subspace except those with the smallest local
    /// bounds whose sum stays within `tolerance` (data units; 0 keeps every
    /// subspace that has a nonzero surplus meeting the brick).
    pub fn select(&mut self, tolerance: f64) {
        self.select_within(Tolerance::pointwise(tolerance));
    }

    /// Keeps, per brick, every subspace except those that `tolerance` lets
    /// it leave out ([module docs](self)), cheapest first.
    ///
    /// A brick that would save less than a refresh costs walks instead what
    /// the whole cube must keep (the global walk's selection, valid in every
    /// brick): runs of such bricks are walked without a refresh.
    pub fn select_within(&mut self, tolerance: Tolerance) {
        // Tolerance 0 is what `selection` makes when first needed.
        let exact = tolerance == Tolerance::pointwise(0.0);
        match self.selection.get() {
            Some(current) if current.tolerance == tolerance => return,
            None if exact => return,
            _ if exact => self.selection = std::sync::OnceLock::new(),
            _ => self.selection = std::sync::OnceLock::from(self.selected(tolerance)),
        }
        // The nodal bricks hold what the old selection kept.
        self.retire_nodal();
    }

    /// The current selection: tolerance 0 until [`LocalTables::select_within`]
    /// says otherwise (made when first needed, since a renderer with a
    /// tolerance of its own never walks it).
    pub(super) fn selection(&self) -> &Selection {
        (self.selection).get_or_init(|| self.selected(Tolerance::pointwise(0.0)))
    }

    /// What `tolerance` keeps in each brick.
    fn selected(&self, tolerance: Tolerance) -> Selection {
        let entries: Vec<Vec<Entry>> = (0..self.bricks()).map(|b| self.entries.of(b)).collect();
        let budget = Budget::new(self, tolerance);
        // Per term, its largest local bound anywhere.
        let mut largest = vec![0.0f64; self.terms.len()];
        let order = DropOrder::new(self, &budget, &entries);
        let mut bits = Vec::new();
        let own: Vec<Vec<u16>> = (entries.iter())
            .map(|entries| {
                for e in entries {
                    let bound = &mut largest[e.term as usize];
                    *bound = bound.max(decode(e.code, self.scale));
                }
                match &order {
                    None => entries.iter().map(|e| e.term).collect(),
                    Some(order) => budget.drop_in_order(order.of(entries, &mut bits)),
                }
            })
            .collect();
        let common = global_set(&budget, &largest);
        let common_cost = WalkCost::of(&self.terms, common.iter().copied());
        // Per group (a tree node), the union of its bricks' own sets and
        // its walk cost.
        let groups = self.groups();
        let mut unions: HashMap<u32, Vec<u16>> = HashMap::new();
        for (b, kept) in own.iter().enumerate() {
            for &group in &groups[b] {
                let union = unions.entry(group).or_default();
                *union = sorted_union(union, kept);
            }
        }
        let unions: HashMap<u32, (Vec<u16>, WalkCost)> = (unions.into_iter())
            .map(|(group, union)| {
                let cost = WalkCost::of(&self.terms, union.iter().copied());
                (group, (union, cost))
            })
            .collect();
        let mut sets: HashMap<Vec<u16>, u32, ahash::RandomState> = HashMap::default();
        sets.insert(common.clone(), 0);
        let mut distinct = vec![common];
        let (mut brick_kept, mut brick_bound) = (Vec::new(), Vec::new());
        for ((b, own), entries) in own.into_iter().enumerate().zip(entries) {
            let level = self.entries.level(b);
            let cost = |kept: &[u16], walk: &WalkCost, refresh: f64| {
                walk.per_ray(level) + refresh * REFRESH_COST * kept.len() as f64
            };
            let own_cost = cost(&own, &WalkCost::of(&self.terms, own.iter().copied()), 1.0);
            let shared = (groups[b].iter())
                .map(|group| &unions[group])
                .find(|(union, walk)| cost(union, walk, MERGED_REFRESH) <= own_cost);
            let (kept, own_cost) = match shared {
                Some((union, walk)) => (union.clone(), cost(union, walk, 1.0)),
                None => (own, own_cost),
            };
            let set = if own_cost < common_cost.per_ray(level) {
                let next = distinct.len() as u32;
                *sets.entry(kept).or_insert_with_key(|kept| {
                    distinct.push(kept.clone());
                    next
                })
            } else {
                0
            };
            // Both by term: what the brick has and its set leaves out.
            let mut kept = distinct[set as usize].iter().peekable();
            let mut dropped = [0.0; 3];
            for e in &entries {
                while kept.next_if(|&&t| t < e.term).is_some() {}
                if kept.next_if_eq(&&e.term).is_none() {
                    let used = budget.used(e.term, decode(e.code, self.scale));
                    dropped = std::array::from_fn(|i| dropped[i] + used[i]);
                }
            }
            brick_kept.push(set);
            brick_bound.push(dropped);
        }
        Selection {
            tolerance,
            brick_kept,
            brick_bound,
            kept: (distinct.into_iter())
                .map(|kept| Kept::new(&self.terms, kept))
                .collect(),
        }
    }

    /// Per brick, its groups, largest first: the tree nodes `MERGE_UP`,
    /// ..., 2, 1 splits above it (the root for shallower bricks).
    fn groups(&self) -> Vec<[u32; MERGE_UP]> {
        let mut groups = vec![[0; MERGE_UP]; self.bricks()];
        // Depth first: the path to a node is its parent's and itself.
        let (mut path, mut stack) = (Vec::new(), vec![(0u32, 0usize)]);
        while let Some((n, depth)) = stack.pop() {
            path.truncate(depth);
            path.push(n);
            let node = self.nodes[n as usize];
            if node.dim == super::LEAF {
                groups[node.next as usize] =
                    std::array::from_fn(|k| path[path.len().saturating_sub(MERGE_UP + 1 - k)]);
            } else {
                stack.extend([(node.next, depth + 1), (node.next + 1, depth + 1)]);
            }
        }
        groups
    }

    /// Bound on `|f - f_kept|` anywhere: the largest sum of left-out local
    /// bounds of any brick.
    pub fn error_bound(&self) -> f64 {
        (self.selection().brick_bound.iter())
            .map(|b| b[0])
            .fold(0.0, f64::max)
    }

    /// Of a selection with a line-integral tolerance, a bound on the error
    /// of `∫ f ds` along any ray of its frame ([module docs](self)).
    pub fn line_error_bound(&self) -> Option<f64> {
        let selection = self.selection();
        let line = selection.tolerance.line?;
        let largest = |i: usize| {
            (selection.brick_bound.iter())
                .map(|b| b[i])
                .fold(0.0, f64::max)
        };
        Some(line.chord * largest(1) + self.crossings as f64 * largest(2))
    }
}

/// Bricks of one group (the bricks below a node up to three splits above
/// them: up to 8) may share the union of their own sets: it keeps more
/// than each needs, so each stays within its budget, and a ray crosses the
/// group's bricks in one run, with one refresh instead of one per brick.
/// Measured on the blobs at level 12: four splits kept more terms (+4 %),
/// six shared fewer sets.
const MERGE_UP: usize = 3;

/// The share of a group's refresh a brick pays in the cost model, since
/// rays walk several of a group's bricks in one run. Measured on the blobs
/// at level 12: 0.25 kept 7.4 B/point of sets, 0.5 9.4 B/point, for terms
/// per ray within 0.3 % of each other.
const MERGED_REFRESH: f64 = 0.25;

/// The union of two sorted lists.
fn sorted_union(a: &[u16], b: &[u16]) -> Vec<u16> {
    let mut union = Vec::with_capacity(a.len().max(b.len()));
    let (mut i, mut j) = (0, 0);
    while i < a.len() || j < b.len() {
        let next = match (a.get(i), b.get(j)) {
            (Some(&x), Some(&y)) if x == y => {
                (i, j) = (i + 1, j + 1);
                x
            }
            (Some(&x), Some(&y)) if x < y => {
                i += 1;
                x
            }
            (Some(&x), None) => {
                i += 1;
                x
            }
            (_, Some(&y)) => {
                j += 1;
                y
            }
            (None, None) => break,
        };
        union.push(next);
    }
    union
}

/// What the whole cube must keep within `budget`, by term, given each
/// term's `largest` local bound: every term present somewhere, less the
/// cheapest (valid in every brick, since a brick's local bound is at most
/// the largest).
fn global_set(budget: &Budget, largest: &[f64]) -> Vec<u16> {
    let present = (0..largest.len() as u16).filter(|&t| largest[t as usize] > 0.0);
    budget.keep(present.map(|t| (largest[t as usize], t)))
}

/// Every `(term, code)` of the bricks' entries, ranked in the order a
/// selection drops them ([`by_share`]): each brick's order is then read off
/// one sort of the distinct pairs instead of a sort per brick (on the
/// Marschner-Lobb at level 14, that sorting took half the selection).
struct DropOrder {
    /// Per term, the rank of each code (`u32::MAX` where no brick has it).
    rank: Vec<[u32; 256]>,
    /// By rank, the bound and the term.
    pairs: Vec<(f64, u16)>,
}

impl DropOrder {
    /// `None` where `budget` drops nothing.
    fn new(tables: &LocalTables, budget: &Budget, entries: &[Vec<Entry>]) -> Option<Self> {
        if budget.drops_nothing() {
            return None;
        }
        let mut rank = vec![[u32::MAX; 256]; tables.terms.len()];
        let mut distinct = Vec::new();
        for e in entries.iter().flatten() {
            let slot = &mut rank[e.term as usize][e.code as usize];
            if *slot == u32::MAX {
                *slot = 0;
                distinct.push((decode(e.code, tables.scale), e.term, e.code));
            }
        }
        let distinct = by_share(budget, distinct.into_iter());
        for (r, &(_, term, code)) in distinct.iter().enumerate() {
            rank[term as usize][code as usize] = r as u32;
        }
        let pairs = (distinct.into_iter())
            .map(|(bound, term, _)| (bound, term))
            .collect();
        Some(Self { rank, pairs })
    }

    /// A brick's entries in drop order: their ranks marked in `bits` (all
    /// clear before and after; one bit per rank), read back in order.
    fn of<'a>(
        &'a self,
        entries: &[Entry],
        bits: &'a mut Vec<u64>,
    ) -> impl Iterator<Item = (f64, u16)> + 'a {
        bits.resize(self.pairs.len().div_ceil(64), 0);
        for e in entries {
            let r = self.rank[e.term as usize][e.code as usize] as usize;
            bits[r / 64] |= 1 << (r % 64);
        }
        (bits.iter_mut().enumerate()).flat_map(move |(w, word)| {
            let mut set = std::mem::take(word);
            std::iter::from_fn(move || {
                (set != 0).then(|| {
                    let r = 64 * w + set.trailing_zeros() as usize;
                    set &= set - 1;
                    self.pairs[r]
                })
            })
        })
    }
}

/// `(bound, term)` pairs, the cheapest to drop first.
/// Ties go to the smaller bound, then the lower term; `T` rides along.
fn by_share<T>(budget: &Budget, pairs: impl Iterator<Item = (f64, u16, T)>) -> Vec<(f64, u16, T)> {
    let mut pairs: Vec<(f64, (f64, u16, T))> = pairs
        .map(|pair| (budget.share(pair.1, pair.0), pair))
        .collect();
    pairs.sort_unstable_by(|(a, p), (b, q)| {
        (a.total_cmp(b))
            .then(p.0.total_cmp(&q.0))
            .then(p.1.cmp(&q.1))
    });
    pairs.into_iter().map(|(_, pair)| pair).collect()
}

#[cfg(test)]
mod tests {
    use super::{by_share, sorted_union, window_excess, Budget, DropOrder, HashMap, MERGE_UP};
    use super::{decode, LineTolerance, Tolerance};
    use crate::{analytic, Grid, RegularGrid};

    /// Reading a brick's drop order off the one sort of all pairs gives
    /// the set that sorting the brick's own entries gives, for pointwise
    /// and line-integral tolerances.
    #[test]
    fn the_shared_drop_order_keeps_what_a_sort_per_brick_keeps() {
        let grid = Grid::from(RegularGrid::from_function(8, analytic::marschner_lobb).unwrap());
        let tables = grid.local_tables();
        let entries: Vec<_> = (0..tables.bricks()).map(|b| tables.entries.of(b)).collect();
        let line = |integral| LineTolerance {
            integral,
            chord: 3f64.sqrt(),
            speed: [0.3, 0.0, 0.5],
        };
        let tolerances = [
            Tolerance::pointwise(1e-3),
            Tolerance::pointwise(0.05),
            Tolerance {
                pointwise: f64::INFINITY,
                line: Some(line(1e-2)),
            },
            Tolerance {
                pointwise: 0.02,
                line: Some(line(1e-3)),
            },
        ];
        let (mut dropped, mut bits) = (0, Vec::new());
        for tolerance in tolerances {
            let budget = Budget::new(&tables, tolerance);
            let order = DropOrder::new(&tables, &budget, &entries).unwrap();
            for brick in &entries {
                let pairs = brick
                    .iter()
                    .map(|e| (decode(e.code, tables.scale), e.term, ()));
                let sorted = by_share(&budget, pairs)
                    .into_iter()
                    .map(|(b, t, ())| (b, t));
                let expected = budget.drop_in_order(sorted);
                assert_eq!(budget.drop_in_order(order.of(brick, &mut bits)), expected);
                dropped += brick.len() - expected.len();
            }
        }
        assert!(dropped > 0, "no tolerance dropped anything");
    }

    #[test]
    fn a_sorted_union_has_every_term_once() {
        assert_eq!(sorted_union(&[1, 3, 5], &[2, 3, 6]), [1, 2, 3, 5, 6]);
        assert_eq!(sorted_union(&[], &[4]), [4]);
        assert_eq!(sorted_union(&[4, 9], &[]), [4, 9]);
        assert!(sorted_union(&[], &[]).is_empty());
    }

    /// A group is what lies below one node, `MERGE_UP`, ..., 1 splits up:
    /// on the 16³ start, 512 groups of 8 bricks, 1024 of 4, 2048 of 2.
    #[test]
    fn groups_are_the_bricks_below_one_node() {
        let grid = Grid::from(RegularGrid::from_function(6, analytic::blobs).unwrap());
        let tables = grid.local_tables();
        assert_eq!(tables.bricks(), 4096);
        let groups = tables.groups();
        for k in 0..MERGE_UP {
            let mut sizes: HashMap<u32, usize> = HashMap::new();
            for brick in &groups {
                *sizes.entry(brick[k]).or_default() += 1;
            }
            let size = 1 << (MERGE_UP - k);
            assert_eq!(sizes.len(), 4096 / size, "{} splits up", MERGE_UP - k);
            assert!(sizes.values().all(|&n| n == size));
        }
    }

    /// The tent's window bound, by brute force over window starts and
    /// lengths: never exceeded, and tight to 1e-3 of a period.
    #[test]
    fn window_excess_bounds_every_window_of_a_tent_power() {
        let tent = |x: f64| 1.0 - (2.0 * (x - x.floor()) - 1.0).abs();
        for p in 1..=3 {
            let mut worst = f64::NEG_INFINITY;
            for start in 0..50 {
                for length in 1..200 {
                    let (a, length) = (start as f64 / 50.0, length as f64 / 40.0);
                    let n = 2000;
                    let h = length / n as f64;
                    // Midpoint rule, fine enough for the comparison below.
                    let integral: f64 = (0..n)
                        .map(|k| tent(a + (k as f64 + 0.5) * h).powi(p as i32) * h)
                        .sum();
                    let excess = integral - length / (p as f64 + 1.0);
                    worst = worst.max(excess);
                }
            }
            let bound = p as f64 * window_excess(p);
            assert!(worst <= bound + 1e-6, "p = {p}: {worst} > {bound}");
            assert!(worst > bound - 1e-3, "p = {p}: {worst} far below {bound}");
        }
    }
}
