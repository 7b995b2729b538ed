//! The selection functions `i~(t)`: the paper's trivial ones, a
//! tile-counting heuristic like its Fig. 11, and sparsecast's own. `Best`,
//! the default, is resolved per image size and rank count to one of the
//! concrete ones (see [`super::prior`]).

use super::PixelOrder;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The selection function `i~(t)`: rank `r` renders offset
/// `(i~(t) + r) mod n` of slot `t`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Selector {
    /// `i~(t) = 0`: clusters a rank's rays when `n` divides the image width.
    Const,
    /// `i~(t) = t`, the paper's second trivial choice.
    Linear,
    /// `i~(t)` = the sum of the base-`n` digits of `t`. Exact for `n = 4^j`
    /// (see `TwoAdic`), poor for `n` with an odd factor above one.
    DigitSum,
    /// A tile-counting heuristic like the paper's (its Fig. 11): in each slot
    /// `i~(t)` picks the candidate whose pixel lies in the tiles rank 0 has
    /// visited least so far, coarse tiles first. Needs a table of one offset
    /// per slot, built in O(pixels log pixels) by every party from the image
    /// size alone.
    Tiles,
    /// sparsecast's first own (the default is `Shuffled`, built on it): with `n = 2^a q`, `q` odd, `i~(t)` is
    /// the sum of the base-`2^a` digits of `t`, modulo `2^a` (`0` for odd
    /// `n`). An order position's low base-4 digits are its pixel's coarse
    /// cell, so a rank is spread evenly when its positions `p_t` take every
    /// residue modulo `2^K` once in every aligned block of `2^K` slots, for
    /// every `K`. `t n` alone does so for odd `n`; for even `n` it leaves the
    /// low `a` bits to `i~(t) mod 2^a`, and a digit sum is a bijection in each
    /// digit given the others. Adding `r` carries into the high part as a
    /// function of the low bits only, so the property holds for every rank.
    TwoAdic,
    /// `TwoAdic`, except that for `n` a power of two the offsets are
    /// shuffled (see [`shuffled_offset`]). Each rank still gets one pixel in
    /// every cell of about `n` pixels, but where in the cell is pseudo-random
    /// instead of on `TwoAdic`'s lattice, whose regularity lines up with
    /// smooth cost maps.
    Shuffled,
    /// With `N` the next power of two above `n`: `TwoAdic`'s offset for `N`
    /// ranks, modulo `n`.
    Folded,
    /// With `N` the next power of two above `n`: `(TwoAdic_N(t) + (N - n) t)
    /// mod n`. Position `t n + i` is then `t N + TwoAdic_N(t) + r` less a
    /// wrap, so each rank lays its rays out nearly as rank `r` of `N` would.
    Emulated,
    /// The default: per image size and rank count, whichever of
    /// [`Selector::CANDIDATES`] balances best on average over a fixed set of
    /// synthetic cost maps (see [`super::prior`]). Cost-blind: it
    /// never sees the scene. [`super::Slots`] resolves it; it never reaches
    /// the wire.
    #[default]
    Best,
}

impl Selector {
    pub const ALL: [Selector; 9] = [
        Selector::Const,
        Selector::Linear,
        Selector::DigitSum,
        Selector::Tiles,
        Selector::TwoAdic,
        Selector::Shuffled,
        Selector::Folded,
        Selector::Emulated,
        Selector::Best,
    ];

    /// The candidates `Best` chooses from.
    pub const CANDIDATES: [Selector; 4] = [
        Selector::Shuffled,
        Selector::Folded,
        Selector::Emulated,
        Selector::Tiles,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Selector::Const => "const",
            Selector::Linear => "linear",
            Selector::DigitSum => "digit_sum",
            Selector::Tiles => "tiles",
            Selector::TwoAdic => "two_adic",
            Selector::Shuffled => "shuffled",
            Selector::Folded => "folded",
            Selector::Emulated => "emulated",
            Selector::Best => "best",
        }
    }

    /// `i~(slot)` for the arithmetic selectors (`Tiles` uses its table,
    /// `Best` is resolved before), of a frame of `slots` slots. Any value;
    /// the caller reduces it modulo `ranks`.
    pub(super) fn offset(self, slot: u64, ranks: u64, slots: u64) -> u64 {
        let two_adic = |ranks: u64| {
            let power = 1 << ranks.trailing_zeros();
            digit_sum(slot, power) % power
        };
        let next_power = ranks.next_power_of_two();
        match self {
            Selector::Const | Selector::Tiles | Selector::Best => 0,
            Selector::Linear => slot,
            Selector::DigitSum => digit_sum(slot, ranks),
            Selector::TwoAdic => two_adic(ranks),
            Selector::Shuffled if ranks.is_power_of_two() && ranks > 1 => {
                shuffled_offset(slot, ranks, slots)
            }
            Selector::Shuffled => two_adic(ranks),
            Selector::Folded => two_adic(next_power),
            Selector::Emulated => {
                two_adic(next_power) + (next_power - ranks) % ranks * (slot % ranks)
            }
        }
    }
}

