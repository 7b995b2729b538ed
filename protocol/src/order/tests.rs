use super::*;
use proptest::prelude::*;

#[test]
fn first_four_to_the_k_pixels_are_the_coarse_grid() {
    let order = PixelOrder::new(64, 64);
    for k in 0..=6u32 {
        let stride = 64 >> k;
        let mut prefix: Vec<u32> = order.as_slice()[..1 << (2 * k)].to_vec();
        prefix.sort_unstable();
        let mut coarse: Vec<u32> = (0..64 / stride)
            .flat_map(|y| (0..64 / stride).map(move |x| y * stride * 64 + x * stride))
            .collect();
        coarse.sort_unstable();
        assert_eq!(prefix, coarse, "level {k}");
    }
}

/// Every aligned block of 4^k consecutive positions is a shifted copy of
/// the 2^k x 2^k coarse grid: one pixel in each tile of side/2^k. So any
/// 256 consecutive rays of a 1024² frame touch all 256 of its 64 x 64
/// tiles, which is why the viewer re-uploads its whole texture per update
/// rather than the tiles that changed (all of them do).
#[test]
fn every_aligned_block_of_four_to_the_k_positions_touches_every_tile() {
    let (side, k) = (1024u32, 4u32);
    let tiles = 1u32 << k;
    let tile = side / tiles;
    let order = PixelOrder::new(side, side);
    for block in order.as_slice().chunks(1 << (2 * k)) {
        let mut seen = vec![false; (tiles * tiles) as usize];
        for &pixel in block {
            let (x, y) = (pixel % side / tile, pixel / side / tile);
            seen[(y * tiles + x) as usize] = true;
        }
        assert!(seen.iter().all(|&s| s));
    }
}

#[test]
fn the_first_pixel_is_the_top_left_corner() {
    assert_eq!(PixelOrder::new(17, 9).pixel(0), 0);
}

/// Slots partition the order; ranks' sets are disjoint and cover the image;
/// every rank gets floor(s/n) or ceil(s/n) rays and exactly one per full slot.
fn check_partition(slots: &Slots) {
    let (pixels, ranks) = (slots.pixels, slots.ranks);
    let mut seen = vec![false; pixels as usize];
    for rank in 0..ranks {
        let mut count = 0;
        for slot in 0..slots.count() {
            match slots.position(rank, slot) {
                Some(p) => {
                    assert!(!seen[p as usize], "{slots:?}: position {p} twice");
                    assert_eq!(p / ranks as u64, slot, "{slots:?}: outside its slot");
                    seen[p as usize] = true;
                    count += 1;
                }
                None => assert_eq!(slot, slots.count() - 1, "{slots:?}: a full slot skipped"),
            }
        }
        assert_eq!(count, slots.rays_of(rank), "{slots:?}");
        let (lo, hi) = (pixels / ranks as u64, pixels.div_ceil(ranks as u64));
        assert!(
            count == lo || count == hi,
            "{slots:?}: rank {rank} has {count}"
        );
    }
    assert!(seen.iter().all(|&s| s), "{slots:?}: not every position");
}

proptest! {
    #[test]
    fn ranks_partition_the_order(width in 1u32..80, height in 1u32..80, ranks in 1u32..=300, which in 0usize..Selector::ALL.len()) {
        check_partition(&Slots::new(width, height, ranks, Selector::ALL[which]));
    }
}

#[test]
fn ranks_partition_every_size_to_70_by_70_for_every_rank_count_to_300() {
    // 1.8e9 positions: one width per thread at a time.
    let next_width = std::sync::atomic::AtomicU32::new(1);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| loop {
                let width = next_width.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                if width > 70 {
                    return;
                }
                check_partitions_of_width(width);
            });
        }
    });
}

fn check_partitions_of_width(width: u32) {
    for height in 1..=70 {
        let order = PixelOrder::new(width, height);
        for ranks in 1..=300 {
            for selector in [Selector::Shuffled, Selector::Emulated] {
                check_partition(&Slots::with_order(&order, ranks, selector));
            }
        }
        for ranks in [2, 3, 4, 5, 7, 16, 64, 300] {
            for selector in Selector::ALL {
                check_partition(&Slots::with_order(&order, ranks, selector));
            }
        }
    }
}

