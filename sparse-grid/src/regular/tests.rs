use super::*;
use crate::Basis;
use proptest::prelude::*;

/// |l|_1 <= n + 2 point count: sum over k = 3..n+2 of C(k-1, 2) 2^(k-3).
fn expected_points(n: u32) -> usize {
    (3..=n as usize + 2)
        .map(|k| (k - 1) * (k - 2) / 2 * (1 << (k - 3)))
        .sum()
}

fn smooth(x: [f64; 3]) -> f64 {
    (3.0 * x[0]).sin() * (1.0 + x[1] * x[1]) * (2.0 * x[2]).exp()
}

#[test]
fn point_counts_match_sgpp_regular_grids() {
    // SG++ `createLinearGrid(3).getGenerator().regular(n)` sizes.
    assert_eq!(RegularGrid::new(1).unwrap().num_points(), 1);
    assert_eq!(RegularGrid::new(2).unwrap().num_points(), 7);
    assert_eq!(RegularGrid::new(10).unwrap().num_points(), 47103);
    assert_eq!(RegularGrid::new(12).unwrap().num_points(), 274431);
    for n in 1..=8 {
        assert_eq!(
            RegularGrid::new(n).unwrap().num_points(),
            expected_points(n)
        );
        let subspaces = RegularGrid::new(n).unwrap().subspaces().len();
        assert_eq!(subspaces, ((n + 2) * (n + 1) * n / 6) as usize, "C(n+2, 3)");
    }
}

#[test]
fn levels_out_of_range_are_refused() {
    assert!(matches!(
        RegularGrid::new(0),
        Err(GridError::LevelOutOfRange { .. })
    ));
    assert!(matches!(
        RegularGrid::new(21),
        Err(GridError::LevelOutOfRange { .. })
    ));
}

#[test]
fn positions_are_a_bijection() {
    let grid = RegularGrid::new(5).unwrap();
    for position in 0..grid.num_points() {
        let point = grid.point_at(position);
        assert_eq!(grid.position_of(point), Some(position));
    }
}

#[test]
fn a_single_basis_function_has_one_surplus() {
    // The hat of point (l, i) = ((2, 1, 3), (3, 1, 5)) lies in the space, so
    // hierarchization must find exactly that surplus and nothing else.
    let point = GridPoint {
        level: [2, 1, 3],
        index: [3, 1, 5],
    };
    let hat = move |x: [f64; 3]| -> f64 {
        (0..3)
            .map(|j| {
                (1.0 - ((1u64 << point.level[j]) as f64 * x[j] - point.index[j] as f64).abs())
                    .max(0.0)
            })
            .product()
    };
    let grid = RegularGrid::from_function(4, hat).unwrap();
    let position = grid.position_of(point).unwrap();
    for (p, &c) in grid.coefficients().iter().enumerate() {
        let want = if p == position { 1.0 } else { 0.0 };
        assert!(
            (c - want).abs() < 1e-15,
            "surplus at {:?} = {c}",
            grid.point_at(p)
        );
    }
}

#[test]
fn zero_on_the_boundary_faces_edges_and_corners() {
    let grid = RegularGrid::from_function(5, |_| 1.0).unwrap();
    for x in [
        [0.0, 0.5, 0.5],
        [1.0, 0.5, 0.5],
        [0.5, 0.5, 1.0],
        [0.0, 0.0, 0.5],
        [1.0, 1.0, 1.0],
        [0.0, 0.0, 0.0],
    ] {
        assert_eq!(grid.evaluate(x), 0.0, "at {x:?}");
    }
    assert_eq!(grid.evaluate([-1e-300, 0.5, 0.5]), 0.0);
    assert_eq!(grid.evaluate([0.5, 1.0 + f64::EPSILON, 0.5]), 0.0);
    assert!(grid.evaluate([0.5, 0.5, 0.5]) == 1.0);
}

#[test]
fn error_decreases_with_level() {
    let f = |x: [f64; 3]| 64.0 * x[0] * (1.0 - x[0]) * x[1] * (1.0 - x[1]) * x[2] * (1.0 - x[2]);
    let probes: Vec<[f64; 3]> = (0..200)
        .map(|k| {
            let t = k as f64 * 0.618_033_988_749_895;
            [t.fract(), (t * 1.7).fract(), (t * 2.9).fract()]
        })
        .collect();
    let max_error = |level| {
        let grid = RegularGrid::from_function(level, f).unwrap();
        probes
            .iter()
            .map(|&x| (grid.evaluate(x) - f(x)).abs())
            .fold(0.0, f64::max)
    };
    let (e4, e6, e8) = (max_error(4), max_error(6), max_error(8));
    assert!(e6 < e4 / 4.0 && e8 < e6 / 4.0, "errors {e4} {e6} {e8}");
    assert!(e8 < 2e-3, "level-8 error {e8}");
}

