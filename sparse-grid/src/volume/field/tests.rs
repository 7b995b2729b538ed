//! The voxel walk against an independent reference: Gauss-Legendre
//! quadrature of [`Volume::sample`] (not the lattice code the walk uses)
//! per piece between the voxel-centre planes, found by brute force.

use super::*;
use crate::ray::tests::{random_ray, Random};
use crate::volume::SampleType;

/// Tolerance: 1e-12 of the value range (times the chord for integrals).
const EXACT: f64 = 1e-12;

/// Gauss-Legendre of the volume's own interpolant ([`Volume::sample`]),
/// piece by piece between the planes of voxel centres, every plane tried.
fn reference_integral(volume: &Volume, o: [f64; 3], d: [f64; 3], enter: f64, leave: f64) -> f64 {
    let centres = volume
        .dims
        .map(|n| (0..n).map(|k| (k as f64 + 0.5) / n as f64).collect());
    crate::ray::cells::tests::piecewise_integral(
        centres,
        |x| volume.sample(x),
        (o, d, enter, leave),
    )
}

/// A volume of `dims` stored as `kind`: zero outside a ball (so that whole
/// bricks are constant), random integers of up to `scale` inside.
fn ball_volume(random: &mut Random, dims: [usize; 3], kind: SampleType, scale: f64) -> Volume {
    let count = dims.iter().product();
    let values: Vec<f64> = (0..count)
        .map(|v| {
            let voxel = [v % dims[0], v / dims[0] % dims[1], v / dims[0] / dims[1]];
            let r2: f64 = (0..3)
                .map(|j| ((voxel[j] as f64 + 0.5) / dims[j] as f64 - 0.5).powi(2))
                .sum();
            let value = (random.next() * scale).floor();
            if r2 < 0.12 {
                value
            } else {
                0.0
            }
        })
        .collect();
    Volume::of_type(dims, &values, kind).expect("integers within the type")
}

/// Checks that `walk`'s segments tile the ray's `[enter, leave]` and
/// equal [`Volume::sample`] (not the lattice code the walk uses) to 1e-12
/// of `range`; returns the walk's integral.
fn check_walk(
    field: &VoxelField,
    walk: VoxelWalk,
    ray: ([f64; 3], [f64; 3], f64, f64),
    range: f64,
) -> f64 {
    crate::ray::cells::tests::check_segments(walk, |x| field.volume().sample(x), ray, range)
}

/// Each brick's range is the min and max of the nodes it spans, found by
/// brute force over every node, on shapes with partial last bricks and
/// 1-voxel-thick axes.
#[test]
fn brick_ranges_are_their_nodes_extremes() {
    let mut random = Random(5);
    for dims in [[1, 1, 1], [1, 9, 17], [2, 8, 9], [20, 3, 1], [16, 17, 18]] {
        let volume = ball_volume(&mut random, dims, SampleType::F64, 100.0);
        let field = VoxelField::new(volume.clone());
        let counts = field.brick_counts();
        for j in 0..3 {
            assert_eq!(counts[j], (dims[j].max(2) - 2) / BRICK_CELLS + 1);
        }
        for b in 0..counts.iter().product::<usize>() {
            let brick = [
                b % counts[0],
                b / counts[0] % counts[1],
                b / counts[0] / counts[1],
            ];
            let mut range = [f64::INFINITY, f64::NEG_INFINITY];
            for (v, value) in volume.values().enumerate() {
                let voxel = [v % dims[0], v / dims[0] % dims[1], v / dims[0] / dims[1]];
                let inside = (0..3).all(|j| {
                    let first = brick[j] * BRICK_CELLS;
                    voxel[j] >= first && voxel[j] <= first + BRICK_CELLS
                });
                if inside {
                    range = [range[0].min(value), range[1].max(value)];
                }
            }
            assert_eq!(field.bricks.range(brick), range, "{dims:?} brick {brick:?}");
        }
        let (low, high) = volume.value_range();
        assert_eq!(field.value_range(), [low, high]);
    }
}

