//! `render-node order`: the pixel order and rank assignment of one image
//! size and rank count, as a CSV dump, a picture of which rank renders
//! which pixel (like the paper's Figs. 10 and 11), and figures of merit.

use anyhow::{Context, Result};
use protocol::order::{load_balance, rank_work, PixelOrder, Selector, Slots};
use std::io::Write;
use std::path::Path;

/// Who renders what: `rank_of[pixel]` and `position_of[pixel]`.
pub struct Assignment {
    pub width: u32,
    pub height: u32,
    pub slots: Slots,
    pub order: PixelOrder,
    pub rank_of: Vec<u32>,
    pub position_of: Vec<u64>,
}

impl Assignment {
    pub fn new(width: u32, height: u32, ranks: u32, selector: Selector) -> Self {
        let order = PixelOrder::new(width, height);
        let slots = Slots::with_order(&order, ranks, selector);
        let mut rank_of = vec![0; order.len()];
        let mut position_of = vec![0; order.len()];
        for rank in 0..ranks {
            for slot in 0..slots.count() {
                if let Some(position) = slots.position(rank, slot) {
                    let pixel = order.pixel(position) as usize;
                    rank_of[pixel] = rank;
                    position_of[pixel] = position;
                }
            }
        }
        Self {
            width,
            height,
            slots,
            order,
            rank_of,
            position_of,
        }
    }

    /// `order,rank,x,y`, one line per pixel, in order.
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        let file =
            std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut out = std::io::BufWriter::new(file);
        writeln!(out, "order,rank,x,y")?;
        for (position, &pixel) in self.order.as_slice().iter().enumerate() {
            let (x, y) = (pixel % self.width, pixel / self.width);
            writeln!(out, "{position},{},{x},{y}", self.rank_of[pixel as usize])?;
        }
        out.flush()
            .with_context(|| format!("writing {}", path.display()))
    }

    /// One colour per rank (hues spaced by the golden angle).
    pub fn write_png(&self, path: &Path) -> Result<()> {
        let rgba: Vec<u8> = self
            .rank_of
            .iter()
            .flat_map(|&rank| rank_colour(rank))
            .collect();
        Ok(protocol::image_file::write_png(
            path,
            self.width,
            self.height,
            &rgba,
        )?)
    }

    /// Spatial evenness: the image cut into square tiles that hold about 16
    /// rays of each rank; min over (tile, rank) of the rank's rays in the
    /// tile, divided by the max. 1 means every rank covers every tile alike.
    pub fn evenness(&self) -> f64 {
        let per_tile = 16.0 * self.slots.ranks as f64;
        let side = (per_tile.sqrt().ceil() as u32).max(1);
        let (tiles_x, tiles_y) = (self.width.div_ceil(side), self.height.div_ceil(side));
        let ranks = self.slots.ranks as usize;
        let mut counts = vec![0u32; (tiles_x * tiles_y) as usize * ranks];
        for (pixel, &rank) in self.rank_of.iter().enumerate() {
            let (x, y) = (pixel as u32 % self.width, pixel as u32 / self.width);
            let tile = ((y / side) * tiles_x + x / side) as usize;
            counts[tile * ranks + rank as usize] += 1;
        }
        // Only whole tiles: a cropped border tile holds fewer rays by size.
        let whole = |tile: usize| {
            let (tx, ty) = (tile as u32 % tiles_x, tile as u32 / tiles_x);
            (tx + 1) * side <= self.width && (ty + 1) * side <= self.height
        };
        let (mut min, mut max) = (u32::MAX, 0);
        for (_, rank_counts) in counts
            .chunks(ranks)
            .enumerate()
            .filter(|(tile, _)| whole(*tile))
        {
            min = min.min(*rank_counts.iter().min().unwrap());
            max = max.max(*rank_counts.iter().max().unwrap());
        }
        if max == 0 {
            1.0
        } else {
            min as f64 / max as f64
        }
    }

    /// Load balance (min/max rank work) for a per-pixel cost map.
    pub fn balance(&self, cost: &[f64]) -> f64 {
        load_balance(&rank_work(&self.slots, &self.order, cost))
    }
}

/// Synthetic cost maps by name, for `--cost`.
pub fn cost_map(name: &str, width: u32, height: u32) -> Option<Vec<f64>> {
    let f: fn(f64, f64) -> f64 = match name {
        "uniform" => |_, _| 1.0,
        "half" => |x, _| if x < 0.5 { 1.0 } else { 0.01 },
        "bump" => |x, y| 0.01 + (-((x - 0.4).powi(2) + (y - 0.55).powi(2)) / 0.02).exp(),
        _ => return None,
    };
    Some(
        (0..width as u64 * height as u64)
            .map(|p| {
                f(
                    (p % width as u64) as f64 / width as f64,
                    (p / width as u64) as f64 / height as f64,
                )
            })
            .collect(),
    )
}

pub const COST_MAPS: &[&str] = &["uniform", "half", "bump"];

fn rank_colour(rank: u32) -> [u8; 4] {
    let hue = (rank as f64 * 0.618_033_988_749_895).fract() * 6.0;
    let x = 1.0 - (hue % 2.0 - 1.0).abs();
    let (r, g, b) = match hue as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    let level = if rank.is_multiple_of(2) { 255.0 } else { 170.0 };
    [(r * level) as u8, (g * level) as u8, (b * level) as u8, 255]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_assignment_covers_every_pixel_once_and_matches_the_slots() {
        let a = Assignment::new(13, 7, 4, Selector::DigitSum);
        let mut per_rank = [0u64; 4];
        for &rank in &a.rank_of {
            per_rank[rank as usize] += 1;
        }
        for (rank, &count) in per_rank.iter().enumerate() {
            assert_eq!(count, a.slots.rays_of(rank as u32));
        }
        let mut positions = a.position_of.clone();
        positions.sort_unstable();
        assert_eq!(positions, (0..91).collect::<Vec<_>>());
    }

    #[test]
    fn evenness_tells_clustered_from_spread() {
        // i~ = const with n dividing the width: each rank owns columns.
        let clustered = Assignment::new(64, 64, 4, Selector::Const).evenness();
        let spread = Assignment::new(64, 64, 4, Selector::DigitSum).evenness();
        assert!(clustered < 0.1, "const on 4 ranks: {clustered}");
        assert!(spread > 0.9, "digit sum on 4 ranks: {spread}");
    }
}