#[test]
fn non_finite_samples_are_refused_with_the_point_named() {
    let err = RegularGrid::from_function(3, |x| if x == [0.5, 0.25, 0.5] { f64::NAN } else { 1.0 })
        .unwrap_err();
    match &err {
        GridError::NonFiniteValue {
            x, level, index, ..
        } => {
            assert_eq!(*x, [0.5, 0.25, 0.5]);
            assert_eq!(*level, [1, 2, 1]);
            assert_eq!(*index, [1, 1, 1]);
        }
        other => panic!("unexpected {other:?}"),
    }
    assert!(err.to_string().contains("0.25"));
}

proptest! {
    /// On dyadic planes the hats of one level meet; either side's formula
    /// must give the same value as a point nudged off the plane, in the limit.
    #[test]
    fn continuous_across_dyadic_planes(k in 1u32..64, y in 0.0f64..1.0, z in 0.0f64..1.0) {
        let grid = RegularGrid::from_function(6, smooth).unwrap();
        let x = k as f64 / 64.0;
        let at = grid.evaluate([x, y, z]);
        let below = grid.evaluate([x - 1e-12, y, z]);
        let above = grid.evaluate([x + 1e-12, y, z]);
        prop_assert!((at - below).abs() < 1e-9 && (at - above).abs() < 1e-9);
    }
}

/// Central differences of the piecewise-trilinear interpolant inside one
/// cell (no plane of the finest level between x - h and x + h) are exact up
/// to rounding: the function is linear in each coordinate there.
#[test]
fn the_gradient_is_the_derivative_inside_a_cell() {
    let grid = RegularGrid::from_function(7, smooth).unwrap();
    let cell = 1.0 / 128.0;
    for point in [[0.3, 0.6, 0.2], [0.71, 0.05, 0.93], [0.5 + cell / 2.0; 3]] {
        let (value, gradient) = grid.evaluate_with_gradient(point);
        // The two sum the same terms in different orders.
        assert!((value - grid.evaluate(point)).abs() < 1e-14 * value.abs().max(1.0));
        let h = cell * 1e-3;
        for j in 0..3 {
            let (mut plus, mut minus) = (point, point);
            plus[j] += h;
            minus[j] -= h;
            let difference = (grid.evaluate(plus) - grid.evaluate(minus)) / (2.0 * h);
            let scale = 1.0 + gradient[j].abs();
            assert!(
                (difference - gradient[j]).abs() < 1e-8 * scale,
                "{point:?} dim {j}: {} against {difference}",
                gradient[j]
            );
        }
    }
}

/// On a grid plane (nodes of every level included) the gradient is the
/// one-sided limit from +x_j, and on the face x_j = 1 the one from -x_j.
#[test]
fn on_grid_planes_and_faces_the_gradient_is_one_sided() {
    let grid = RegularGrid::from_function(5, smooth).unwrap();
    let h = 1e-9;
    for x in [0.0, 0.25, 0.5, 0.59375, 1.0] {
        let point = [x, 0.4, 0.7];
        let (_, gradient) = grid.evaluate_with_gradient(point);
        let side = if x < 1.0 { h } else { -h };
        let mut nudged = point;
        nudged[0] += side;
        let one_sided = (grid.evaluate(nudged) - grid.evaluate(point)) / side;
        assert!(
            (gradient[0] - one_sided).abs() < 1e-5 * (1.0 + one_sided.abs()),
            "x = {x}: {} against {one_sided}",
            gradient[0]
        );
    }
    assert_eq!(
        grid.evaluate_with_gradient([1.5, 0.5, 0.5]),
        (0.0, [0.0; 3])
    );
}