/// Random rays (entering, leaving, missing, from inside) through volumes of
/// every kind of shape and four sample types: every walked segment equals
/// [`Volume::sample`] to 1e-12 of the range, and the integral, with or
/// without skipping constant bricks, the independent quadrature to 1e-12
/// of range times chord.
#[test]
fn random_rays_equal_the_volumes_quadrature_with_and_without_skipping() {
    let mut random = Random(11);
    for (dims, kind, scale) in [
        ([19, 17, 21], SampleType::U8, 256.0),
        ([1, 12, 30], SampleType::I16, 30000.0),
        ([9, 1, 1], SampleType::F32, 1e6),
        ([26, 9, 2], SampleType::F64, 1e300),
    ] {
        let field = VoxelField::new(ball_volume(&mut random, dims, kind, scale));
        let [low, high] = field.value_range();
        let range = (high - low).max(1.0);
        for _ in 0..3000 {
            let (o, d) = random_ray(&mut random);
            let (enter, leave) = (random.next() * 0.3, 0.7 + 0.3 * random.next());
            let ray = (o, d, enter, leave);
            let length = (leave - enter) * d.iter().map(|c| c * c).sum::<f64>().sqrt();
            let tolerance = EXACT * range * (1.0 + length);
            let reference = reference_integral(field.volume(), o, d, enter, leave);
            let walked = check_walk(&field, field.walk(o, d, enter, leave), ray, range);
            let skipped = field.walk_skipping(o, d, enter, leave, &never);
            let skipped = check_walk(&field, skipped, ray, range);
            for value in [walked, skipped] {
                assert!(
                    (value - reference).abs() <= tolerance,
                    "{kind} {dims:?}, ray {o:?} + s {d:?}: {value} vs {reference}"
                );
            }
        }
    }
}

/// The hard rays: on voxel-centre planes (one axis, two), along a
/// centre line, through centres diagonally (every crossing a corner), on
/// a brick plane, starting inside and on a plane moving back, grazing a
/// corner, on the cube's faces and in the constant margin beyond the outer
/// centres.
#[test]
fn hard_rays_on_centre_planes_corners_and_brick_planes() {
    let mut random = Random(13);
    let dims = [16, 16, 16];
    let field = VoxelField::new(ball_volume(&mut random, dims, SampleType::F64, 1.0));
    let c = |k: usize| (k as f64 + 0.5) / 16.0;
    let rays: [([f64; 3], [f64; 3], f64, f64); 11] = [
        ([0.0, c(3), 0.3], [1.0, 0.0, 0.4], 0.0, 1.0),
        ([c(8), 0.0, c(5)], [0.0, 1.0, 0.0], 0.0, 1.0),
        ([c(8), c(8), 0.0], [0.0, 0.0, 1.0], 0.0, 1.0),
        ([c(0), c(0), c(0)], [1.0, 1.0, 1.0], 0.0, 15.0 / 16.0),
        ([c(15), c(15), 0.5], [-1.0, -1.0, 0.0], 0.0, 15.0 / 16.0),
        ([c(8), 0.3, 0.2], [-1.0, 0.2, 0.3], 0.0, 0.5),
        ([0.4, 0.45, 0.5], [0.3, 0.2, 0.1], 0.0, 1.5),
        ([0.0, 0.0, 0.3], [0.0, 0.0, 1.0], 0.0, 0.7),
        ([1.0, 0.0, 0.0], [-1.0, 1e-17, 1.0], 0.0, 1.0),
        ([0.01, 0.99, 0.5], [0.0, 0.0, 1.0], -0.5, 0.5),
        ([0.5, 0.5, 0.5], [-0.25, 0.5, -0.125], -1.0, 1.0),
    ];
    for (o, d, enter, leave) in rays {
        let ray = (o, d, enter, leave);
        let reference = reference_integral(field.volume(), o, d, enter, leave);
        let walked = check_walk(&field, field.walk(o, d, enter, leave), ray, 1.0);
        let skipping = field.walk_skipping(o, d, enter, leave, &never);
        let skipped = check_walk(&field, skipping, ray, 1.0);
        for value in [walked, skipped] {
            assert!(
                (value - reference).abs() <= 4.0 * EXACT,
                "ray {o:?} + s {d:?}: {value} vs {reference}"
            );
        }
    }
}

