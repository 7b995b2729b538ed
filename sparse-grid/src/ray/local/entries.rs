//! How the local bounds are stored: which subspaces each brick has, and a
//! byte per bound.
//!
//! A subspace's functions have disjoint supports, the dyadic cells of level
//! `l_j - 1` along each dimension; a brick at least that fine meets one of
//! them, a coarser brick the cells it holds. So a subspace's local bound in
//! any brick is the largest of its bounds per cell over the cells the brick
//! meets, and storing one code per cell (at the deepest brick's level where
//! that is coarser) gives every brick's bound, exactly, for at most one
//! byte per grid point. A subspace with few points (adaptive grids) stores
//! instead one code per brick it is present in, whichever is smaller.
//!
//! A subspace stored by cell is present in a brick where one of the cells
//! it meets holds a point. The others are listed per brick, and bricks
//! share their lists.

use super::{encode, Brick, Candidate, UNIT};
use crate::DIM;
use std::collections::HashMap;

/// One subspace present in a brick, with its local bound's code.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Entry {
    pub term: u16,
    pub code: u8,
}

/// The code of a cell in which the subspace has no point (bounds use
/// `0..=254`).
const EMPTY: u8 = u8::MAX;

/// A subspace's codes by cell: cells of side `2^-level[j]`, row-major
/// from `start` in [`BrickEntries::cells`].
#[derive(Clone, Copy, Debug)]
struct Cells {
    start: u32,
    level: [u8; DIM],
}

impl Cells {
    /// Per dimension, the first cell a box at `low` with sides
    /// `2^-level` meets, and how many it meets.
    fn meeting(&self, low: [u32; DIM], level: [u8; DIM]) -> [(usize, usize); DIM] {
        std::array::from_fn(|j| {
            let r = self.level[j];
            let first = (low[j] >> (UNIT - r as u32)) as usize;
            (first, 1usize << r.saturating_sub(level[j]))
        })
    }

    fn row_major(&self, cell: [usize; DIM]) -> usize {
        let side = self.level.map(|r| 1usize << r);
        self.start as usize + (cell[0] * side[1] + cell[1]) * side[2] + cell[2]
    }
}

/// The local bounds of every brick, by term ([module docs](self)).
#[derive(Clone, Debug, Default)]
pub(super) struct BrickEntries {
    /// Per brick, its list of present terms stored per brick.
    list: Vec<u32>,
    /// The distinct lists of such terms, by term, and where each starts in
    /// `terms` (one more start than lists).
    list_starts: Vec<u32>,
    terms: Vec<u16>,
    /// How many (brick, present term) pairs there are.
    pairs: usize,
    /// Per brick, its lowest corner (units of `2^-UNIT`) and, per
    /// dimension, `l` of its side `2^-l`.
    low: Vec<[u32; DIM]>,
    level: Vec<[u8; DIM]>,
    /// Per term, its cells, if it is stored by cell.
    by_cell: Vec<Option<Cells>>,
    cells: Vec<u8>,
    /// Per brick `b`, the codes of its list's terms that are stored per
    /// brick, in list order: `codes[code_starts[b]..code_starts[b + 1]]`.
    code_starts: Vec<u32>,
    codes: Vec<u8>,
}

