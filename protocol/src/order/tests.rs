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
fn order_is_a_permutation_for_odd_sizes() {
    for (w, h) in [(1, 1), (1, 7), (13, 5), (70, 70), (65, 64)] {
        let mut pixels = PixelOrder::new(w, h).as_slice().to_vec();
        pixels.sort_unstable();
        assert_eq!(pixels, (0..w * h).collect::<Vec<_>>(), "{w}x{h}");
    }
}

#[test]
fn the_first_pixel_is_the_top_left_corner() {
    assert_eq!(PixelOrder::new(17, 9).pixel(0), 0);
}

proptest! {
    #[test]
    fn ranks_partition_the_order(pixels in 1u64..5000, ranks in 1u32..300, which in 0usize..3) {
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

#[test]
#[ignore = "exploration for issue 5; run with --ignored --nocapture"]
fn const_selector_with_odd_rank_counts() {
    let order = PixelOrder::new(512, 512);
    for (name, cost) in cost_maps() {
        let worst = (3..=255)
            .step_by(2)
            .map(|n| {
                (
                    load_balance(&rank_work(
                        &Slots::new(order.len() as u64, n, Selector::Const),
                        &order,
                        &cost,
                    )),
                    n,
                )
            })
            .fold((2.0, 0), |a, b| if b.0 < a.0 { b } else { a });
        println!(
            "{name:>10} const, odd n: worst min/max {:.4} at n = {}",
            worst.0, worst.1
        );
    }
}
