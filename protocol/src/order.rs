//! The coarse-to-fine order of a frame's pixels and the implicit assignment
//! of rays to render ranks (the paper's section 4).
//!
//! Total order: pixel `(x, y)` of a `2^m x 2^m` square gets the key whose
//! base-4 digits, most significant first, are the Bayer pattern digits of
//! bits 0, 1, ..., m-1 of `(x, y)`. The coarsest level thus runs fastest,
//! and the first `4^k` keys are exactly the pixels with `x, y` multiples of
//! `2^(m-k)`: the `2^k x 2^k` coarse grid (the paper's Fig. 7). Other image
//! sizes use the smallest enclosing square, cropped and renumbered.
//!
//! Assignment: the order is cut into slots `S_t = [t n, (t+1) n)` of `n` rays
//! (`n` render ranks); rank `r` renders position `t n + i(t, r)` with
//! `i(t, r) = (i~(t) + r) mod n`, for increasing `t`. In the last, partial
//! slot a rank whose `i(t, r)` falls past the image end renders nothing.

use serde::{Deserialize, Serialize};

/// The selection function `i~(t)`: rank `r` renders offset
/// `(i~(t) + r) mod n` of slot `t`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Selector {
    /// `i~(t) = 0`: clusters a rank's rays when `n` divides the image width.
    Const,
    /// `i~(t) = t`, the paper's second trivial choice.
    Linear,
    /// `i~(t)` = the sum of the base-`n` digits of `t`. Within any run of
    /// slots that differ in one base-`n` digit it visits every offset once,
    /// at every digit position; for `n = 4^j` each rank thus samples every
    /// coarse cell of the image at evenly spread sub-positions.
    DigitSum,
    /// `const` for odd `n` and `digit_sum` for even `n`. With `n` odd,
    /// `t n mod 4^k` runs through every residue, and the low base-4 digits of
    /// an order position are its pixel's coarse cell: a fixed offset already
    /// spreads a rank over every cell. The best measured (BENCHMARKS.md).
    #[default]
    Adaptive,
}

impl Selector {
    pub const ALL: [Selector; 4] = [
        Selector::Const,
        Selector::Linear,
        Selector::DigitSum,
        Selector::Adaptive,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Selector::Const => "const",
            Selector::Linear => "linear",
            Selector::DigitSum => "digit_sum",
            Selector::Adaptive => "adaptive",
        }
    }

    fn offset(self, slot: u64, ranks: u64) -> u64 {
        match self {
            Selector::Adaptive if ranks % 2 == 1 => Selector::Const.offset(slot, ranks),
            Selector::Adaptive => Selector::DigitSum.offset(slot, ranks),
            Selector::Const => 0,
            Selector::Linear => slot,
            Selector::DigitSum if ranks < 2 => 0,
            Selector::DigitSum => {
                let (mut rest, mut sum) = (slot, 0);
                while rest > 0 {
                    sum += rest % ranks;
                    rest /= ranks;
                }
                sum
            }
        }
    }
}

/// The Bayer digit of one bit pair: (0,0) first, then the diagonal (1,1),
/// then (1,0) and (0,1), as in the 2x2 recursive pattern.
fn bayer_digit(x_bit: u64, y_bit: u64) -> u64 {
    match (x_bit, y_bit) {
        (0, 0) => 0,
        (1, 1) => 1,
        (1, 0) => 2,
        _ => 3,
    }
}

fn bayer_key(x: u32, y: u32, bits: u32) -> u64 {
    (0..bits).fold(0, |key, b| {
        key * 4 + bayer_digit((x >> b) as u64 & 1, (y >> b) as u64 & 1)
    })
}

/// The total order of a `width x height` image: `pixels[k]` is the row-major
/// index `y * width + x` of the `k`-th pixel rendered.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PixelOrder {
    pub width: u32,
    pub height: u32,
    pixels: Vec<u32>,
}

impl PixelOrder {
    /// O(s log s) for s pixels; computed once per image size, not per rank.
    pub fn new(width: u32, height: u32) -> Self {
        let bits = 32 - (width.max(height).max(1) - 1).leading_zeros();
        let mut keyed: Vec<(u64, u32)> = (0..height)
            .flat_map(|y| (0..width).map(move |x| (bayer_key(x, y, bits), y * width + x)))
            .collect();
        keyed.sort_unstable();
        Self {
            width,
            height,
            pixels: keyed.into_iter().map(|(_, pixel)| pixel).collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.pixels.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pixels.is_empty()
    }

    /// Row-major index of the pixel at order position `position`.
    pub fn pixel(&self, position: u64) -> u32 {
        self.pixels[position as usize]
    }

    pub fn as_slice(&self) -> &[u32] {
        &self.pixels
    }
}

/// Slots and the rank assignment, pure arithmetic (no per-pixel storage).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Slots {
    pub pixels: u64,
    pub ranks: u32,
    pub selector: Selector,
}

impl Slots {
    pub fn new(pixels: u64, ranks: u32, selector: Selector) -> Self {
        assert!(ranks >= 1, "at least one render rank");
        Self {
            pixels,
            ranks,
            selector,
        }
    }

    /// Number of slots, the last possibly partial.
    pub fn count(&self) -> u64 {
        self.pixels.div_ceil(self.ranks as u64)
    }

    fn slot_len(&self, slot: u64) -> u64 {
        (self.pixels - slot * self.ranks as u64).min(self.ranks as u64)
    }

    /// Order position rendered by `rank` in `slot`, if any.
    pub fn position(&self, rank: u32, slot: u64) -> Option<u64> {
        if slot >= self.count() {
            return None;
        }
        let n = self.ranks as u64;
        let i = (self.selector.offset(slot, n) % n + rank as u64) % n;
        (i < self.slot_len(slot)).then_some(slot * n + i)
    }

    /// How many rays `rank` renders: one per full slot, maybe one in the last.
    pub fn rays_of(&self, rank: u32) -> u64 {
        let full = self.pixels / self.ranks as u64;
        let in_last =
            !self.pixels.is_multiple_of(self.ranks as u64) && self.position(rank, full).is_some();
        full + in_last as u64
    }
}

/// Each rank's total work for a per-pixel cost map (row-major, one entry
/// per pixel): the quantity whose min/max is the paper's load balance.
pub fn rank_work(slots: &Slots, order: &PixelOrder, cost: &[f64]) -> Vec<f64> {
    (0..slots.ranks)
        .map(|rank| {
            (0..slots.count())
                .filter_map(|slot| slots.position(rank, slot))
                .map(|position| cost[order.pixel(position) as usize])
                .sum()
        })
        .collect()
}

/// min over ranks of work divided by max over ranks (1 is perfect).
pub fn load_balance(work: &[f64]) -> f64 {
    let max = work.iter().cloned().fold(f64::MIN, f64::max);
    let min = work.iter().cloned().fold(f64::MAX, f64::min);
    if max > 0.0 {
        min / max
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests;