impl BrickEntries {
    /// The entries of `bricks`, given each brick's present terms (by term)
    /// and the candidates they come from (`scale` as in [`encode`]).
    pub(super) fn new(
        bricks: &[Brick],
        present: &[Vec<Entry>],
        candidates: &[Candidate],
        terms: usize,
        scale: f64,
    ) -> Self {
        let deepest: [u32; DIM] =
            std::array::from_fn(|j| bricks.iter().map(|b| b.level[j]).max().unwrap_or(0));
        let mut pairs = vec![0usize; terms];
        for e in present.iter().flatten() {
            pairs[e.term as usize] += 1;
        }
        let mut cell_level: Vec<Option<[u8; DIM]>> = vec![None; terms];
        for c in candidates {
            cell_level[c.term as usize].get_or_insert_with(|| {
                std::array::from_fn(|j| c.support_level(j).min(deepest[j]) as u8)
            });
        }
        let mut entries = Self {
            by_cell: vec![None; terms],
            ..Self::default()
        };
        let mut next = 0usize;
        for (t, level) in cell_level.iter().enumerate() {
            let Some(level) = *level else { continue };
            let count = level.iter().map(|&l| l as u32).sum::<u32>();
            if count < usize::BITS - 1 && 1 << count <= pairs[t] {
                entries.by_cell[t] = Some(Cells {
                    start: next as u32,
                    level,
                });
                next += 1 << count;
            }
        }
        entries.pairs = present.iter().map(Vec::len).sum();
        entries.cells = vec![EMPTY; next];
        for c in candidates {
            if let Some(cells) = entries.by_cell[c.term as usize] {
                let cell =
                    cells.row_major(cells.meeting(c.low, cells.level).map(|(first, _)| first));
                let code = &mut entries.cells[cell];
                *code = (*code).min(encode(c.bound, scale));
            }
        }
        let mut lists = HashMap::new();
        entries.code_starts.push(0);
        entries.list_starts.push(0);
        for (brick, present) in bricks.iter().zip(present) {
            entries.push(brick, present, &mut lists);
        }
        entries
    }

    /// Appends a brick with these entries, sorted by term.
    fn push(&mut self, brick: &Brick, entries: &[Entry], lists: &mut HashMap<Vec<u16>, u32>) {
        let per_brick: Vec<Entry> = (entries.iter().copied())
            .filter(|e| self.by_cell[e.term as usize].is_none())
            .collect();
        let terms: Vec<u16> = per_brick.iter().map(|e| e.term).collect();
        self.codes.extend(per_brick.iter().map(|e| e.code));
        self.code_starts.push(self.codes.len() as u32);
        let list = *lists.entry(terms).or_insert_with_key(|terms| {
            self.terms.extend_from_slice(terms);
            self.list_starts.push(self.terms.len() as u32);
            self.list_starts.len() as u32 - 2
        });
        self.list.push(list);
        self.low.push(brick.low);
        self.level.push(brick.level.map(|l| l as u8));
    }

    /// The present terms of brick `b` with their codes, by term.
    pub(super) fn of(&self, b: usize) -> Vec<Entry> {
        let list = self.list[b] as usize;
        let terms =
            &self.terms[self.list_starts[list] as usize..self.list_starts[list + 1] as usize];
        let codes = &self.codes[self.code_starts[b] as usize..self.code_starts[b + 1] as usize];
        let per_brick = (terms.iter().zip(codes)).map(|(&term, &code)| Entry { term, code });
        let by_cell = (self.by_cell.iter().enumerate()).filter_map(|(term, cells)| {
            let code = self.largest_bound((*cells)?, b);
            (code != EMPTY).then_some(Entry {
                term: term as u16,
                code,
            })
        });
        let mut entries: Vec<Entry> = per_brick.chain(by_cell).collect();
        // Two sorted runs; one of them is mostly empty.
        if !terms.is_empty() && terms.len() < entries.len() {
            entries.sort_unstable_by_key(|e| e.term);
        }
        entries
    }

    /// The code of the largest bound (the smallest code) of the cells that
    /// brick `b` meets.
    fn largest_bound(&self, cells: Cells, b: usize) -> u8 {
        let [(x, nx), (y, ny), (z, nz)] = cells.meeting(self.low[b], self.level[b]);
        if nx * ny * nz == 1 {
            // A brick inside one cell: the usual case.
            return self.cells[cells.row_major([x, y, z])];
        }
        let mut code = EMPTY;
        for i in x..x + nx {
            for k in y..y + ny {
                let row = cells.row_major([i, k, z]);
                code = (self.cells[row..row + nz].iter().copied()).fold(code, u8::min);
            }
        }
        code
    }

