//! The uniform start's candidates, merged per half-brick cell.
//!
//! A coarse subspace's support spans many bricks of the uniform start, so
//! handing every point to every brick it meets costs far more than the
//! points (the blobs at level 12: 12 million hand-outs for 274 k points). A
//! start brick needs of a subspace only its largest bound there and in
//! which of the brick's halves it has points ([`super::Builder::best_split`]).
//! Both are kept exactly if the points of one subspace are merged per cell
//! of level `min(l_j - 1, start_j + 1)`: their support cells where those
//! are coarser than a half-brick, else the half-bricks they lie in. Where
//! the tree splits a start brick further, its merged candidates are
//! expanded back into their points ([`Merged::members`]).

use super::{Candidate, UNIT};
use crate::DIM;
use std::collections::HashMap;

/// The candidates merged per cell, and the points each came from.
#[derive(Default)]
pub(super) struct Merged {
    /// One per (term, cell): the cell's box, the term and the largest bound.
    pub candidates: Vec<Candidate>,
    /// The members of merged candidate `m`:
    /// `members[starts[m] as usize..starts[m + 1] as usize]`.
    starts: Vec<u32>,
    members: Vec<u32>,
}

impl Merged {
    /// Merges `candidates` for start bricks of sides `2^-start[j]`.
    pub fn new(candidates: &[Candidate], start: [u32; DIM]) -> Self {
        let mut merged: Vec<Candidate> = Vec::new();
        let mut merged_of = vec![0u32; candidates.len()];
        // A term's cells are numbered row-major: densely where it has about
        // as many points as cells (every subspace of a regular grid), by a
        // hash map where it has far fewer.
        let mut dense: Vec<u32> = Vec::new();
        let mut sparse: HashMap<(u16, usize), u32, ahash::RandomState> = HashMap::default();
        let mut first = 0;
        while first < candidates.len() {
            let term = candidates[first].term;
            let run = (candidates[first..].iter())
                .take_while(|c| c.term == term)
                .count();
            let c = &candidates[first];
            let level: [u32; DIM] = std::array::from_fn(|j| c.support_level(j).min(start[j] + 1));
            let cells = 1usize << level.iter().sum::<u32>();
            let use_dense = cells <= 4 * run + 4096;
            if use_dense {
                dense.clear();
                dense.resize(cells, u32::MAX);
            }
            for (c, m) in (candidates[first..first + run].iter()).zip(&mut merged_of[first..]) {
                let cell: [u32; DIM] = std::array::from_fn(|j| c.low[j] >> (UNIT - level[j]));
                let index = (((cell[0] as usize) << level[1] | cell[1] as usize) << level[2])
                    | cell[2] as usize;
                let slot = match use_dense {
                    true => &mut dense[index],
                    false => sparse.entry((term, index)).or_insert(u32::MAX),
                };
                if *slot == u32::MAX {
                    *slot = merged.len() as u32;
                    merged.push(Candidate {
                        low: std::array::from_fn(|j| cell[j] << (UNIT - level[j])),
                        high: std::array::from_fn(|j| (cell[j] + 1) << (UNIT - level[j])),
                        term,
                        bound: 0.0,
                    });
                }
                *m = *slot;
                let bound = &mut merged[*slot as usize].bound;
                *bound = bound.max(c.bound);
            }
            first += run;
        }
        // Counting sort of the points by their merged candidate.
        let mut starts = vec![0u32; merged.len() + 1];
        for &m in &merged_of {
            starts[m as usize + 1] += 1;
        }
        for m in 0..merged.len() {
            starts[m + 1] += starts[m];
        }
        let mut next = starts.clone();
        let mut members = vec![0u32; candidates.len()];
        for (c, &m) in merged_of.iter().enumerate() {
            members[next[m as usize] as usize] = c as u32;
            next[m as usize] += 1;
        }
        Self {
            candidates: merged,
            starts,
            members,
        }
    }

    /// The points merged into the candidates `merged`.
    pub fn members(&self, merged: &[u32]) -> Vec<u32> {
        let range = |m: u32| self.starts[m as usize] as usize..self.starts[m as usize + 1] as usize;
        let mut members = Vec::with_capacity(merged.iter().map(|&m| range(m).len()).sum());
        for &m in merged {
            members.extend_from_slice(&self.members[range(m)]);
        }
        members
    }
}

#[cfg(test)]
mod tests {
    use super::{Candidate, Merged, UNIT};
    use crate::{analytic, RegularGrid, DIM};
    use std::collections::BTreeMap;

    /// Per term present in the box `low..high`, its largest bound and in
    /// which halves it is (bit `2j` lower, `2j + 1` upper along `j`).
    fn seen(
        candidates: &[Candidate],
        low: [u32; DIM],
        high: [u32; DIM],
    ) -> BTreeMap<u16, (u64, u8)> {
        let mut seen = BTreeMap::new();
        for c in candidates {
            if (0..DIM).all(|j| c.low[j] < high[j] && c.high[j] > low[j]) {
                let mut halves = 0;
                for j in 0..DIM {
                    let mid = (low[j] + high[j]) / 2;
                    halves |= ((c.low[j] < mid) as u8) << (2 * j);
                    halves |= ((c.high[j] > mid) as u8) << (2 * j + 1);
                }
                let entry = seen.entry(c.term).or_insert((0u64, 0u8));
                entry.0 = entry.0.max(c.bound.to_bits());
                entry.1 |= halves;
            }
        }
        seen
    }

    /// Every start brick sees, of the merged candidates, what it sees of
    /// the points themselves: the same terms, largest bounds and halves;
    /// and every point is the member of exactly one merged candidate.
    #[test]
    fn a_start_brick_sees_the_same_in_merged_candidates_as_in_the_points() {
        let regular = RegularGrid::from_function(7, analytic::blobs).unwrap();
        let adaptive = super::super::jump_grid();
        let cases = [
            regular.local_candidates(),
            adaptive.local_candidates(&adaptive.present_subspaces()),
        ];
        for (k, candidates) in cases.iter().enumerate() {
            for start in [[0, 0, 0], [2, 2, 2], [3, 1, 2]] {
                let merged = Merged::new(candidates, start);
                assert!(
                    merged.candidates.len() < candidates.len(),
                    "case {k}: nothing merged"
                );
                let all: Vec<u32> = (0..merged.candidates.len() as u32).collect();
                let mut members = merged.members(&all);
                members.sort_unstable();
                assert!(members.iter().copied().eq(0..candidates.len() as u32));
                let side = start.map(|s| 1u32 << (UNIT - s));
                for x in 0..1 << start[0] {
                    for y in 0..1 << start[1] {
                        for z in 0..1 << start[2] {
                            let low = [x * side[0], y * side[1], z * side[2]];
                            let high = std::array::from_fn(|j| low[j] + side[j]);
                            assert_eq!(
                                seen(&merged.candidates, low, high),
                                seen(candidates, low, high),
                                "case {k}, start {start:?}, brick {low:?}"
                            );
                        }
                    }
                }
            }
        }
    }
}
