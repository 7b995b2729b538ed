//! Nodal bricks: where a brick keeps much detail, its kept interpolant as
//! values at the nodes of its full grid, walked cell by cell.
//!
//! Inside a dyadic brick of sides `2^-k_j`, every kept basis function of
//! level `l_j <= L_j` (`L_j` the finest level kept there with a nonzero
//! surplus) has its kinks on the planes `m 2^-l_j`, a subset of the planes
//! `m 2^-L_j`: on the brick's full grid of the levels `L` (`2^(L_j - k_j)`
//! cells per dimension, one if `L_j <= k_j`) the kept interpolant is
//! trilinear in every cell ([`crate::ray::cells`]). Its values at the
//! `prod_j (2^(L_j - k_j) + 1)` nodes (a *nodal block*) say everything, and
//! a ray through the brick costs one cubic per cell it crosses instead of
//! one update per kept subspace at each plane: the walk is exactly what the
//! kept subspaces give, so a tolerance's bound ([`LocalTables::error_bound`])
//! holds unchanged.
//!
//! Which bricks: those where the cost model saves the most per byte, while
//! the blocks fit the budget ([`LocalTables::set_nodal_budget`]). A random
//! ray through a brick of volume `V` and surface `S` (Cauchy-Crofton, as
//! for the tree) crosses about `1 + 2V/S sum_j (cells_j - 1) 2^k_j` cells,
//! each costing [`CELL_COST`] updates, against the term walk's
//! [`WalkCost::per_ray`] plus a refresh; the saving is weighted by `S`,
//! the chance that a ray meets the brick.
//!
//! The values, per brick: along each dimension, every 1D function of a kept
//! slot that meets the brick, restricted to it, is piecewise linear on the
//! brick's nodes; its coefficients in the brick's own hierarchical basis
//! (the two end nodes' linear functions and the hats of the interior
//! dyadic nodes) come from its nodal values (`g(m) - (g(m - h) + g(m + h))
//! / 2`): one coefficient for a hat finer than the brick, the two end
//! values for a function linear on it, a chain for modlinear's
//! extrapolated ones. Each kept point meeting the brick (found by one
//! descent of the tree per grid point) adds its surplus times the tensor
//! product of its three coefficient lists to the block, which is then
//! dehierarchized along each dimension (`u(m) += (u(m - h) + u(m + h)) / 2`,
//! coarse to fine): `O(points + 3 nodes)` per brick, on every core. On the
//! MNI152 adaptive grid: 512 MiB (2731 bricks) in 0.9 s, all 4508 bricks
//! (6.9 GB) in 5-7 s, on 2 threads.
//!
//! f64 only: the MNI152 grid's values reach 248, so f32's relative rounding
//! of 6e-8 (1.5e-5 per stored value there) would miss tolerance 0's
//! exactness, 1e-12 of the range (2.5e-10), by a factor of 6e4.
//!
//! A new selection (an X-ray frame's line tolerance changes with the
//! camera) reuses the blocks of the one before where a brick holds the
//! same terms, so only the bricks whose kept set changed are rebuilt.
use super::{mean_extent, Candidate as Support, LocalTables, Selection, WalkCost};
use super::{LEAF, REFRESH_COST, UNIT};
use crate::basis::{slot_level, Basis, SLOTS};
use crate::ray::cells::{Lattice, LatticeAxis};
use crate::ray::Term;
use crate::{Grid, GridPoint, DIM};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The default memory for nodal blocks per process: 512 MiB.
pub const DEFAULT_NODAL_BUDGET: usize = 512 << 20;

/// Cost of walking one cell of a nodal block, in units of a term walk's
/// update (the unit of [`WalkCost`]). Measured with
/// `cargo test --release -p sparse-grid --lib cell_cost_ratio -- --ignored --nocapture`
/// (one thread, 200 x 200 parallel rays in raster order, as a frame traces
/// them; the 2-core machine shared, so +-30 %): blobs level 7 (regular)
/// 105 ns per cell against 12.4 ns per term of the global walk (8.5), the
/// jump grid (adaptive, hashed surpluses) 121 against 16.7 (7.3). A cell
/// costs more than its arithmetic (about 50 ns on one 65³ lattice, six
/// divisions) because each brick's block is its own allocation, 100x the
/// size of the surpluses it replaces, so entering a brick misses the cache.
pub(crate) const CELL_COST: f64 = 8.0;

const NONE: u32 = u32::MAX;