#[test]
fn ranks_partition_large_images_for_every_rank_count_to_300() {
    for (width, height) in [(1920, 1080), (4097, 3), (1, 100_000)] {
        let order = PixelOrder::new(width, height);
        for ranks in 1..=300 {
            for selector in [Selector::TwoAdic, Selector::Shuffled, Selector::Emulated] {
                check_partition(&Slots::with_order(&order, ranks, selector));
            }
        }
        for ranks in [2, 3, 255, 256] {
            check_partition(&Slots::with_order(&order, ranks, Selector::Best));
        }
        for selector in Selector::ALL {
            check_partition(&Slots::with_order(&order, 97, selector));
        }
    }
}

/// The property `TwoAdic` is built on: in every aligned block of `2^K` full
/// slots, each rank's positions take every residue modulo `2^K` once, so
/// each rank meets every coarse cell of every level equally often.
#[test]
fn two_adic_spreads_every_rank_over_every_residue_at_every_scale() {
    let pixels = 1u64 << 14;
    for ranks in 1..=300u32 {
        let slots = Slots::new(128, 128, ranks, Selector::TwoAdic);
        let full = pixels / ranks as u64;
        for bits in 1..=(63 - full.leading_zeros()) {
            let block = 1u64 << bits;
            for start in (0..full - block + 1).step_by(block as usize) {
                for rank in 0..ranks {
                    let mut hit = vec![false; block as usize];
                    for slot in start..start + block {
                        let p = slots.position(rank, slot).unwrap();
                        let residue = (p % block) as usize;
                        assert!(
                            !std::mem::replace(&mut hit[residue], true),
                            "n = {ranks}, rank {rank}, block of {block} at slot {start}: residue {residue} twice"
                        );
                    }
                }
            }
        }
    }
}

/// `Shuffled`'s property for `n = 2^a`: within each class of slots
/// `t mod M` and each block of `n` slots of that class, each rank meets
/// every residue of the order modulo `M n` (every cell of about `n` pixels)
/// exactly once.
#[test]
fn shuffled_gives_every_rank_one_pixel_per_cell_per_block() {
    for (width, height) in [(128, 128), (512, 512), (100, 37), (1920, 1080)] {
        let pixels = width as u64 * height as u64;
        for bits in 1..=8 {
            let ranks = 1u32 << bits;
            let n = ranks as u64;
            let slots = Slots::new(width, height, ranks, Selector::Shuffled);
            let full = pixels / n;
            let classes = 1u64 << (63 - (slots.count() / n).max(1).leading_zeros());
            let cell = classes * n;
            let blocks = full / cell;
            for rank in (0..ranks).step_by(7) {
                let mut hit = vec![false; (cell * blocks) as usize];
                for slot in 0..blocks * cell {
                    let p = slots.position(rank, slot).unwrap();
                    let block = slot / classes / n;
                    let index = (block * cell + p % cell) as usize;
                    assert!(
                        !std::mem::replace(&mut hit[index], true),
                        "{width}x{height}, n = {ranks}, rank {rank}: cell {} twice in block {block}",
                        p % cell
                    );
                }
                assert!(hit.iter().all(|&h| h));
            }
        }
    }
}

/// The shuffle's building block is a bijection for every width it is used at.
#[test]
fn keyed_permutations_are_bijections() {
    for bits in 1..=10 {
        for key in [0, 1, 0xdead_beef, u64::MAX] {
            let mut seen = vec![false; 1 << bits];
            for x in 0..1u64 << bits {
                let y = super::selector::keyed_permutation(x, bits, key) as usize;
                assert!(
                    !std::mem::replace(&mut seen[y], true),
                    "bits {bits} key {key}"
                );
            }
        }
    }
}

#[test]
fn the_trivial_selectors_cluster_where_the_paper_says() {
    // n = 4 divides 64: with i~ = const, rank 0 only ever renders order
    // positions 0 mod 4, whose lowest base-4 digit (the coarsest level)
    // puts them all in the top-left quadrant: the paper's Fig. 10.
    let slots = Slots::new(64, 64, 4, Selector::Const);
    let order = PixelOrder::new(64, 64);
    assert!((0..slots.count()).all(|t| {
        let pixel = order.pixel(slots.position(0, t).unwrap());
        pixel % 64 < 32 && pixel / 64 < 32
    }));
}

