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

#[test]
fn the_first_pixel_is_the_top_left_corner() {
    assert_eq!(PixelOrder::new(17, 9).pixel(0), 0);
}

proptest! {
    #[test]
    fn ranks_partition_the_order(pixels in 1u64..5000, ranks in 1u32..300, which in 0usize..4) {
        let selector = Selector::ALL[which];
        let slots = Slots::new(pixels, ranks, selector);
        let mut seen = vec![false; pixels as usize];
        for rank in 0..ranks {
            let mut count = 0;
            for slot in 0..slots.count() {
                if let Some(p) = slots.position(rank, slot) {
                    prop_assert!(!seen[p as usize], "position {} twice", p);
                    prop_assert!(p / ranks as u64 == slot);
                    seen[p as usize] = true;
                    count += 1;
                }
            }
            prop_assert_eq!(count, slots.rays_of(rank));
            let (lo, hi) = (pixels / ranks as u64, pixels.div_ceil(ranks as u64));
            prop_assert!(count == lo || count == hi);
        }
        prop_assert!(seen.iter().all(|&s| s));
    }
}

/// Cost maps of a 512 x 512 image: uniform, the right half empty (rays that
/// miss cost almost nothing), and a bump (most work in the middle).
fn cost_maps() -> Vec<(&'static str, Vec<f64>)> {
    let side = 512usize;
    let at = |f: &dyn Fn(f64, f64) -> f64| -> Vec<f64> {
        (0..side * side)
            .map(|p| {
                f(
                    (p % side) as f64 / side as f64,
                    (p / side) as f64 / side as f64,
                )
            })
            .collect()
    };
    vec![
        ("uniform", at(&|_, _| 1.0)),
        ("half empty", at(&|x, _| if x < 0.5 { 1.0 } else { 0.01 })),
        (
            "bump",
            at(&|x, y| 0.01 + (-((x - 0.4).powi(2) + (y - 0.55).powi(2)) / 0.02).exp()),
        ),
    ]
}

#[test]
#[ignore = "prints the load-balance table; run with --ignored --nocapture"]
fn load_balance_table() {
    let order = PixelOrder::new(512, 512);
    for (name, cost) in cost_maps() {
        for selector in Selector::ALL {
            let worst = (2..=256)
                .map(|n| {
                    (
                        load_balance(&rank_work(
                            &Slots::new(order.len() as u64, n, selector),
                            &order,
                            &cost,
                        )),
                        n,
                    )
                })
                .fold((2.0, 0), |a, b| if b.0 < a.0 { b } else { a });
            println!(
                "{name:>10} {:>9}: worst min/max {:.4} at n = {}",
                selector.name(),
                worst.0,
                worst.1
            );
        }
    }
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