/// `Shuffled`'s offset for `n = 2^a` ranks. With `M` the largest power of
/// two with `M n <= slots`, the slots `t` with one residue `c = t mod M`
/// form a class whose positions `t n + o` cover one residue of the order
/// modulo `M n`, i.e. one cell of about `n` pixels (order positions' low
/// base-4 digits are the coarse cell). Within a class, `t' = t div M` runs
/// through blocks of `n`, and each block gets a keyed permutation of the `n`
/// offsets, so every rank meets every cell once per block, at a
/// pseudo-random place in it. Keys are fixed: every party computes the
/// same assignment from the image size and rank count alone.
fn shuffled_offset(slot: u64, ranks: u64, slots: u64) -> u64 {
    let per_class = (slots / ranks).max(1);
    let classes = 1u64 << (63 - per_class.leading_zeros());
    let (class, within) = (slot % classes, slot / classes);
    let key = mix((class << 32) ^ (within / ranks));
    keyed_permutation(within % ranks, ranks.trailing_zeros(), key)
}

/// SplitMix64's finaliser: a fixed, well-mixed key per class and block.
pub(super) fn mix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

/// A permutation of `0 .. 2^bits` chosen by `key`: rounds of an odd
/// multiplication, an xor-shift and an addition, each a bijection modulo
/// `2^bits`.
pub(super) fn keyed_permutation(x: u64, bits: u32, key: u64) -> u64 {
    let mask = (1u64 << bits) - 1;
    let mut y = (x ^ key) & mask;
    for round in 0..3 {
        let round_key = mix(key.wrapping_add(round));
        y = y.wrapping_mul(round_key | 1) & mask;
        y ^= y >> bits.div_ceil(2);
        y = y.wrapping_add(round_key >> 32) & mask;
    }
    y
}

pub(super) fn digit_sum(mut rest: u64, base: u64) -> u64 {
    if base < 2 {
        return 0;
    }
    let mut sum = 0;
    while rest > 0 {
        sum += rest % base;
        rest /= base;
    }
    sum
}

/// Tile tables kept: since `best` may resolve to `tiles`, every view change
/// of a party would otherwise rebuild one (O(pixels): 70 ms at 1920 x 1080).
const TILE_TABLES_KEPT: usize = 8;

type TileTables = Vec<((u32, u32, u64), Arc<[u32]>)>;

static TILE_TABLES: std::sync::Mutex<TileTables> = std::sync::Mutex::new(Vec::new());

/// The tile table of a `width` x `height` image for `ranks`: from the cache
/// if it was built before, else from `build` ([`tile_offsets`]).
pub(super) fn cached_tile_offsets(
    width: u32,
    height: u32,
    ranks: u64,
    build: impl FnOnce() -> Arc<[u32]>,
) -> Arc<[u32]> {
    let key = (width, height, ranks);
    let cached = TILE_TABLES
        .lock()
        .unwrap()
        .iter()
        .find(|(k, _)| *k == key)
        .map(|(_, t)| t.clone());
    if let Some(table) = cached {
        return table;
    }
    let table = build();
    let mut tables = TILE_TABLES.lock().unwrap();
    if tables.len() >= TILE_TABLES_KEPT {
        tables.remove(0);
    }
    tables.push((key, table.clone()));
    table
}

/// The tile-counting heuristic's offsets, one per slot. Tiles are the
/// aligned squares of every level from the coarsest down to the one with
/// about as many tiles as a rank has rays (tiles "a bit larger than n"
/// pixels); a candidate's score is its tiles' visit counts, coarsest first.
pub(super) fn tile_offsets(order: &PixelOrder, ranks: u64) -> Arc<[u32]> {
    let pixels = order.len() as u64;
    let slots = pixels.div_ceil(ranks);
    let bits = 32 - (order.width.max(order.height).max(1) - 1).leading_zeros();
    let levels: Vec<u32> = (1..=bits)
        .take_while(|k| 1u64 << (2 * k) <= 4 * slots)
        .collect();
    let mut visits: Vec<Vec<u32>> = levels.iter().map(|k| vec![0; 1 << (2 * k)]).collect();
    let tiles_of = |position: u64| {
        let pixel = order.pixel(position);
        let (x, y) = (pixel % order.width, pixel / order.width);
        levels.iter().map(move |&k| {
            let shift = bits - k;
            (((y >> shift) << k) + (x >> shift)) as usize
        })
    };
    let mut offsets = Vec::with_capacity(slots as usize);
    for slot in 0..slots {
        let len = (pixels - slot * ranks).min(ranks);
        let score = |o: u64| -> Vec<u32> {
            tiles_of(slot * ranks + o)
                .zip(&visits)
                .map(|(tile, counts)| counts[tile])
                .collect()
        };
        let best = (0..len).min_by_key(|&o| score(o)).unwrap_or(0);
        for (tile, counts) in tiles_of(slot * ranks + best).zip(visits.iter_mut()) {
            counts[tile] += 1;
        }
        offsets.push(best as u32);
    }
    offsets.into()
}