/// One brick's nodal values: `(cells_j + 1)` nodes per dimension, x
/// fastest.
#[derive(Clone, Default)]
pub(crate) struct Block {
    values: Vec<f64>,
    cells: [usize; DIM],
}

impl Block {
    /// The block over the box `[low, high]` (the brick's).
    pub(crate) fn lattice(&self, low: [f64; DIM], high: [f64; DIM]) -> Lattice<'_, f64> {
        let axes = std::array::from_fn(|j| LatticeAxis::spanning(low[j], high[j], self.cells[j]));
        Lattice::dense(&self.values, axes)
    }
}

/// The nodal blocks of one selection, by brick.
#[derive(Clone, Default)]
pub(crate) struct NodalBricks {
    /// Per brick, its block's number, [`NONE`] if it walks terms.
    brick_block: Vec<u32>,
    blocks: Vec<Block>,
    /// Per block, its brick and the terms it holds (by term): a later
    /// selection that keeps the same there reuses the block.
    keys: Vec<(u32, Vec<u16>)>,
    /// Blocks taken over from the selection before.
    pub(crate) reused: usize,
    /// Seconds it took to choose and compute the blocks.
    pub(crate) build_seconds: f64,
}

impl std::fmt::Debug for NodalBricks {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "NodalBricks({} blocks, {} reused, {} bytes, {:.3} s)",
            self.blocks.len(),
            self.reused,
            self.bytes(),
            self.build_seconds
        )
    }
}

impl NodalBricks {
    /// Brick `b`'s block, if it has one.
    #[inline]
    pub(crate) fn block(&self, b: u32) -> Option<&Block> {
        match self.brick_block.get(b as usize) {
            Some(&k) if k != NONE => Some(&self.blocks[k as usize]),
            _ => None,
        }
    }

    pub(crate) fn len(&self) -> usize {
        self.blocks.len()
    }

    /// Heap bytes of the values.
    pub(crate) fn bytes(&self) -> usize {
        self.blocks
            .iter()
            .map(|b| b.values.len() * 8)
            .sum::<usize>()
            + self.brick_block.len() * 4
    }
}

/// The nodal bricks of an earlier selection, kept for their blocks (a
/// copy of the tables starts without).
#[derive(Default)]
pub(crate) struct Previous(std::sync::Mutex<Option<NodalBricks>>);

impl Previous {
    pub(crate) fn keep(&mut self, old: NodalBricks) {
        *self.0.get_mut().unwrap_or_else(|e| e.into_inner()) = Some(old);
    }

    pub(crate) fn take(&self) -> Option<NodalBricks> {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).take()
    }
}

impl Clone for Previous {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl std::fmt::Debug for Previous {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Previous")
    }
}

/// A brick the cost model would make nodal: its cells, and what it saves
/// per byte.
struct Candidate {
    brick: u32,
    cells: [usize; DIM],
    bytes: usize,
    saving: f64,
}

/// Runs `f(0..count)` on every core, items handed out in chunks; the
/// results in order.
fn in_parallel<T: Send>(count: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let next = AtomicUsize::new(0);
    const CHUNK: usize = 16;
    let mut done: Vec<(usize, Vec<T>)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads.min(count.div_ceil(CHUNK)).max(1))
            .map(|_| {
                scope.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let start = next.fetch_add(CHUNK, Ordering::Relaxed);
                        if start >= count {
                            return mine;
                        }
                        let end = (start + CHUNK).min(count);
                        mine.push((start, (start..end).map(&f).collect()));
                    }
                })
            })
            .collect();
        (workers.into_iter())
            .flat_map(|w| w.join().expect("a nodal worker panicked"))
            .collect()
    });
    done.sort_unstable_by_key(|(start, _)| *start);
    done.into_iter().flat_map(|(_, items)| items).collect()
}

impl LocalTables {
    /// The kept terms of brick `b` under `selection` that have a nonzero
    /// surplus there, by term.
    fn kept_present(&self, selection: &Selection, b: usize) -> Vec<u16> {
        let kept = &selection.kept[selection.brick_kept[b] as usize].all;
        let mut kept = kept.iter().peekable();
        let mut both = Vec::new();
        for e in self.entries.of(b) {
            while kept.next_if(|&&t| t < e.term).is_some() {}
            if kept.next_if_eq(&&e.term).is_some() {
                both.push(e.term);
            }
        }
        both
    }