#[test]
fn point_counts_without_building_and_grids_from_surpluses() {
    for level in 1..=MAX_LEVEL {
        assert_eq!(
            RegularGrid::points_at_level(Basis::Linear, level).unwrap(),
            expected_points(level)
        );
    }
    assert!(RegularGrid::points_at_level(Basis::Linear, 0).is_err());
    let grid = RegularGrid::from_function(4, smooth).unwrap();
    let copy = RegularGrid::from_surpluses(Basis::Linear, 4, grid.coefficients().to_vec()).unwrap();
    assert_eq!(
        copy.evaluate([0.3, 0.2, 0.9]),
        grid.evaluate([0.3, 0.2, 0.9])
    );
    assert_eq!(
        RegularGrid::from_surpluses(Basis::Linear, 4, vec![0.0; 3]).unwrap_err(),
        GridError::WrongValueCount {
            expected: grid.num_points(),
            got: 3
        }
    );
    let mut bad = grid.coefficients().to_vec();
    bad[7] = f64::INFINITY;
    assert!(matches!(
        RegularGrid::from_surpluses(Basis::Linear, 4, bad),
        Err(GridError::NonFiniteValue { .. })
    ));
}

/// Extreme magnitudes: fields scaled to 1e300 and 1e-300 (no overflow, no
/// underflow on the way) give back every sample to 1e-12 of their scale
/// after hierarchization and evaluation; 1e6 plus detail 1e-3 gives it back
/// to 1e-9 absolute, a millionth of the detail (the offset alone rounds by
/// 1e6 * 2^-52 = 2.2e-10 per operation).
#[test]
fn extreme_magnitudes_hierarchize_and_evaluate_within_tolerance() {
    for (scale, offset, tolerance) in [
        (1e300, 0.0, 1e-12 * 1e300),
        (1e-300, 0.0, 1e-12 * 1e-300),
        (1e-3, 1e6, 1e-9),
    ] {
        let f = |x: [f64; 3]| offset + scale * smooth(x);
        let grid = RegularGrid::from_function(6, f).unwrap();
        assert!(grid.coefficients().iter().all(|c| c.is_finite()));
        for position in (0..grid.num_points()).step_by(7) {
            let x = grid.point_at(position).coordinates();
            let error = (grid.evaluate(x) - f(x)).abs();
            assert!(
                error <= tolerance,
                "scale {scale:e}, offset {offset:e}: error {error:e} at {x:?}"
            );
        }
    }
}

#[test]
fn batched_evaluation_is_pointwise_evaluation_bit_for_bit() {
    let grid = RegularGrid::from_function(6, smooth).unwrap();
    let points: Vec<[f64; 3]> = (0..1001)
        .map(|k| {
            let t = k as f64 / 1000.0;
            [t, (3.0 * t).fract(), (7.0 * t).fract()]
        })
        .collect();
    for threads in [1, 2, 3, 64] {
        let batch = grid.evaluate_batch(&points, threads);
        for (x, v) in points.iter().zip(&batch) {
            assert_eq!(v.to_bits(), grid.evaluate(*x).to_bits());
        }
    }
    assert!(grid.evaluate_batch(&[], 4).is_empty());
}

/// SG++ `regular(n)` sizes of the other bases (pysgpp 3.3.1): modlinear
/// has linear's points; linearBoundary counts level 0 as level 1.
#[test]
fn point_counts_of_the_other_bases_match_sgpp() {
    for (basis, level, points) in [
        (Basis::LinearBoundary, 1, 27),
        (Basis::LinearBoundary, 2, 81),
        (Basis::LinearBoundary, 6, 3713),
        (Basis::LinearBoundary, 10, 114_689),
        (Basis::ModLinear, 2, 7),
        (Basis::ModLinear, 10, 47103),
    ] {
        assert_eq!(
            RegularGrid::empty(basis, level).unwrap().num_points(),
            points
        );
        assert_eq!(RegularGrid::points_at_level(basis, level).unwrap(), points);
    }
    for basis in Basis::ALL {
        let grid = RegularGrid::empty(basis, 5).unwrap();
        for position in 0..grid.num_points() {
            let point = grid.point_at(position);
            assert!(point.effective_level_sum() <= 7);
            assert_eq!(grid.position_of(point), Some(position), "{basis} {point:?}");
        }
    }
}

