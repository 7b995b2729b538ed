use super::*;
use crate::analytic;
use std::collections::HashMap as Map;

/// Grids and cases keyed by (basis, function) names.
type ByCase<T> = Map<(String, String), T>;

fn basis_named(name: &str) -> Basis {
    Basis::from_sgpp_name(name).unwrap()
}

/// The grids SG++ refined (scripts/sgpp-fixtures.py), by basis and
/// function: points and SG++'s surpluses.
fn sgpp_refined() -> ByCase<(Vec<GridPoint>, Vec<f64>)> {
    let csv = include_str!("../../tests/fixtures/adaptive-points.csv");
    let mut grids: ByCase<(Vec<GridPoint>, Vec<f64>)> = Map::new();
    for line in csv.lines().filter(|l| !l.starts_with('#')) {
        let f: Vec<&str> = line.split(',').collect();
        let n: Vec<u32> = f[2..8].iter().map(|t| t.parse().unwrap()).collect();
        let point = GridPoint {
            level: [n[0] as u8, n[2] as u8, n[4] as u8],
            index: [n[1], n[3], n[5]],
        };
        let entry = grids.entry((f[0].into(), f[1].into())).or_default();
        entry.0.push(point);
        entry.1.push(f[8].parse().unwrap());
    }
    grids
}

fn value_range(grid: &AdaptiveGrid) -> f64 {
    let mut nodal = grid.clone();
    nodal.dehierarchize();
    let high = nodal
        .coefficients()
        .iter()
        .cloned()
        .fold(f64::MIN, f64::max);
    let low = nodal
        .coefficients()
        .iter()
        .cloned()
        .fold(f64::MAX, f64::min);
    (high - low).max(f64::MIN_POSITIVE)
}

/// SG++'s adaptive grids (twelve rounds of its surplus refinement from
/// level 2, six points a round, reaching levels 4 to 14,
/// every basis, the smooth, kinked and discontinuous Genz functions): our
/// hierarchization of the samples gives SG++'s surpluses, and our
/// evaluation SG++'s values at the hard points, to 1e-12 of the value range.
#[test]
fn sgpp_refined_grids_hierarchize_and_evaluate_as_sgpp_does() {
    let grids = sgpp_refined();
    assert_eq!(grids.len(), 9);
    let mut hard: ByCase<Vec<([f64; 3], f64)>> = Map::new();
    for line in include_str!("../../tests/fixtures/adaptive-hard-points.csv")
        .lines()
        .filter(|l| !l.starts_with('#'))
    {
        let f: Vec<&str> = line.split(',').collect();
        let v: Vec<f64> = f[2..6].iter().map(|t| t.parse().unwrap()).collect();
        hard.entry((f[0].into(), f[1].into()))
            .or_default()
            .push(([v[0], v[1], v[2]], v[3]));
    }
    for ((basis, function), (points, surpluses)) in &grids {
        let sgpp = AdaptiveGrid::from_points(basis_named(basis), points, surpluses).unwrap();
        assert!(sgpp.finest_level() >= 4, "{basis} {function}: refined");
        let range = value_range(&sgpp);
        let f = analytic::by_name(function).unwrap();
        let samples: Vec<f64> = points.iter().map(|p| f(p.coordinates())).collect();
        let mut ours = AdaptiveGrid::from_points(basis_named(basis), points, &samples).unwrap();
        ours.hierarchize();
        for (k, (a, b)) in ours.coefficients().iter().zip(surpluses).enumerate() {
            assert!(
                (a - b).abs() <= 1e-12 * range,
                "{basis} {function} point {:?}: {a} against SG++ {b}",
                points[k]
            );
        }
        let cases = &hard[&(basis.clone(), function.clone())];
        assert_eq!(cases.len(), 16);
        for &(x, value) in cases {
            for grid in [&sgpp, &ours] {
                let got = grid.evaluate(x);
                assert!(
                    (got - value).abs() <= 1e-12 * range,
                    "{basis} {function} at {x:?}: {got} against SG++ {value}"
                );
            }
        }
    }
}

#[test]
fn sgpp_text_of_an_adaptive_grid_imports() {
    let grids = sgpp_refined();
    for (basis, grid, alpha) in [
        (
            "linear",
            include_str!("../../tests/fixtures/adaptive-linear.grid"),
            include_str!("../../tests/fixtures/adaptive-linear.alpha"),
        ),
        (
            "linearBoundary",
            include_str!("../../tests/fixtures/adaptive-linearBoundary.grid"),
            include_str!("../../tests/fixtures/adaptive-linearBoundary.alpha"),
        ),
        (
            "modlinear",
            include_str!("../../tests/fixtures/adaptive-modlinear.grid"),
            include_str!("../../tests/fixtures/adaptive-modlinear.alpha"),
        ),
    ] {
        let imported = crate::sgpp::import_adaptive(grid, alpha).unwrap();
        let (points, surpluses) = &grids[&(basis.to_string(), "genz_continuous".to_string())];
        assert_eq!(imported.basis(), basis_named(basis));
        assert_eq!(imported.points(), &points[..]);
        assert_eq!(imported.coefficients(), &surpluses[..]);
        // Not a regular grid: the regular import says so and points here.
        let error = crate::sgpp::import(grid, alpha).unwrap_err().to_string();
        assert!(error.contains("import it as an adaptive grid"), "{error}");
    }
}

