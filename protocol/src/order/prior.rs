//! How `Selector::Best` is resolved: every party picks, for its image size
//! and rank count, the candidate with the highest mean load balance over a
//! fixed set of synthetic cost maps, a prior of what scenes cost (a few
//! soft blobs of work in an empty background; a cube of data seen from some
//! direction, each ray's work its chord), never the scene itself.
//!
//! The maps use only `+ - * /` and `sqrt` on values derived from integer
//! hashes, which IEEE 754 rounds identically on every machine, so the ranks,
//! the relay and any viewer make the same choice without a message.

use super::selector::mix;
use super::{load_balance, rank_work_at, PixelOrder, Selector, Slots};
use std::collections::HashMap;
use std::sync::Mutex;

/// Synthetic maps averaged over: `MAPS / 2` of blobs, `MAPS / 2` of cubes.
const MAPS: u64 = 16;
/// Blobs of work per map.
const BLOBS: u64 = 5;
/// Below this many slots every candidate balances alike; take `Shuffled`.
const MIN_SLOTS: u64 = 16;
/// Resolved choices kept; a viewer may try many image sizes.
const CACHE_ENTRIES: usize = 64;

/// Resolved choices by (width, height, ranks).
type Choices = HashMap<(u32, u32, u32), Selector>;

static CACHE: Mutex<Option<Choices>> = Mutex::new(None);

/// The concrete selector `Best` stands for at this size and rank count.
/// O(pixels) the first time for a size and rank count (building the order
/// if the caller has none), then cached.
pub fn resolve_best(width: u32, height: u32, ranks: u32, order: Option<&PixelOrder>) -> Selector {
    let pixels = width as u64 * height as u64;
    if pixels.div_ceil(ranks as u64) < MIN_SLOTS {
        return Selector::Shuffled;
    }
    let key = (width, height, ranks);
    if let Some(&chosen) = CACHE.lock().unwrap().get_or_insert_default().get(&key) {
        return chosen;
    }
    let chosen = match order {
        Some(order) => best_on_prior(order, ranks),
        None => best_on_prior(&PixelOrder::new(width, height), ranks),
    };
    let mut cache = CACHE.lock().unwrap();
    let cache = cache.get_or_insert_default();
    if cache.len() >= CACHE_ENTRIES {
        cache.clear();
    }
    cache.insert(key, chosen);
    chosen
}

fn best_on_prior(order: &PixelOrder, ranks: u32) -> Selector {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(MAPS as usize);
    let sums = balance_sums(order, ranks, threads);
    // Ties (identical assignments, e.g. Folded and Emulated for a power of
    // two) go to the earlier candidate.
    let mut best = 0;
    for (k, sum) in sums.iter().enumerate() {
        if *sum > sums[best] {
            best = k;
        }
    }
    Selector::CANDIDATES[best]
}

/// Per candidate, the sum over the prior's maps of its load balance. The
/// maps are spread over `threads`, but every balance is added in map order,
/// so the sums are bit for bit the same whatever the thread count (which
/// follows each process's CPU affinity): every party must choose alike.
pub(super) fn balance_sums(order: &PixelOrder, ranks: u32, threads: usize) -> Vec<f64> {
    let candidates: Vec<Slots> = Selector::CANDIDATES
        .iter()
        .map(|&candidate| Slots::with_order(order, ranks, candidate))
        .collect();
    let balances_of_map = |map: u64| -> Vec<f64> {
        let cost = prior_cost_map(order.width, order.height, map);
        let in_order: Vec<f64> = order
            .as_slice()
            .iter()
            .map(|&pixel| cost[pixel as usize])
            .collect();
        candidates
            .iter()
            .map(|slots| load_balance(&rank_work_at(slots, |p| in_order[p as usize])))
            .collect()
    };
    let next_map = std::sync::atomic::AtomicU64::new(0);
    let mut balances: Vec<(u64, Vec<f64>)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads.max(1))
            .map(|_| {
                scope.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let map = next_map.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if map >= MAPS {
                            return mine;
                        }
                        mine.push((map, balances_of_map(map)));
                    }
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|worker| worker.join().expect("prior worker"))
            .collect()
    });
    balances.sort_by_key(|(map, _)| *map);
    let mut sums = vec![0.0; candidates.len()];
    for (_, of_map) in &balances {
        for (sum, balance) in sums.iter_mut().zip(of_map) {
            *sum += balance;
        }
    }
    sums
}

/// Map `map` of the prior: even ones are blobs, odd ones cubes.
fn prior_cost_map(width: u32, height: u32, map: u64) -> Vec<f64> {
    match map % 2 {
        0 => smooth_cost_map(width, height, map / 2),
        _ => cube_cost_map(width, height, map / 2),
    }
}

