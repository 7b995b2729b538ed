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

use std::sync::Arc;

pub mod prior;
mod selector;

pub use selector::Selector;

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

/// Slots and the rank assignment: arithmetic, plus for `Tiles` one offset
/// per slot.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Slots {
    pub pixels: u64,
    pub ranks: u32,
    pub selector: Selector,
    tile_offsets: Option<Arc<[u32]>>,
}

impl Slots {
    /// The assignment of a `width x height` image. O(1) for the arithmetic
    /// selectors; `Tiles` builds its table from the image's order, and
    /// `Best` is resolved to a concrete selector (O(pixels) once per size
    /// and rank count, see [`prior`]).
    pub fn new(width: u32, height: u32, ranks: u32, selector: Selector) -> Self {
        match selector {
            Selector::Tiles => {
                let mut slots = Self::arithmetic(width as u64 * height as u64, ranks, selector);
                let build =
                    || selector::tile_offsets(&PixelOrder::new(width, height), ranks as u64);
                slots.tile_offsets = Some(selector::cached_tile_offsets(
                    width,
                    height,
                    ranks as u64,
                    build,
                ));
                slots
            }
            Selector::Best => {
                let chosen = prior::resolve_best(width, height, ranks, None);
                Self::new(width, height, ranks, chosen)
            }
            _ => Self::arithmetic(width as u64 * height as u64, ranks, selector),
        }
    }

    /// As [`Slots::new`], reusing an order the caller already has.
    pub fn with_order(order: &PixelOrder, ranks: u32, selector: Selector) -> Self {
        let selector = match selector {
            Selector::Best => prior::resolve_best(order.width, order.height, ranks, Some(order)),
            concrete => concrete,
        };
        let mut slots = Self::arithmetic(order.len() as u64, ranks, selector);
        if selector == Selector::Tiles {
            slots.tile_offsets = Some(selector::cached_tile_offsets(
                order.width,
                order.height,
                ranks as u64,
                || selector::tile_offsets(order, ranks as u64),
            ));
        }
        slots
    }

    fn arithmetic(pixels: u64, ranks: u32, selector: Selector) -> Self {
        assert!(ranks >= 1, "at least one render rank");
        Self {
            pixels,
            ranks,
            selector,
            tile_offsets: None,
        }
    }

    /// Number of slots, the last possibly partial.
    pub fn count(&self) -> u64 {
        self.pixels.div_ceil(self.ranks as u64)
    }

    fn slot_len(&self, slot: u64) -> u64 {
        (self.pixels - slot * self.ranks as u64).min(self.ranks as u64)
    }

    /// `i~(slot) mod n`: rank `r` renders offset `(i~ + r) mod n` of the slot.
    pub fn offset(&self, slot: u64) -> u64 {
        let n = self.ranks as u64;
        match &self.tile_offsets {
            Some(table) => table[slot as usize] as u64,
            None => self.selector.offset(slot, n, self.count()) % n,
        }
    }

    /// Order position rendered by `rank` in `slot`, if any.
    pub fn position(&self, rank: u32, slot: u64) -> Option<u64> {
        if slot >= self.count() {
            return None;
        }
        let n = self.ranks as u64;
        let i = (self.offset(slot) + rank as u64) % n;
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
/// O(pixels), one pass over the slots.
pub fn rank_work(slots: &Slots, order: &PixelOrder, cost: &[f64]) -> Vec<f64> {
    rank_work_at(slots, |position| cost[order.pixel(position) as usize])
}

/// [`rank_work`] with the cost of each order position given directly.
pub fn rank_work_at(slots: &Slots, cost_at: impl Fn(u64) -> f64) -> Vec<f64> {
    let n = slots.ranks as u64;
    let mut work = vec![0.0; slots.ranks as usize];
    for slot in 0..slots.count() {
        let offset = slots.offset(slot);
        for i in 0..slots.slot_len(slot) {
            let rank = (i + n - offset) % n;
            work[rank as usize] += cost_at(slot * n + i);
        }
    }
    work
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
