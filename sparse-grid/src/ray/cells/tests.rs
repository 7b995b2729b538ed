//! The cell walk against pointwise trilinear interpolation and against an
//! independent quadrature whose breakpoints are found by brute force.

use super::*;
use crate::ray::tests::{random_ray, Random, GAUSS_LEGENDRE};
use crate::volume::Volume;

/// Tolerance: 1e-12 of the value range (values below are in [-1, 1] or
/// scaled, and the range is stated per test).
const EXACT: f64 = 1e-12;

fn random_values(random: &mut Random, count: usize) -> Vec<f64> {
    (0..count).map(|_| 2.0 * random.point()[0] - 1.0).collect()
}

/// 5-point Gauss-Legendre of `pointwise` along the ray `(o, d, enter,
/// leave)` over each piece between its crossings of `planes` (positions per
/// axis), every plane tried: exact for a cubic per piece, and found without
/// the walk's stepping. (Also the voxel walk's reference.)
pub(crate) fn piecewise_integral(
    planes: [Vec<f64>; 3],
    pointwise: impl Fn([f64; 3]) -> f64,
    (o, d, enter, leave): ([f64; 3], [f64; 3], f64, f64),
) -> f64 {
    let mut breaks = vec![enter, leave];
    for j in 0..3 {
        if d[j] == 0.0 {
            continue;
        }
        for plane in &planes[j] {
            let s = (plane - o[j]) / d[j];
            if s > enter && s < leave {
                breaks.push(s);
            }
        }
    }
    breaks.sort_by(f64::total_cmp);
    let at = |s: f64| pointwise(std::array::from_fn(|j| o[j] + s * d[j]));
    breaks
        .windows(2)
        .map(|w| {
            let (mid, half) = (0.5 * (w[0] + w[1]), 0.5 * (w[1] - w[0]));
            GAUSS_LEGENDRE
                .iter()
                .map(|(x, w)| w * at(mid + half * x))
                .sum::<f64>()
                * half
        })
        .sum()
}

/// [`piecewise_integral`] of a lattice's pointwise values over its nodes'
/// planes.
fn reference_integral(
    lattice: &Lattice<f64>,
    o: [f64; 3],
    d: [f64; 3],
    enter: f64,
    leave: f64,
) -> f64 {
    let planes = lattice
        .axes
        .map(|a| (0..a.nodes).map(|k| a.plane(k as i64)).collect());
    piecewise_integral(planes, |x| lattice.at(x), (o, d, enter, leave))
}

/// Checks that `segments` of the ray `(o, d, enter, leave)` tile `[enter,
/// leave]` and equal `pointwise` values at four places each to 1e-12 of
/// `range`; returns their integral. (Also the voxel walk's check.)
pub(crate) fn check_segments(
    segments: impl Iterator<Item = Segment>,
    pointwise: impl Fn([f64; 3]) -> f64,
    (o, d, enter, leave): ([f64; 3], [f64; 3], f64, f64),
    range: f64,
) -> f64 {
    let mut covered = enter;
    let mut integral = 0.0;
    for segment in segments {
        assert!(
            (segment.start - covered).abs() <= 1e-12 * (1.0 + covered.abs()),
            "gap: {covered} to {}",
            segment.start
        );
        assert!(segment.length > 0.0);
        covered = segment.end();
        for t in [0.0, 0.3, 0.5, 1.0] {
            let u = t * segment.length;
            let x = std::array::from_fn(|j| o[j] + (segment.start + u) * d[j]);
            let (walked, exact) = (segment.value_at(u), pointwise(x));
            assert!(
                (walked - exact).abs() <= EXACT * range,
                "ray {o:?} + s {d:?} at s = {}: walked {walked}, pointwise {exact}",
                segment.start + u
            );
        }
        integral += segment.integral();
    }
    if leave > enter {
        assert!(
            (covered - leave).abs() <= 1e-12 * (1.0 + leave.abs()),
            "ends at {covered}, not {leave}"
        );
    }
    integral
}

/// [`check_segments`] of a lattice's own walk against its pointwise values.
fn check_walk(
    lattice: &Lattice<f64>,
    o: [f64; 3],
    d: [f64; 3],
    enter: f64,
    leave: f64,
    range: f64,
) -> f64 {
    let walk = lattice.walk(o, d, enter, leave);
    check_segments(walk, |x| lattice.at(x), (o, d, enter, leave), range)
}

/// 10^5 random rays through cell-centred and spanning lattices of random
/// values (entering, leaving, missing, from inside): every segment equals
/// pointwise interpolation to 1e-12 of the range, and each ray's integral
/// the brute-force quadrature to 1e-12 relative to range times length.
#[test]
fn random_rays_agree_with_pointwise_interpolation_and_quadrature() {
    let mut random = Random(42);
    let shapes: [[LatticeAxis; 3]; 3] = [
        [7, 5, 3].map(LatticeAxis::cell_centred),
        [
            LatticeAxis::spanning(0.25, 0.5, 8),
            LatticeAxis::spanning(0.0, 1.0, 3),
            LatticeAxis::spanning(0.5, 0.625, 1),
        ],
        [1, 2, 9].map(LatticeAxis::cell_centred),
    ];
    for axes in shapes {
        let values = random_values(&mut random, axes.iter().map(|a| a.nodes).product());
        let lattice = Lattice::dense(&values, axes);
        for _ in 0..33_334 {
            let (o, d) = random_ray(&mut random);
            let (enter, leave) = (random.point()[0] * 0.3, 0.7 + 0.3 * random.point()[1]);
            let walked = check_walk(&lattice, o, d, enter, leave, 2.0);
            let reference = reference_integral(&lattice, o, d, enter, leave);
            let length = (leave - enter) * d.iter().map(|c| c * c).sum::<f64>().sqrt();
            assert!(
                (walked - reference).abs() <= EXACT * 2.0 * (1.0 + length),
                "ray {o:?} + s {d:?}: integral {walked}, reference {reference}"
            );
        }
    }
}