/// A number in `[0, 1)` from a hash: 53 bits, exactly representable.
fn unit(seed: u64) -> f64 {
    (mix(seed) >> 11) as f64 / (1u64 << 53) as f64
}

/// Map `map` of the prior, row-major: `BLOBS` blobs with centres anywhere
/// in the image, radii 4 % to 27 % of its larger side and weights 0.5 to
/// 1.5, each `(1 - d^2/r^2)^2` inside its radius; cost `10 + 100 v` where
/// their sum `v` exceeds 0.05 and 0 elsewhere (rays that miss the data).
pub fn smooth_cost_map(width: u32, height: u32, map: u64) -> Vec<f64> {
    let size = width.max(height) as f64;
    let blobs: Vec<[f64; 4]> = (0..BLOBS)
        .map(|blob| {
            let u = |k: u64| unit((map << 16) ^ (blob << 8) ^ k);
            let radius = size * (0.04 + 0.23 * u(3));
            [
                width as f64 * u(1),
                height as f64 * u(2),
                radius,
                0.5 + u(4),
            ]
        })
        .collect();
    // Each blob adds to its bounding box only; the order of the additions
    // per pixel is fixed (blob by blob), so the sums are reproducible.
    let mut sum = vec![0.0; width as usize * height as usize];
    for &[cx, cy, radius, weight] in &blobs {
        let rows = (cy - radius).floor().max(0.0) as u32..((cy + radius).ceil() as u32).min(height);
        let columns =
            (cx - radius).floor().max(0.0) as u32..((cx + radius).ceil() as u32).min(width);
        for y in rows {
            let dy = y as f64 + 0.5 - cy;
            for x in columns.clone() {
                let dx = x as f64 + 0.5 - cx;
                let q = (dx * dx + dy * dy) / (radius * radius);
                if q < 1.0 {
                    sum[(y * width + x) as usize] += weight * (1.0 - q) * (1.0 - q);
                }
            }
        }
    }
    let cost: Vec<f64> = sum
        .into_iter()
        .map(|v| if v > 0.05 { 10.0 + 100.0 * v } else { 0.0 })
        .collect();
    cost
}

/// Map `map` of the prior's second kind, row-major: what an exact render
/// of any dataset costs, to first order. The data fill a cube, a ray's
/// work grows with its chord through it, and rays that miss cost nothing.
/// An orthographic view along a direction from a hash, the cube's image
/// 40 % to 90 % of the larger side, its centre up to 15 % off the image's;
/// cost `10 + 100 chord / diagonal` for rays that hit it. Only `+ - * /`,
/// `sqrt` (IEEE 754 rounds it exactly too), comparisons and min/max.
pub fn cube_cost_map(width: u32, height: u32, map: u64) -> Vec<f64> {
    let u = |k: u64| unit((map << 16) ^ (0xc0be << 32) ^ k);
    let normalize = |v: [f64; 3]| {
        let length = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        v.map(|c| c / length)
    };
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    // A direction away from the poles, so that `right` is well defined.
    let direction = normalize([2.0 * u(1) - 1.0, 1.6 * u(2) - 0.8, 2.0 * u(3) - 1.0 + 1e-3]);
    let right = normalize(cross(direction, [0.0, 1.0, 0.0]));
    let up = cross(right, direction);
    let size = width.max(height) as f64;
    // World units per pixel: the cube's diagonal spans 40 % to 90 % of the
    // larger side.
    let diagonal = 3f64.sqrt();
    let per_pixel = diagonal / (size * (0.4 + 0.5 * u(4)));
    let shift = [(u(5) - 0.5) * 0.3 * size, (u(6) - 0.5) * 0.3 * size];
    let mut cost = vec![0.0; width as usize * height as usize];
    for y in 0..height {
        for x in 0..width {
            let sx = (x as f64 + 0.5 - 0.5 * width as f64 - shift[0]) * per_pixel;
            let sy = (0.5 * height as f64 - y as f64 - 0.5 - shift[1]) * per_pixel;
            // The ray through the image point, from outside the cube.
            let origin: [f64; 3] =
                std::array::from_fn(|i| 0.5 + sx * right[i] + sy * up[i] - 2.0 * direction[i]);
            let (mut enter, mut leave) = (f64::NEG_INFINITY, f64::INFINITY);
            for i in 0..3 {
                if direction[i] != 0.0 {
                    let a = (0.0 - origin[i]) / direction[i];
                    let b = (1.0 - origin[i]) / direction[i];
                    enter = enter.max(a.min(b));
                    leave = leave.min(a.max(b));
                } else if !(0.0..=1.0).contains(&origin[i]) {
                    leave = f64::NEG_INFINITY;
                }
            }
            if leave > enter {
                cost[(y * width + x) as usize] = 10.0 + 100.0 * (leave - enter) / diagonal;
            }
        }
    }
    cost
}
