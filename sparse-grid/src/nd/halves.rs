//! Evaluation by halves: the basis function of subspace `l` at `x` is
//! `phi_head(x_head) * phi_tail(x_tail)`, the product of its factors in the
//! first `h = d / 2` dimensions and in the others. Many subspaces share a
//! head (or a tail) slot vector: a regular 10D grid of level 6 has 3003
//! subspaces but 252 heads and 252 tails. So a point's value is computed
//! as
//!
//! ```text
//! f(x) = sum over subspaces s of head[s.head] * tail[s.tail] * surplus(s, k_head | k_tail << bits)
//! ```
//!
//! where `head[..]` and `tail[..]` (products and packed indices) are
//! computed once per point, and each subspace costs two table look-ups,
//! two multiplies and one surplus load, in storage order, instead of `d`
//! factors. Measured side by side with the per-subspace product in
//! BENCHMARKS.md ("Evaluation against SG++ in 6 and 10 dimensions").

use super::{Lookup, NdSubspace, MAX_DIM, MAX_POINTS};
use crate::basis::{slot_bits, Factor, SLOTS};
use std::collections::HashMap;

/// Per dimension and slot, the factor at the point of the slot's one
/// function whose support holds it (zero for slots not used).
pub(super) type Factors = [[Factor; SLOTS]; MAX_DIM];

/// A subspace as the walk needs it: its head and tail, where its points
/// start, the bits of its head's packed index, and for a sparse subspace
/// its number in the grid's list.
#[derive(Clone, Copy, Debug)]
struct Term {
    head: u32,
    tail: u32,
    start: u32,
    head_bits: u32,
}

/// The distinct head and tail slot vectors of a grid, and its subspaces as
/// [`Term`]s: the dense ones, then the sparse ones with their numbers.
#[derive(Clone, Debug, Default)]
pub(super) struct Halves {
    split: usize,
    heads: Vec<[u8; MAX_DIM]>,
    tails: Vec<[u8; MAX_DIM]>,
    dense: Vec<Term>,
    sparse: Vec<(Term, u32)>,
}

impl Halves {
    /// The halves of `subspaces` in `dim` dimensions (in their order).
    pub(super) fn new(dim: usize, subspaces: &[NdSubspace]) -> Self {
        const { assert!(MAX_POINTS <= u32::MAX as usize) };
        let split = dim / 2;
        let mut halves = Self {
            split,
            ..Default::default()
        };
        let (mut head_of, mut tail_of) = (HashMap::new(), HashMap::new());
        for (number, subspace) in subspaces.iter().enumerate() {
            let (mut head, mut tail) = ([0u8; MAX_DIM], [0u8; MAX_DIM]);
            head[..split].copy_from_slice(&subspace.slot[..split]);
            tail[split..dim].copy_from_slice(&subspace.slot[split..dim]);
            let term = Term {
                head: *head_of.entry(head).or_insert_with(|| {
                    halves.heads.push(head);
                    halves.heads.len() as u32 - 1
                }),
                tail: *tail_of.entry(tail).or_insert_with(|| {
                    halves.tails.push(tail);
                    halves.tails.len() as u32 - 1
                }),
                start: subspace.start as u32,
                head_bits: head[..split].iter().map(|&s| slot_bits(s)).sum(),
            };
            match subspace.lookup {
                Lookup::Dense => halves.dense.push(term),
                Lookup::Sparse(_) => halves.sparse.push((term, number as u32)),
            }
        }
        halves
    }

    /// `sum over subspaces of (product of factors) * surplus`: the surplus
    /// of a dense subspace is `coefficients[start + packed]`; that of a
    /// sparse one what `sparse(subspace number, packed)` finds, if the grid
    /// has the point.
    pub(super) fn sum(
        &self,
        dim: usize,
        factors: &Factors,
        coefficients: &[f64],
        sparse: impl Fn(usize, u64) -> Option<f64>,
    ) -> f64 {
        let half = |slots: &[u8; MAX_DIM], dims: std::ops::Range<usize>| {
            let (mut product, mut packed, mut shift) = (1.0, 0u64, 0);
            for j in dims {
                let factor = factors[j][slots[j] as usize];
                product *= factor.value;
                packed |= (factor.packed as u64) << shift;
                shift += slot_bits(slots[j]);
            }
            (product, packed)
        };
        let heads: Vec<(f64, u64)> = (self.heads.iter())
            .map(|h| half(h, 0..self.split))
            .collect();
        let tails: Vec<(f64, u64)> = (self.tails.iter())
            .map(|t| half(t, self.split..dim))
            .collect();
        let term = |t: &Term| {
            let (head, k_head) = heads[t.head as usize];
            let (tail, k_tail) = tails[t.tail as usize];
            (head * tail, k_head | k_tail << t.head_bits)
        };
        let dense: f64 = (self.dense.iter())
            .map(|t| {
                let (product, packed) = term(t);
                product * coefficients[t.start as usize + packed as usize]
            })
            .sum();
        let sparse: f64 = (self.sparse.iter())
            .map(|(t, number)| match term(t) {
                (0.0, _) => 0.0,
                (product, packed) => sparse(*number as usize, packed).map_or(0.0, |c| product * c),
            })
            .sum();
        dense + sparse
    }
}