/// For every basis: samples come back at the grid points (to 1e-12
/// relative), dehierarchization undoes hierarchization, and the gradient is
/// the derivative inside a cell.
#[test]
fn every_basis_interpolates_and_inverts_its_hierarchization() {
    for basis in Basis::ALL {
        for level in [1, 2, 4, 6] {
            let mut grid = RegularGrid::sample(basis, level, smooth, |_, _| {}).unwrap();
            let surpluses = grid.coefficients().to_vec();
            for position in 0..grid.num_points() {
                let x = grid.point_at(position).coordinates();
                let (got, want) = (grid.evaluate(x), smooth(x));
                assert!(
                    (got - want).abs() <= 1e-12 * 8.0,
                    "{basis} {level} {x:?}: {got} vs {want}"
                );
            }
            grid.dehierarchize();
            for position in 0..grid.num_points() {
                let x = grid.point_at(position).coordinates();
                assert!((grid.coefficients()[position] - smooth(x)).abs() <= 1e-12 * 8.0);
            }
            grid.hierarchize();
            for (a, b) in grid.coefficients().iter().zip(&surpluses) {
                assert!((a - b).abs() <= 1e-12 * 8.0, "{basis} {level}");
            }
        }
        let grid = RegularGrid::sample(basis, 6, smooth, |_, _| {}).unwrap();
        let h = 1e-3 / 64.0;
        for point in [[0.3, 0.6, 0.2], [0.71, 0.05, 0.93], [0.99, 0.005, 0.51]] {
            let (value, gradient) = grid.evaluate_with_gradient(point);
            assert!((value - grid.evaluate(point)).abs() < 1e-14 * value.abs().max(1.0));
            for j in 0..3 {
                let (mut plus, mut minus) = (point, point);
                (plus[j], minus[j]) = (point[j] + h, point[j] - h);
                let difference = (grid.evaluate(plus) - grid.evaluate(minus)) / (2.0 * h);
                assert!(
                    (difference - gradient[j]).abs() < 1e-8 * (1.0 + gradient[j].abs()),
                    "{basis} {point:?} dim {j}: {} against {difference}",
                    gradient[j]
                );
            }
        }
    }
}

/// Trilinear functions lie in the span of linearBoundary's level 0, and
/// affine ones in modlinear's levels 1 and 2: both are reproduced
/// everywhere (faces and corners included), with their exact gradient.
#[test]
fn linear_functions_are_exact_on_linear_boundary_grids() {
    let trilinear =
        |x: [f64; 3]| 1.0 + 2.0 * x[0] - 3.0 * x[1] + 0.5 * x[2] + 4.0 * x[0] * x[1] * x[2];
    let affine = |x: [f64; 3]| 1.0 + 2.0 * x[0] - 3.0 * x[1] + 0.5 * x[2];
    let boundary = RegularGrid::sample(Basis::LinearBoundary, 4, trilinear, |_, _| {}).unwrap();
    let modified = RegularGrid::sample(Basis::ModLinear, 2, affine, |_, _| {}).unwrap();
    let mut random = 12345u64;
    let mut next = || {
        random = random
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (random >> 11) as f64 / (1u64 << 53) as f64
    };
    let corners = [
        [0.0; 3],
        [1.0; 3],
        [1.0, 0.0, 1.0],
        [0.0, 0.5, 1.0],
        [0.25, 1.0, 0.0],
    ];
    let points: Vec<[f64; 3]> = corners
        .into_iter()
        .chain((0..500).map(|_| [next(), next(), next()]))
        .collect();
    for x in points {
        let want = trilinear(x);
        let (value, gradient) = boundary.evaluate_with_gradient(x);
        assert!(
            (value - want).abs() < 1e-14 * 8.0,
            "linearBoundary at {x:?}: {value} vs {want}"
        );
        let exact = [
            2.0 + 4.0 * x[1] * x[2],
            -3.0 + 4.0 * x[0] * x[2],
            0.5 + 4.0 * x[0] * x[1],
        ];
        for j in 0..3 {
            assert!(
                (gradient[j] - exact[j]).abs() < 1e-12,
                "{x:?} {j}: {gradient:?}"
            );
        }
        let (value, gradient) = modified.evaluate_with_gradient(x);
        assert!(
            (value - affine(x)).abs() < 1e-14 * 8.0,
            "modlinear at {x:?}: {value}"
        );
        for (g, e) in gradient.iter().zip([2.0, -3.0, 0.5]) {
            assert!(
                (g - e).abs() < 1e-12,
                "modlinear gradient at {x:?}: {gradient:?}"
            );
        }
    }
    // The interior basis cannot: it is 0 on the boundary.
    let interior = RegularGrid::from_function(4, affine).unwrap();
    assert_eq!(interior.evaluate([0.0, 0.3, 0.3]), 0.0);
}