#[test]
fn a_regular_grid_as_an_adaptive_one_is_the_same_interpolant() {
    for basis in Basis::ALL {
        let regular = RegularGrid::sample(basis, 4, analytic::genz_continuous, |_, _| {}).unwrap();
        let adaptive = AdaptiveGrid::from_regular(&regular);
        let mut nodal = adaptive.clone();
        nodal.dehierarchize();
        for (p, point) in nodal.points().iter().enumerate() {
            let want = analytic::genz_continuous(point.coordinates());
            assert!((nodal.coefficients()[p] - want).abs() < 1e-13);
        }
        for k in 0..500 {
            let t = k as f64 * 0.618_033_988_749_895;
            let x = [t.fract(), (t * 1.7).fract(), (t * 2.9).fract()];
            let (a, b) = (
                adaptive.evaluate_with_gradient(x),
                regular.evaluate_with_gradient(x),
            );
            assert!((a.0 - b.0).abs() < 1e-14, "{basis} {x:?}");
            for j in 0..3 {
                assert!((a.1[j] - b.1[j]).abs() < 1e-11 * (1.0 + b.1[j].abs()));
            }
        }
    }
}

/// Numerical stability: a kink at the non-dyadic x = 1/3 in one direction
/// only refines that direction, down to level 20 (2^-20 = 9.5e-7 apart),
/// where refinement stops and says what is left. The grid reproduces its
/// samples to 1e-12, and its error near the kink stays within the detail
/// left, far below a regular grid's.
#[test]
fn a_grid_refined_to_level_20_along_one_direction_stays_exact() {
    let kink = |x: [f64; 3]| (x[0] - 1.0 / 3.0).abs() + 0.25 * x[1] - 0.5 * x[2];
    let tolerance = 1e-7;
    let (grid, refinement) =
        AdaptiveGrid::refine_to_tolerance(Basis::LinearBoundary, 2, kink, tolerance, 200_000)
            .unwrap();
    assert_eq!(grid.finest_level(), MAX_LEVEL);
    let finest = |j: usize| grid.points().iter().map(|p| p.level[j]).max().unwrap();
    assert_eq!(
        (finest(0), finest(1), finest(2)),
        (20, 2, 2),
        "only x refines"
    );
    assert!(grid.num_points() < 2000, "{} points", grid.num_points());
    assert!(refinement.rounds >= 18);
    // Refinement stopped at the finest level, with detail of about 2^-20
    // (the kink's slope jump times the spacing) left.
    assert!(refinement.unresolved > tolerance && refinement.unresolved < 2f64.powi(-19));
    for point in grid.points() {
        let x = point.coordinates();
        assert!((grid.evaluate(x) - kink(x)).abs() < 1e-12, "at {x:?}");
    }
    let mut worst: f64 = 0.0;
    for k in 0..20_000 {
        let t = k as f64 * 0.618_033_988_749_895;
        let x = [
            1.0 / 3.0 + 1e-3 * (t.fract() - 0.5),
            (t * 1.7).fract(),
            (t * 2.9).fract(),
        ];
        worst = worst.max((grid.evaluate(x) - kink(x)).abs());
    }
    assert!(
        worst <= refinement.unresolved,
        "error {worst:e} near the kink"
    );
    let regular = RegularGrid::sample(Basis::LinearBoundary, 10, kink, |_, _| {}).unwrap();
    let x = [1.0 / 3.0, 0.3, 0.7];
    let regular_error = (regular.evaluate(x) - kink(x)).abs();
    assert!(
        regular_error > 100.0 * worst,
        "{regular_error:e} against {worst:e}"
    );
}

/// Max error at 20 000 points of a fixed quasi-random sequence.
fn max_error(grid: impl Fn([f64; 3]) -> f64, f: fn([f64; 3]) -> f64) -> f64 {
    (0..20_000)
        .map(|k| {
            let t = k as f64 * 0.618_033_988_749_895;
            let x = [t.fract(), (t * 1.7).fract(), (t * 2.9).fract()];
            (grid(x) - f(x)).abs()
        })
        .fold(0.0, f64::max)
}

