use super::*;

/// An RGBA8 image of `f(x, y)` in every colour channel.
fn image(width: u32, height: u32, f: impl Fn(u32, u32) -> f64) -> Vec<u8> {
    (0..height)
        .flat_map(|y| (0..width).map(move |x| (x, y)))
        .flat_map(|(x, y)| {
            let v = f(x, y).round().clamp(0.0, 255.0) as u8;
            [v, v, v, 255]
        })
        .collect()
}

fn coarse_grid(width: u32, height: u32, stride: u32) -> Vec<bool> {
    (0..width * height)
        .map(|p| (p % width).is_multiple_of(stride) && (p / width).is_multiple_of(stride))
        .collect()
}

#[test]
fn a_complete_coarse_grid_comes_out_as_its_bilinear_interpolation() {
    // A bilinear function is reproduced exactly (up to 8-bit rounding)
    // from its values on the stride-8 grid.
    let (w, h) = (33, 25);
    let f = |x: u32, y: u32| 10.0 + 3.0 * x as f64 + 2.0 * y as f64 + 0.1 * (x * y) as f64;
    let truth = image(w, h, f);
    let received = coarse_grid(w, h, 8);
    let known: Vec<u8> = truth
        .chunks_exact(4)
        .zip(&received)
        .flat_map(|(p, &r)| if r { [p[0], p[1], p[2], p[3]] } else { [0; 4] })
        .collect();
    let filled = pull_push(w, h, &known, &received);
    for (i, (a, b)) in filled.iter().zip(&truth).enumerate() {
        assert!(a.abs_diff(*b) <= 1, "pixel {}: {a} against {b}", i / 4);
    }
}

#[test]
fn received_pixels_are_kept_exactly_and_edge_cases_hold() {
    let (w, h) = (13, 7);
    let noise = image(w, h, |x, y| ((x * 37 + y * 91) % 256) as f64);
    let received: Vec<bool> = (0..w * h).map(|p| p % 3 == 0).collect();
    let filled = pull_push(w, h, &noise, &received);
    for (p, &r) in received.iter().enumerate() {
        if r {
            assert_eq!(filled[p * 4..p * 4 + 4], noise[p * 4..p * 4 + 4]);
        }
    }
    // Nothing received: unchanged. Everything: identical.
    assert_eq!(pull_push(w, h, &noise, &[false; 91]), noise);
    assert_eq!(pull_push(w, h, &noise, &[true; 91]), noise);
    // One pixel: the whole image takes its colour.
    let mut one = vec![0u8; 91 * 4];
    one[..4].copy_from_slice(&[200, 100, 50, 255]);
    let mut first = vec![false; 91];
    first[0] = true;
    for fill in [Fill::PullPush, Fill::Nearest] {
        let filled = reconstruct(fill, w, h, &one, &first);
        assert!(
            filled.chunks_exact(4).all(|p| p == [200, 100, 50, 255]),
            "{fill:?}"
        );
    }
    // 1 x 1 and thin images.
    assert_eq!(pull_push(1, 1, &[1, 2, 3, 4], &[true]), [1, 2, 3, 4]);
    let thin = pull_push(
        5,
        1,
        &image(5, 1, |x, _| 40.0 * x as f64),
        &[true, false, false, false, true],
    );
    assert_eq!(
        thin.chunks_exact(4).map(|p| p[0]).collect::<Vec<_>>(),
        [0, 40, 80, 120, 160]
    );
}

#[test]
fn pull_push_beats_nearest_fill_on_a_smooth_image() {
    let (w, h) = (64, 64);
    let truth = image(w, h, |x, y| {
        128.0 + 100.0 * ((x as f64 / 9.0).sin() * (y as f64 / 13.0).cos())
    });
    let received = coarse_grid(w, h, 8);
    let nearest = psnr(&nearest_fill(w, h, &truth, &received), &truth);
    let smooth = psnr(&pull_push(w, h, &truth, &received), &truth);
    assert!(
        smooth > nearest + 3.0,
        "pull-push {smooth:.2} dB, nearest {nearest:.2} dB"
    );
}

#[test]
fn psnr_of_a_known_error() {
    let a = [10u8, 10, 10, 255];
    assert_eq!(psnr(&a, &a), f64::INFINITY);
    // Every channel off by 1: MSE 1, PSNR = 20 log10(255).
    let b = [11u8, 11, 11, 0];
    assert!((psnr(&a, &b) - 20.0 * 255f64.log10()).abs() < 1e-12);
}