/// A brick the predicate rules out is one constant segment at its low end;
/// the predicate sees each brick's exact range; the cost counts cells walked plus bricks skipped.
#[test]
fn skipped_bricks_are_one_constant_segment_each() {
    let mut random = Random(17);
    let field = VoxelField::new(ball_volume(
        &mut random,
        [33, 33, 33],
        SampleType::U8,
        256.0,
    ));
    let (o, d) = ([0.0, 0.5, 0.5], [1.0, 0.0, 0.0]);
    let all: Vec<Segment> = field.walk(o, d, 0.0, 1.0).collect();
    let full = field.walk(o, d, 0.0, 1.0);
    let cells = {
        let mut walk = full;
        walk.by_ref().for_each(drop);
        walk.cells()
    };
    assert_eq!(cells as usize, all.len());
    let everything = |_: f64, _: f64| true;
    let skipped: Vec<Segment> = field.walk_skipping(o, d, 0.0, 1.0, &everything).collect();
    // Four bricks of 8 cells along x.
    assert_eq!(skipped.len(), 4);
    let ranges: Vec<[f64; 2]> = (0..4).map(|b| field.bricks.range([b, 2, 2])).collect();
    for (segment, range) in skipped.iter().zip(&ranges) {
        assert_eq!(segment.cubic, [range[0], 0.0, 0.0, 0.0]);
    }
    // The predicate is asked about each non-constant brick once; a
    // constant one is skipped whatever it says, exactly.
    let seen = std::cell::RefCell::new(Vec::new());
    let record = |low: f64, high: f64| {
        seen.borrow_mut().push([low, high]);
        false
    };
    let kept: f64 = field
        .walk_skipping(o, d, 0.0, 1.0, &record)
        .map(|s| s.integral())
        .sum();
    let walked: f64 = all.iter().map(Segment::integral).sum();
    assert!((kept - walked).abs() <= EXACT * 256.0);
    let varying: Vec<[f64; 2]> = ranges.iter().filter(|r| r[0] < r[1]).cloned().collect();
    assert!(varying.len() >= 2);
    assert_eq!(*seen.borrow(), varying);
    let zero = VoxelField::new(Volume::new([20, 20, 20], vec![0.0; 8000]));
    let mut walk = zero.walk_skipping(o, d, 0.0, 1.0, &never);
    assert_eq!(walk.by_ref().count(), 3);
    assert_eq!(walk.cells(), 3);
}

/// Skips nothing but constant bricks.
fn never(_: f64, _: f64) -> bool {
    false
}

/// Pointwise evaluation is the volume's interpolant, and its gradient the
/// derivative: exact for a linear field between the outer centres, zero
/// beyond them along that axis, and central differences elsewhere.
#[test]
fn evaluation_and_gradient_are_the_interpolants() {
    let dims = [5, 4, 1];
    let values: Vec<f64> = (0..20)
        .map(|v| (3 * (v % 5) + 7 * (v / 5)) as f64)
        .collect();
    let field = VoxelField::new(Volume::of_type(dims, &values, SampleType::I16).unwrap());
    let x = [0.37, 0.52, 0.61];
    let (value, gradient) = field.evaluate_with_gradient(x);
    assert_eq!(value, field.evaluate(x));
    assert!((value - field.volume().sample(x)).abs() < EXACT * 40.0);
    assert!((gradient[0] - 15.0).abs() < 1e-12 && (gradient[1] - 28.0).abs() < 1e-12);
    assert_eq!(gradient[2], 0.0);
    assert_eq!(field.evaluate_with_gradient([0.05, 0.5, 0.5]).1[0], 0.0);
    let mut random = Random(19);
    let field = VoxelField::new(ball_volume(&mut random, [7, 6, 5], SampleType::F64, 1.0));
    for _ in 0..1000 {
        let x = random.point();
        assert!((field.evaluate(x) - field.volume().sample(x)).abs() <= EXACT);
        let (_, gradient) = field.evaluate_with_gradient(x);
        for j in 0..3 {
            let h = 1e-7;
            let mut up = x;
            up[j] += h;
            let mut down = x;
            down[j] -= h;
            let difference = (field.evaluate(up) - field.evaluate(down)) / (2.0 * h);
            // Unless the step crossed a centre plane, where the slope jumps.
            let cell = |y: f64| (y * [7.0, 6.0, 5.0][j] - 0.5).floor();
            if cell(up[j]) == cell(down[j]) {
                assert!((difference - gradient[j]).abs() < 1e-5, "{x:?} axis {j}");
            }
        }
    }
}

/// Memory: the voxels in their own type plus 16 bytes per brick.
#[test]
fn bytes_are_the_voxels_plus_the_brick_ranges() {
    let volume = Volume::of_type([17, 17, 17], &[0.0; 17 * 17 * 17], SampleType::U8).unwrap();
    let field = VoxelField::new(volume);
    assert_eq!(field.bytes(), 17 * 17 * 17 + 8 * 16);
    assert!(Volume::of_type([1, 1, 1], &[256.0], SampleType::U8).is_none());
    assert!(Volume::of_type([1, 1, 1], &[0.5], SampleType::I16).is_none());
    assert!(Volume::of_type([1, 1, 1], &[f64::NAN], SampleType::F64).is_none());
}