    /// Whether brick `b` would save walking time as a nodal block, and how
    /// much per byte.
    fn nodal_candidate(
        &self,
        selection: &Selection,
        costs: &[WalkCost],
        b: usize,
    ) -> Option<Candidate> {
        let level = self.entries.level(b).map(u32::from);
        let present = self.kept_present(selection, b);
        let mut finest = [0u32; DIM];
        for &t in &present {
            for (j, finest) in finest.iter_mut().enumerate() {
                *finest = (*finest).max(self.terms[t as usize].level(j));
            }
        }
        let cells: [usize; DIM] = std::array::from_fn(|j| 1 << finest[j].saturating_sub(level[j]));
        let set = selection.brick_kept[b] as usize;
        let extent = mean_extent(level);
        let terms = costs[set].per_ray(level.map(|l| l as u8))
            + REFRESH_COST * selection.kept[set].len() as f64;
        let crossed: f64 = (0..DIM)
            .map(|j| (cells[j] - 1) as f64 * (level[j] as f64).exp2())
            .sum();
        let nodal = CELL_COST * (1.0 + extent * crossed);
        let side = level.map(|l| (-(l as f64)).exp2());
        let surface = 2.0 * (side[0] * side[1] + side[1] * side[2] + side[0] * side[2]);
        let bytes = 8 * cells.iter().map(|c| c + 1).product::<usize>();
        (terms > nodal || self.nodal_everywhere).then(|| Candidate {
            brick: b as u32,
            cells,
            bytes,
            saving: (terms - nodal).max(0.0) * surface / bytes as f64,
        })
    }

    /// The nodal blocks of `selection` within `budget` bytes, the largest
    /// savings per byte first, of `grid` (whose tables these are); the
    /// blocks of `previous` are reused where a brick holds the same terms.
    pub(super) fn nodal_bricks(
        &self,
        selection: &Selection,
        grid: &Grid,
        budget: usize,
        previous: Option<NodalBricks>,
    ) -> NodalBricks {
        let started = std::time::Instant::now();
        let bricks = self.bricks();
        if budget == 0 {
            return NodalBricks::default();
        }
        let costs: Vec<WalkCost> = (selection.kept.iter())
            .map(|kept| WalkCost::of(&self.terms, kept.all.iter().copied()))
            .collect();
        let mut candidates: Vec<Candidate> =
            in_parallel(bricks, |b| self.nodal_candidate(selection, &costs, b))
                .into_iter()
                .flatten()
                .collect();
        candidates.sort_unstable_by(|a, b| b.saving.total_cmp(&a.saving));
        let mut left = budget;
        candidates.retain(|c| {
            let fits = c.bytes <= left;
            if fits {
                left -= c.bytes;
            }
            fits
        });
        // Largest first, so that no thread is left with a big one at the end.
        candidates.sort_unstable_by_key(|c| std::cmp::Reverse(c.bytes));
        let keys: Vec<(u32, Vec<u16>)> = in_parallel(candidates.len(), |k| {
            let brick = candidates[k].brick;
            (brick, self.kept_present(selection, brick as usize))
        });
        // Blocks of the selection before that hold the same terms.
        let mut blocks: Vec<Option<Block>> = vec![None; candidates.len()];
        if let Some(mut previous) = previous {
            let old: std::collections::HashMap<&(u32, Vec<u16>), usize> = previous
                .keys
                .iter()
                .enumerate()
                .map(|(k, key)| (key, k))
                .collect();
            for (key, block) in keys.iter().zip(&mut blocks) {
                if let Some(&k) = old.get(key) {
                    *block = Some(std::mem::take(&mut previous.blocks[k]));
                }
            }
        }
        let reused = blocks.iter().filter(|b| b.is_some()).count();
        let missing: Vec<usize> = (0..blocks.len()).filter(|&k| blocks[k].is_none()).collect();
        // The points of the bricks to build, by their number in `missing`.
        let mut brick_block = vec![NONE; bricks];
        for (m, &k) in missing.iter().enumerate() {
            brick_block[candidates[k].brick as usize] = m as u32;
        }
        let points = match grid {
            Grid::Regular(g) => self.points_meeting(&brick_block, g.points_by_subspace()),
            Grid::Adaptive(g) => self.points_meeting(&brick_block, g.points_by_subspace()),
        };
        let built = in_parallel(missing.len(), |m| {
            let k = missing[m];
            let c = &candidates[k];
            let mut kept = vec![false; self.terms.len()];
            for &t in &keys[k].1 {
                kept[t as usize] = true;
            }
            let (low, high) = self.entries.brick_box(c.brick as usize);
            BlockBuilder {
                basis: grid.basis(),
                terms: &self.terms,
                low,
                high,
                cells: c.cells,
            }
            .build(&points[m], &kept)
        });
        for (k, block) in missing.into_iter().zip(built) {
            blocks[k] = Some(block);
        }
        let mut brick_block = vec![NONE; bricks];
        for (k, c) in candidates.iter().enumerate() {
            brick_block[c.brick as usize] = k as u32;
        }
        NodalBricks {
            brick_block,
            blocks: blocks.into_iter().map(|b| b.expect("built")).collect(),
            keys,
            reused,
            build_seconds: started.elapsed().as_secs_f64(),
        }
    }
}