/// Adaptive refinement against the regular grid of level 10
/// (linearBoundary, 114 689 points): on the kinked Genz function, tolerance
/// 1e-3 reaches its accuracy with 7476 points (15x fewer; regular 9.7e-4,
/// adaptive 1.1e-3); on the Gaussian, 1e-4 beats it (2.2e-4 against 6.8e-4)
/// with 51 644 points. A point limit stops refinement and reports the
/// detail left.
#[test]
fn refinement_keeps_only_the_points_that_carry_detail() {
    let basis = Basis::LinearBoundary;
    for (f, tolerance, most_points, error_ratio) in [
        (
            analytic::genz_continuous as fn([f64; 3]) -> f64,
            1e-3,
            8000,
            1.25,
        ),
        (analytic::genz_gaussian, 1e-4, 55_000, 0.5),
    ] {
        let (grid, refinement) =
            AdaptiveGrid::refine_to_tolerance(basis, 2, f, tolerance, 1_000_000).unwrap();
        assert_eq!(refinement.unresolved, 0.0);
        let regular = RegularGrid::sample(basis, 10, f, |_, _| {}).unwrap();
        let (adaptive_error, regular_error) = (
            max_error(|x| grid.evaluate(x), f),
            max_error(|x| regular.evaluate(x), f),
        );
        assert!(
            grid.num_points() <= most_points && adaptive_error <= error_ratio * regular_error,
            "{} points, error {adaptive_error:e} against {regular_error:e}",
            grid.num_points()
        );
    }
    let (capped, refinement) =
        AdaptiveGrid::refine_to_tolerance(basis, 2, analytic::genz_gaussian, 1e-4, 500).unwrap();
    assert!(
        capped.num_points() <= 500 && refinement.unresolved > 1e-4,
        "{} points, {refinement:?}",
        capped.num_points()
    );
}

#[test]
fn coarsening_removes_small_leaves_within_its_bound() {
    let regular =
        RegularGrid::sample(Basis::ModLinear, 6, analytic::genz_gaussian, |_, _| {}).unwrap();
    let mut grid = AdaptiveGrid::from_regular(&regular);
    let (removed, bound) = grid.coarsen(1e-2);
    assert_eq!(grid.num_points() + removed, regular.num_points());
    assert!(5 * removed > regular.num_points(), "removed {removed}");
    let mut worst: f64 = 0.0;
    for k in 0..5000 {
        let t = k as f64 * 0.618_033_988_749_895;
        let x = [t.fract(), (t * 1.7).fract(), (t * 2.9).fract()];
        worst = worst.max((grid.evaluate(x) - regular.evaluate(x)).abs());
    }
    assert!(worst <= bound, "changed by {worst:e}, bound {bound:e}");
    for point in grid.points() {
        assert!(parents(Basis::ModLinear, *point).all(|p| grid.position_of(&p).is_some()));
    }
}

#[test]
fn bad_point_sets_are_refused_with_the_point_named() {
    let point = |level: [u8; 3], index: [u32; 3]| GridPoint { level, index };
    let root = point([1, 1, 1], [1, 1, 1]);
    let orphan = point([3, 1, 1], [1, 1, 1]);
    let error = AdaptiveGrid::from_points(Basis::Linear, &[root, orphan], &[1.0, 2.0]).unwrap_err();
    assert!(error.to_string().contains("has no parent"), "{error}");
    let error = AdaptiveGrid::from_points(Basis::Linear, &[root, root], &[1.0, 2.0]).unwrap_err();
    assert!(error.to_string().contains("appears twice"));
    let error = AdaptiveGrid::from_points(Basis::Linear, &[root], &[f64::NAN]).unwrap_err();
    assert!(error.to_string().contains("not a finite number"));
    let boundary = point([0, 1, 1], [0, 1, 1]);
    let error = AdaptiveGrid::from_points(Basis::Linear, &[boundary], &[1.0]).unwrap_err();
    assert!(error
        .to_string()
        .contains("not a point of the linear basis"));
    let error = AdaptiveGrid::from_points(Basis::Linear, &[root], &[]).unwrap_err();
    assert!(error.to_string().contains("1 points but 0 coefficients"));
    let nan = |x: [f64; 3]| if x[0] > 0.9 { f64::NAN } else { 1.0 };
    let error = AdaptiveGrid::refine_to_tolerance(Basis::Linear, 4, nan, 1e-3, 10_000).unwrap_err();
    assert!(error.to_string().contains("not a finite number"), "{error}");
    let error = AdaptiveGrid::refine_to_tolerance(Basis::Linear, 4, nan, -1.0, 10).unwrap_err();
    assert!(error.to_string().contains("positive"));
}