/// The order of a `width x height` image is a permutation, and for every
/// level k its prefix is exactly the image's pixels on the coarse grid of
/// stride `2^(bits - k)` ("coarser grid first", also when cropped).
fn check_order(width: u32, height: u32) {
    let order = PixelOrder::new(width, height);
    let pixels = order.as_slice();
    let mut seen = vec![false; pixels.len()];
    for &p in pixels {
        assert!(
            !std::mem::replace(&mut seen[p as usize], true),
            "{width}x{height}: pixel {p} twice"
        );
    }
    assert!(seen.iter().all(|&s| s), "{width}x{height}: not every pixel");
    let bits = 32 - (width.max(height).max(1) - 1).leading_zeros();
    for k in 0..=bits {
        let stride = 1u32 << (bits - k);
        let on_grid =
            |p: u32| (p % width).is_multiple_of(stride) && (p / width).is_multiple_of(stride);
        let count = (width.div_ceil(stride) * height.div_ceil(stride)) as usize;
        assert!(
            pixels[..count].iter().all(|&p| on_grid(p)),
            "{width}x{height}: level {k} prefix"
        );
    }
}

#[test]
fn order_is_coarse_first_for_every_size_up_to_70_by_70() {
    for width in 1..=70 {
        for height in 1..=70 {
            check_order(width, height);
        }
    }
}

#[test]
fn order_is_coarse_first_for_large_and_thin_images() {
    for (width, height) in [(1920, 1080), (4097, 3), (1, 100_000), (100_000, 1)] {
        check_order(width, height);
    }
}

/// `Best` resolves to one of its candidates, the same one for `new` and
/// `with_order`, and small frames take `Shuffled`.
#[test]
fn best_resolves_to_a_candidate_consistently() {
    for (width, height, ranks) in [(512, 512, 255), (512, 512, 236), (97, 61, 12), (64, 64, 5)] {
        let order = PixelOrder::new(width, height);
        let a = Slots::new(width, height, ranks, Selector::Best);
        let b = Slots::with_order(&order, ranks, Selector::Best);
        assert_eq!(a, b);
        assert!(
            Selector::CANDIDATES.contains(&a.selector),
            "{:?}",
            a.selector
        );
    }
    assert_eq!(
        Slots::new(8, 8, 7, Selector::Best).selector,
        Selector::Shuffled
    );
}

/// The prior's maps are a pure function of the size: the choice is the same
/// on every machine only if they are.
#[test]
fn prior_maps_are_deterministic_and_have_empty_background() {
    let a = super::prior::smooth_cost_map(64, 48, 3);
    assert_eq!(a, super::prior::smooth_cost_map(64, 48, 3));
    assert!(a.contains(&0.0) && a.iter().any(|&c| c > 10.0));
    // A cube's map: rays that miss cost nothing, the others 10 plus their
    // chord (at most the cube's diagonal: 110), and it is one connected
    // silhouette, so its hits are a contiguous run in every row.
    for map in 0..8 {
        let cube = super::prior::cube_cost_map(64, 48, map);
        assert_eq!(cube, super::prior::cube_cost_map(64, 48, map));
        assert!(cube.contains(&0.0), "map {map}");
        assert!(cube
            .iter()
            .all(|&c| c == 0.0 || (10.0..=110.0 + 1e-9).contains(&c)));
        let hits = cube.iter().filter(|&&c| c > 0.0).count();
        assert!(hits > 64 * 48 / 20, "map {map}: {hits} hits");
        for row in cube.chunks(64) {
            let first = row.iter().position(|&c| c > 0.0);
            let last = row.iter().rposition(|&c| c > 0.0);
            if let (Some(first), Some(last)) = (first, last) {
                assert!(row[first..=last].iter().all(|&c| c > 0.0), "map {map}");
            }
        }
    }
}

/// Every party resolves `best` itself (the ranks for their first frame):
/// the sums it compares must not depend on how many threads made them.
#[test]
fn best_sums_the_prior_bit_for_bit_alike_with_1_2_and_7_threads() {
    for (width, height, ranks) in [(64, 48, 3), (97, 61, 7), (128, 128, 236)] {
        let order = PixelOrder::new(width, height);
        let bits = |threads| -> Vec<u64> {
            super::prior::balance_sums(&order, ranks, threads)
                .iter()
                .map(|sum| sum.to_bits())
                .collect()
        };
        let one = bits(1);
        assert_eq!(one, bits(2), "{width}x{height}, {ranks} ranks");
        assert_eq!(one, bits(7), "{width}x{height}, {ranks} ranks");
    }
}