/// A grid point as a block needs it: its term, its packed indices
/// (`k_j = (i_j - 1) / 2`, 0 at level 0) and its surplus.
#[derive(Clone, Copy)]
struct Point {
    term: u16,
    packed: [u32; DIM],
    surplus: f64,
}

impl LocalTables {
    /// Per block (numbered by `brick_block`), the points with a nonzero
    /// surplus whose support meets its brick (overlapping it by more than a
    /// point): one descent of the tree per point.
    fn points_meeting(
        &self,
        brick_block: &[u32],
        points: impl Iterator<Item = (usize, GridPoint, f64)>,
    ) -> Vec<Vec<Point>> {
        let blocks = brick_block.iter().filter(|&&k| k != NONE).count();
        let mut meeting = vec![Vec::new(); blocks];
        let unit = (1u64 << UNIT) as f64;
        let mut stack = Vec::new();
        for (term, point, surplus) in points.filter(|p| p.2 != 0.0) {
            let support = Support::new(term as u16, &point, 0.0);
            let packed = std::array::from_fn(|j| point.index[j].saturating_sub(1) / 2);
            stack.push(0u32);
            while let Some(n) = stack.pop() {
                let node = self.nodes[n as usize];
                if node.dim == LEAF {
                    if let Some(&k) = brick_block.get(node.next as usize).filter(|&&k| k != NONE) {
                        meeting[k as usize].push(Point {
                            term: term as u16,
                            packed,
                            surplus,
                        });
                    }
                    continue;
                }
                let j = node.dim as usize;
                if (support.low[j] as f64) < node.mid * unit {
                    stack.push(node.next);
                }
                if (support.high[j] as f64) > node.mid * unit {
                    stack.push(node.next + 1);
                }
            }
        }
        meeting
    }
}

/// The 1D functions of one slot that meet a brick, restricted to it: the
/// first one's packed index, and each one's coefficients `(node, weight)`
/// in the brick's hierarchical basis.
type Restricted = (usize, Vec<Vec<(usize, f64)>>);

/// What computing one brick's block needs.
struct BlockBuilder<'a> {
    basis: Basis,
    terms: &'a [Term],
    /// The brick's box, in units of `2^-UNIT`.
    low: [u32; DIM],
    high: [u32; DIM],
    cells: [usize; DIM],
}