    /// Brick `b`'s lowest and highest corner, in units of `2^-UNIT`.
    pub(super) fn brick_box(&self, b: usize) -> ([u32; DIM], [u32; DIM]) {
        let low = self.low[b];
        let high = std::array::from_fn(|j| low[j] + (1 << (UNIT - self.level[b][j] as u32)));
        (low, high)
    }

    /// Per dimension, `l` of brick `b`'s side `2^-l`.
    pub(super) fn level(&self, b: usize) -> [u8; DIM] {
        self.level[b]
    }

    pub(super) fn bricks(&self) -> usize {
        self.list.len()
    }

    /// How many (brick, present term) pairs there are.
    pub(super) fn pairs(&self) -> usize {
        self.pairs
    }

    pub(super) fn heap_bytes(&self) -> usize {
        self.list.len() * 4
            + self.list_starts.len() * 4
            + self.terms.len() * 2
            + self.low.len() * 4 * DIM
            + self.level.len() * DIM
            + self.by_cell.len() * std::mem::size_of::<Option<Cells>>()
            + self.cells.len()
            + self.code_starts.len() * 4
            + self.codes.len()
    }
}

#[cfg(test)]
mod tests {
    use super::super::{encode, LocalOptions};
    use super::Entry;
    use crate::{analytic, Grid, RegularGrid, DIM};

    /// Every brick's stored entries are, by brute force over the grid's
    /// points, the terms whose supports meet it, each with the code of its
    /// largest bound there. A regular grid (its bricks coarser than most
    /// subspaces' cells) and an adaptive one (a tree deeper than its start,
    /// and subspaces stored per brick), so that both storages and bricks
    /// both coarser and finer than the cells are met.
    #[test]
    fn each_brick_gets_the_largest_bound_of_the_points_meeting_it() {
        let regular = RegularGrid::from_function(6, analytic::blobs).unwrap();
        let adaptive = super::super::jump_grid();
        let options = LocalOptions {
            min_depth: 2,
            max_bricks: 3000,
        };
        let cases = [
            (regular.local_candidates(), Grid::from(regular)),
            (
                adaptive.local_candidates(&adaptive.present_subspaces()),
                Grid::from(adaptive),
            ),
        ];
        for (k, (candidates, grid)) in cases.into_iter().enumerate() {
            let tables = grid.local_tables_with(options);
            let entries = &tables.entries;
            let (mut by_cell, mut per_brick, mut deeper) = (0, 0, 0);
            for b in 0..entries.bricks() {
                let (low, high) = entries.brick_box(b);
                deeper += (entries.level[b].iter().any(|&l| l > 2)) as usize;
                let mut largest = vec![0.0f64; tables.terms.len()];
                for c in &candidates {
                    // Open supports, closed bricks.
                    if (0..DIM).all(|j| c.low[j] < high[j] && c.high[j] > low[j]) {
                        let bound = &mut largest[c.term as usize];
                        *bound = bound.max(c.bound);
                    }
                }
                let expected: Vec<Entry> = (largest.iter().enumerate())
                    .filter(|(_, &bound)| bound > 0.0)
                    .map(|(t, &bound)| Entry {
                        term: t as u16,
                        code: encode(bound, tables.scale),
                    })
                    .collect();
                let stored = entries.of(b);
                assert_eq!(stored, expected, "grid {k}, brick {b}");
                for e in &stored {
                    match entries.by_cell[e.term as usize] {
                        Some(_) => by_cell += 1,
                        None => per_brick += 1,
                    }
                }
            }
            assert!(by_cell > 0, "grid {k}: nothing stored by cell");
            if k == 1 {
                assert!(deeper > 0, "the adaptive grid has no brick below the start");
                assert!(per_brick > 0, "the adaptive grid stores nothing per brick");
            }
        }
    }
}