/// The cell-centred lattice is the volume's own interpolant
/// ([`Volume::sample`]): constant beyond the outer centres.
#[test]
fn cell_centred_lattices_are_the_volumes_interpolant() {
    let mut random = Random(7);
    let dims = [5, 4, 6];
    let values = random_values(&mut random, 120);
    let volume = Volume::new(dims, values.clone());
    let lattice = Lattice::dense(&values, dims.map(LatticeAxis::cell_centred));
    for _ in 0..10_000 {
        let x = random.point();
        assert!((lattice.at(x) - volume.sample(x)).abs() <= EXACT);
    }
    for x in [[0.0; 3], [1.0; 3], [0.0, 1.0, 0.5], [0.1, 0.0, 1.0]] {
        assert!((lattice.at(x) - volume.sample(x)).abs() <= EXACT);
    }
}

/// The hard cases, each checked against pointwise values and quadrature:
/// rays in a node plane (x, y and both), along a lattice edge, through
/// nodes diagonally (every crossing a corner), starting on a plane moving
/// back, starting and ending inside, on the box's faces, grazing a corner,
/// and parallel to an axis outside the nodes (the constant margin).
#[test]
fn hard_rays_in_planes_edges_and_corners() {
    let mut random = Random(3);
    let axes = [4, 4, 4].map(|n| LatticeAxis::spanning(0.0, 1.0, n));
    let values = random_values(&mut random, 125);
    let lattice = Lattice::dense(&values, axes);
    let rays: [([f64; 3], [f64; 3], f64, f64); 10] = [
        ([0.0, 0.25, 0.3], [1.0, 0.0, 0.4], 0.0, 1.0),
        ([0.5, 0.0, 0.1], [0.0, 1.0, 0.7], 0.0, 1.0),
        ([0.25, 0.75, 0.0], [0.0, 0.0, 1.0], 0.0, 1.0),
        ([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], 0.0, 1.0),
        ([1.0, 1.0, 0.5], [-1.0, -1.0, 0.0], 0.0, 1.0),
        ([0.75, 0.3, 0.2], [-1.0, 0.2, 0.3], 0.0, 0.7),
        ([0.1, 0.2, 0.3], [0.3, 0.2, 0.1], 0.1, 2.0),
        ([0.0, 0.0, 0.3], [0.0, 0.0, 1.0], 0.0, 0.7),
        ([1.0, 0.0, 0.0], [-1.0, 1e-17, 1.0], 0.0, 1.0),
        ([0.5, 0.5, 0.5], [-0.25, 0.5, -0.125], -1.0, 1.0),
    ];
    for (o, d, enter, leave) in rays {
        let walked = check_walk(&lattice, o, d, enter, leave, 2.0);
        let reference = reference_integral(&lattice, o, d, enter, leave);
        assert!(
            (walked - reference).abs() <= 1e-12 * 4.0,
            "ray {o:?} + s {d:?}: {walked} vs {reference}"
        );
    }
    // The constant margin of a cell-centred lattice.
    let centred = Lattice::dense(&values, [5, 5, 5].map(LatticeAxis::cell_centred));
    check_walk(&centred, [0.05, 0.0, 0.05], [0.0, 1.0, 0.0], 0.0, 1.0, 2.0);
    check_walk(&centred, [0.0, 0.0, 0.0], [1.0, 1.0, 1.0], 0.0, 1.0, 2.0);
}

/// A linear field is reproduced exactly at extreme value ranges, and the
/// walk's cost is the number of cells it crossed.
#[test]
fn linear_fields_at_extreme_ranges_and_the_cell_count() {
    for scale in [1e-300, 1.0, 1e300] {
        let axes = [3, 3, 3].map(|n| LatticeAxis::spanning(0.0, 1.0, n));
        let values: Vec<f64> = (0..64)
            .map(|k| scale * ((k % 4) as f64 + 2.0 * (k / 4 % 4) as f64 - (k / 16) as f64) / 3.0)
            .collect();
        let lattice = Lattice::dense(&values, axes);
        let mut walk = lattice.walk([0.0, 0.1, 0.2], [1.0, 0.0, 0.0], 0.0, 1.0);
        for segment in walk.by_ref() {
            let exact = |s: f64| scale * (s + 2.0 * 0.1 - 0.2);
            assert!((segment.value_at(0.0) - exact(segment.start)).abs() <= 1e-14 * scale);
            assert!((segment.cubic[1] - scale).abs() <= 1e-14 * scale);
            assert_eq!([segment.cubic[2], segment.cubic[3]], [0.0, 0.0]);
        }
        assert_eq!(walk.cells(), 3);
    }
    // Nothing for an empty or NaN interval.
    let values = [0.0f64; 8];
    let lattice = Lattice::dense(
        &values,
        [1, 1, 1].map(|n| LatticeAxis::spanning(0.0, 1.0, n)),
    );
    assert_eq!(lattice.walk([0.5; 3], [1.0; 3], 0.5, 0.5).count(), 0);
    assert_eq!(lattice.walk([0.5; 3], [1.0; 3], f64::NAN, 1.0).count(), 0);
}