impl BlockBuilder<'_> {
    /// The block of `points` (those meeting the brick) of the terms
    /// `kept` there ([module docs](self)).
    fn build(&self, points: &[Point], kept: &[bool]) -> Block {
        let nodes = self.cells.map(|c| c + 1);
        let stride = [1, nodes[0], nodes[0] * nodes[1]];
        // Zeros written, not calloc's zero pages: on those, the first read
        // maps a shared page and the first write then copies it and flushes
        // every core's TLB (on the MNI152 grid, most of the build's time).
        let mut values = Vec::new();
        values.resize(nodes.iter().product(), std::hint::black_box(0.0));
        // Per dimension and slot, the restrictions of its functions that
        // meet the brick (computed for the slots kept).
        let mut restricted: [Vec<Option<Restricted>>; DIM] =
            std::array::from_fn(|_| vec![None; SLOTS]);
        for point in points.iter().filter(|p| kept[p.term as usize]) {
            let term = &self.terms[point.term as usize];
            let mut coefficients: [&[(usize, f64)]; DIM] = [&[]; DIM];
            for (j, restricted) in restricted.iter_mut().enumerate() {
                let slot = term.slot[j];
                let (first, functions) =
                    restricted[slot as usize].get_or_insert_with(|| self.restrict(j, slot));
                // Every function whose support meets the brick is there.
                let k = point.packed[j] as usize - *first;
                coefficients[j] = &functions[k];
            }
            let [cx, cy, cz] = coefficients;
            for &(mz, wz) in cz {
                for &(my, wy) in cy {
                    let row = my * stride[1] + mz * stride[2];
                    let weight = point.surplus * wy * wz;
                    for &(mx, wx) in cx {
                        values[row + mx] += weight * wx;
                    }
                }
            }
        }
        for j in 0..DIM {
            dehierarchize(&mut values, nodes, j);
        }
        Block {
            values,
            cells: self.cells,
        }
    }

    /// The functions of `slot` along `j` that meet the brick (a support
    /// overlapping it by more than a point), restricted to it.
    fn restrict(&self, j: usize, slot: u8) -> Restricted {
        let (low, high) = (self.low[j], self.high[j]);
        let l = slot_level(slot);
        let packed = match l {
            0 => 0..1,
            // Supports `(2k w, (2k + 2) w)` with `w = 2^(UNIT - l)`.
            _ => {
                let width = 2u64 << (UNIT - l);
                let first = low as u64 / width;
                let last = (high as u64).div_ceil(width).min(1 << (l - 1));
                first as usize..last as usize
            }
        };
        let cells = self.cells[j];
        let spacing = (high - low) / cells as u32;
        let unit = (1u64 << UNIT) as f64;
        let first = packed.start;
        let functions = packed
            .map(|k| {
                // The nodes of its support, where it can be nonzero.
                let (start, end) = match l {
                    0 => (low, high),
                    _ => {
                        let w = 1u32 << (UNIT - l);
                        (
                            (2 * k as u32 * w).max(low),
                            ((2 * k as u32 + 2) * w).min(high),
                        )
                    }
                };
                let support =
                    (start - low).div_ceil(spacing) as usize..=((end - low) / spacing) as usize;
                // Node positions are dyadic: exact.
                let g = |m: usize| {
                    if !support.contains(&m) {
                        return 0.0;
                    }
                    let factor = self
                        .basis
                        .factor(slot, (low + m as u32 * spacing) as f64 / unit);
                    if factor.packed == k {
                        factor.value
                    } else {
                        0.0
                    }
                };
                // Zero at both ends of its support (a hat finer than the
                // brick), its coefficients vanish outside; else (linear on
                // the brick, or modlinear's 2 at a face) any node may have
                // one.
                let nodes = match g(*support.start()) == 0.0 && g(*support.end()) == 0.0 {
                    true => support.clone(),
                    false => 0..=cells,
                };
                hierarchize(g, cells, nodes)
            })
            .collect();
        (first, functions)
    }
}

/// The coefficients of nodal values `g` (at nodes `0..=cells`, `cells` a
/// power of 2) in the hierarchical basis of the nodes: the two ends' linear
/// functions and the hats of the interior nodes; the nonzero ones among
/// `nodes`.
fn hierarchize(
    g: impl Fn(usize) -> f64,
    cells: usize,
    nodes: std::ops::RangeInclusive<usize>,
) -> Vec<(usize, f64)> {
    nodes
        .filter_map(|m| {
            let coefficient = if m == 0 || m == cells {
                g(m)
            } else {
                let h = 1 << m.trailing_zeros();
                g(m) - 0.5 * (g(m - h) + g(m + h))
            };
            (coefficient != 0.0).then_some((m, coefficient))
        })
        .collect()
}

/// Hierarchical coefficients to nodal values along dimension `j` of a
/// block with `nodes` per dimension (x fastest), coarse to fine: node `m`
/// of `j` gains the mean of its parents `m -+ h`, a whole contiguous run
/// of the faster dimensions at once.
fn dehierarchize(values: &mut [f64], nodes: [usize; DIM], j: usize) {
    let inner: usize = nodes[..j].iter().product();
    let span = inner * nodes[j];
    let last = nodes[j] - 1;
    for block in values.chunks_exact_mut(span) {
        let mut h = last / 2;
        while h >= 1 {
            for m in (h..last).step_by(2 * h) {
                let (before, rest) = block.split_at_mut(m * inner);
                let (node, after) = rest.split_at_mut(inner);
                let lower = &before[(m - h) * inner..][..inner];
                let upper = &after[(h - 1) * inner..][..inner];
                for ((v, a), b) in node.iter_mut().zip(lower).zip(upper) {
                    *v += 0.5 * (a + b);
                }
            }
            h /= 2;
        }
    }
}
