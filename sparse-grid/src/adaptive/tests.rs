use super::*;
use crate::analytic;
use crate::basis::slot_of;
use crate::volume::Volume;
use crate::MAX_LEVEL;
use std::collections::HashMap as Map;

/// Grids and cases keyed by (basis, function) names.
type ByCase<T> = Map<(String, String), T>;

/// The refinement before `AdaptiveGrid::refine` (commit 3525525), kept to
/// check that the new one builds the same grid: every round re-hierarchizes
/// a copy of the whole grid and refines every point over the tolerance.
fn refine_reference(
    basis: Basis,
    start_level: u32,
    f: impl Fn([f64; DIM]) -> f64,
    tolerance: f64,
    max_points: usize,
) -> Result<(AdaptiveGrid, Refinement), AdaptiveError> {
    if !(tolerance > 0.0 && tolerance.is_finite()) {
        return Err(AdaptiveError::Tolerance(tolerance));
    }
    let start = RegularGrid::empty(basis, start_level)?;
    let mut nodal = AdaptiveGrid::new(basis);
    for position in 0..start.num_points() {
        let point = start.point_at(position);
        nodal.push(point, f(point.coordinates()));
    }
    let (mut rounds, mut capped) = (0, false);
    loop {
        nodal.check_finite()?;
        let mut grid = nodal.clone();
        grid.hierarchize();
        let over: Vec<GridPoint> = (0..grid.num_points())
            .filter(|&p| grid.coefficients[p].abs() * grid.peak(&grid.points[p]) > tolerance)
            .map(|p| grid.points[p])
            .collect();
        let mut wanted: Vec<GridPoint> = over
            .iter()
            .flat_map(|&p| (0..DIM).flat_map(move |j| children(p, j)))
            .filter(|c| !grid.position.contains_key(c))
            .collect();
        wanted.sort_by_key(|c| (c.level, c.index));
        wanted.dedup();
        if wanted.is_empty() || capped {
            let unresolved = over
                .iter()
                .filter(|p| capped || (0..DIM).any(|j| children(**p, j).next().is_none()))
                .map(|p| grid.coefficients[grid.position[p]].abs() * grid.peak(p))
                .fold(0.0, f64::max);
            let refinement = Refinement {
                rounds,
                unresolved,
                floored: 0.0,
            };
            return Ok((grid, refinement));
        }
        for child in wanted {
            let room = max_points.saturating_sub(nodal.num_points());
            let mut missing = Vec::new();
            nodal.missing_closure(child, &mut missing);
            if missing.len() > room {
                capped = true;
                break;
            }
            for p in missing {
                nodal.push(p, f(p.coordinates()));
            }
        }
        rounds += 1;
    }
}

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

/// Points, surpluses (bit for bit) and the refinement report of
/// `AdaptiveGrid::refine` against the old whole-grid refinement.
fn assert_same_as_reference(
    name: &str,
    basis: Basis,
    start_level: u32,
    f: impl Fn([f64; 3]) -> f64 + Copy,
    tolerance: f64,
    max_points: usize,
) -> usize {
    let (old, old_refinement) = refine_reference(basis, start_level, f, tolerance, max_points)
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let options = RefineOptions {
        max_points,
        ..RefineOptions::new(basis, start_level, tolerance)
    };
    let (new, refinement) = AdaptiveGrid::refine(options, f, |_| {}).unwrap();
    assert_eq!(new.points(), old.points(), "{name}: points");
    for (k, (a, b)) in new
        .coefficients()
        .iter()
        .zip(old.coefficients())
        .enumerate()
    {
        assert_eq!(
            a.to_bits(),
            b.to_bits(),
            "{name}: point {k} {a} against {b}"
        );
    }
    assert_eq!(refinement, old_refinement, "{name}");
    assert_eq!(new.finest_level(), old.finest_level(), "{name}");
    assert_eq!(new.num_subspaces(), old.num_subspaces(), "{name}");
    new.num_points()
}

/// A small volume: a smooth blob, a plateau and a ramp, every voxel
/// different, not vanishing at the faces.
fn small_volume(dims: [usize; 3]) -> Volume {
    let mut values = Vec::new();
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let x = [i, j, k].map(|c| c as f64);
                let r2 = (x[0] - 4.0).powi(2) + (x[1] - 5.5).powi(2) + (x[2] - 2.0).powi(2);
                let plateau = if x[0] + x[1] > 9.0 { 40.0 } else { 0.0 };
                values.push(200.0 * (-r2 / 6.0).exp() + plateau + 3.0 * x[2] + 0.25 * x[0]);
            }
        }
    }
    Volume::new(dims, values)
}

/// Every basis, start levels 1 and 3, smooth, kinked and discontinuous
/// functions, a small volume, and a point limit: the new refinement makes
/// the old one's grid, in the same order, with the same surpluses to the
/// bit and the same report.
#[test]
fn refine_makes_the_grid_of_the_whole_grid_refinement_bit_for_bit() {
    let volume = small_volume([9, 11, 7]);
    let sample = |x| volume.sample(x);
    let mut total = 0;
    for basis in Basis::ALL {
        for start in [1, 3] {
            for (name, f, tolerance) in [
                (
                    "genz_continuous",
                    analytic::genz_continuous as fn([f64; 3]) -> f64,
                    1e-3,
                ),
                ("genz_discontinuous", analytic::genz_discontinuous, 1e-2),
                ("genz_gaussian", analytic::genz_gaussian, 1e-3),
            ] {
                let name = format!("{basis} level {start} {name}");
                total += assert_same_as_reference(&name, basis, start, f, tolerance, 1_000_000);
            }
            let name = format!("{basis} level {start} volume");
            total += assert_same_as_reference(&name, basis, start, sample, 0.5, 1_000_000);
        }
        // Capped mid-round: the same points up to the cap and the same
        // detail reported left.
        for cap in [200, 1000, 4321] {
            let name = format!("{basis} volume capped at {cap}");
            let points = assert_same_as_reference(&name, basis, 2, sample, 0.1, cap);
            assert!(points <= cap, "{name}: {points}");
        }
    }
    assert!(total > 100_000, "{total} points compared");
}

/// The interpolant at every voxel centre `(i + 1/2) / n` of a volume of
/// `dims` voxels, x fastest: each point adds its surplus times its basis
/// function to the voxels in its support (a box), which for a grid of
/// millions of points and a few hundred full coarse subspaces is far cheaper
/// than evaluating at each voxel.
fn at_voxel_centres(grid: &AdaptiveGrid, dims: [usize; 3]) -> Vec<f64> {
    let basis = grid.basis();
    let mut values = vec![0.0; dims.iter().product()];
    let mut weights: [Vec<f64>; 3] = Default::default();
    let mut first = [0usize; 3];
    for (point, &surplus) in grid.points().iter().zip(grid.coefficients()) {
        for j in 0..3 {
            let (l, i, n) = (point.level[j] as u32, point.index[j], dims[j]);
            let whole = l == 0 || (basis == Basis::ModLinear && l == 1);
            let (low, high) = match whole {
                true => (0.0, 1.0),
                false => {
                    let h = 1.0 / (1u64 << l) as f64;
                    ((i - 1) as f64 * h, (i + 1) as f64 * h)
                }
            };
            // Voxels with low <= (k + 1/2) / n <= high.
            let a = ((low * n as f64 - 0.5).ceil().max(0.0)) as usize;
            let b = ((high * n as f64 - 0.5).floor() as isize).min(n as isize - 1);
            first[j] = a;
            weights[j].clear();
            let slot = slot_of(point.level[j], i);
            for k in a as isize..=b {
                let x = (k as f64 + 0.5) / n as f64;
                let factor = basis.factor(slot, x);
                let mine = l == 0 || factor.packed == (i as usize - 1) / 2;
                weights[j].push(if mine { factor.value } else { 0.0 });
            }
        }
        for (c, &w2) in weights[2].iter().enumerate() {
            for (b, &w1) in weights[1].iter().enumerate() {
                let row = ((first[2] + c) * dims[1] + first[1] + b) * dims[0] + first[0];
                let w = surplus * w1 * w2;
                for (a, &w0) in weights[0].iter().enumerate() {
                    values[row + a] += w * w0;
                }
            }
        }
    }
    values
}

/// Max and RMS of the interpolant minus the voxels at the voxel centres.
fn voxel_errors(grid: &AdaptiveGrid, volume: &Volume) -> (f64, f64) {
    let values = at_voxel_centres(grid, volume.dims);
    let (mut max, mut squares) = (0.0f64, 0.0);
    for (a, b) in values.iter().zip(volume.values()) {
        max = max.max((a - b).abs());
        squares += (a - b) * (a - b);
    }
    (max, (squares / values.len() as f64).sqrt())
}

#[test]
fn the_voxel_centre_helper_is_pointwise_evaluation() {
    let volume = small_volume([9, 11, 7]);
    for basis in Basis::ALL {
        let (grid, _) =
            AdaptiveGrid::refine_to_tolerance(basis, 2, |x| volume.sample(x), 1.0, 100_000)
                .unwrap();
        let scattered = at_voxel_centres(&grid, volume.dims);
        let d = volume.dims;
        for k in 0..d[2] {
            for j in 0..d[1] {
                for i in 0..d[0] {
                    let x = [(i, 0), (j, 1), (k, 2)].map(|(c, a)| (c as f64 + 0.5) / d[a] as f64);
                    let (want, got) = (grid.evaluate(x), scattered[i + d[0] * (j + d[1] * k)]);
                    assert!(
                        (got - want).abs() < 1e-10,
                        "{basis} {x:?}: {got} against {want}"
                    );
                }
            }
        }
    }
}

#[test]
fn voxel_levels_are_the_coarsest_with_a_point_per_voxel() {
    assert_eq!(voxel_levels([1, 2, 3]), [1, 1, 2]);
    assert_eq!(voxel_levels([4, 5, 8]), [2, 3, 3]);
    assert_eq!(voxel_levels([9, 16, 17]), [4, 4, 5]);
    assert_eq!(voxel_levels([197, 233, 189]), [8, 8, 8]);
    assert_eq!(voxel_levels([256, 257, 1 << 31]), [8, 9, 20]);
    for n in 1..2000usize {
        let l = voxel_levels([n; 3])[0];
        // The spacing 2^-l is at most a voxel, and more than half of one
        // (level 1 at the least).
        assert!(
            1usize << l >= n && (l == 1 || 1usize << (l - 1) < n),
            "{n}: {l}"
        );
    }
}

/// A volume refined with the voxel floor never refines a dimension past
/// it, while without it the same volume goes deeper; what the floor leaves
/// over the tolerance is reported.
#[test]
fn refinement_respects_the_voxel_floor() {
    let volume = small_volume([20, 40, 9]);
    let finest = voxel_levels(volume.dims);
    assert_eq!(finest, [5, 6, 4]);
    for basis in Basis::ALL {
        let options = RefineOptions {
            finest,
            ..RefineOptions::new(basis, 2, 0.05)
        };
        let (floored, refinement) =
            AdaptiveGrid::refine(options, |x| volume.sample(x), |_| {}).unwrap();
        let (free, free_refinement) = AdaptiveGrid::refine(
            RefineOptions {
                finest: [MAX_LEVEL; 3],
                ..options
            },
            |x| volume.sample(x),
            |_| {},
        )
        .unwrap();
        for (j, &floor) in finest.iter().enumerate() {
            let deepest =
                |g: &AdaptiveGrid| g.points().iter().map(|p| p.level[j] as u32).max().unwrap();
            assert_eq!(deepest(&floored), floor, "{basis} dimension {j}");
            assert!(deepest(&free) > floor, "{basis} dimension {j}");
        }
        assert!(
            refinement.floored > 0.05 && free_refinement.floored == 0.0,
            "{basis} {refinement:?}"
        );
        assert!(
            2 * floored.num_points() < free.num_points(),
            "{basis}: {} against {} points",
            floored.num_points(),
            free.num_points()
        );
        // The floored grid is a subset of the free one, and both
        // interpolate the voxels to about the tolerance's order.
        for p in floored.points() {
            assert!(free.position_of(p).is_some());
        }
        if basis == Basis::LinearBoundary {
            let (max, rms) = voxel_errors(&floored, &volume);
            let (free_max, _) = voxel_errors(&free, &volume);
            // The plateau's jump of 40 between neighbouring voxels is what
            // the floored grid misses most.
            assert!(
                max < 40.0 && rms < 2.0 && free_max < 1.0,
                "{max} {rms} {free_max}"
            );
        }
    }
}

/// A step along x between two voxels of a 50^3 volume: only points near
/// the step are refined, along x only (its children along y and z have no
/// surplus), down to the voxel floor (level 6: 64 >= 50), where the ramp
/// between the two voxel centres (not dyadic) still leaves detail; without
/// the floor, refinement chases the ramp's kinks down to level 12.
#[test]
fn a_sharp_step_is_refined_only_near_the_step() {
    let n = 50;
    let values = (0..n * n * n)
        .map(|v| if v % n < 15 { 0.0 } else { 100.0 })
        .collect();
    let volume = Volume::new([n; 3], values);
    // Between the centres of voxels 14 and 15.
    let step = 15.0 / n as f64;
    let options = RefineOptions {
        finest: voxel_levels(volume.dims),
        ..RefineOptions::new(Basis::LinearBoundary, 3, 0.5)
    };
    let near = |p: &GridPoint, grid: &AdaptiveGrid| {
        let (l, x) = (p.level[0] as i32, p.coordinates()[0]);
        // Refined only from parents whose support meets the ramp between
        // the voxel centres either side of the step.
        assert!(
            l <= 3 || (x - step).abs() <= 2f64.powi(2 - l) + 1.0 / n as f64,
            "{p:?}"
        );
        assert!(p.level[1] <= 4 && p.level[2] <= 4, "{p:?}");
        assert!(grid.num_points() < 3000, "{}", grid.num_points());
    };
    let (grid, refinement) = AdaptiveGrid::refine(options, |x| volume.sample(x), |_| {}).unwrap();
    let start = RegularGrid::empty(Basis::LinearBoundary, 3)
        .unwrap()
        .num_points();
    assert!(grid.num_points() > start);
    for p in grid.points() {
        near(p, &grid);
        assert!(p.level[0] <= 6, "{p:?}");
    }
    assert!(grid.points().iter().any(|p| p.level[0] == 6));
    assert!(refinement.floored > 0.5, "{refinement:?}");
    // Away from the step the grid is the volume.
    for x in [0.05, 0.2, 0.35, 0.6, 0.95] {
        let want = volume.sample([x, 0.4, 0.7]);
        let got = grid.evaluate([x, 0.4, 0.7]);
        assert!(
            (got - want).abs() < 1e-9,
            "at x = {x}: {got} against {want}"
        );
    }
    let free = RefineOptions {
        finest: [MAX_LEVEL; 3],
        ..options
    };
    let (deep, refinement) = AdaptiveGrid::refine(free, |x| volume.sample(x), |_| {}).unwrap();
    for p in deep.points() {
        near(p, &deep);
    }
    assert_eq!(deep.finest_level(), 12, "the kinks' detail below 0.5");
    assert!(deep.num_points() > grid.num_points());
    assert_eq!((refinement.unresolved, refinement.floored), (0.0, 0.0));
}

/// A constant volume is the start grid (nothing over the tolerance); a
/// 2x2x2 volume floors at level 1 and refines nothing; one huge voxel
/// refines around it with finite surpluses; one that overflows the
/// hierarchization is refused, naming the point.
#[test]
fn degenerate_volumes() {
    let constant = Volume::new([5, 5, 5], vec![7.0; 125]);
    for (basis, start) in [(Basis::LinearBoundary, 3), (Basis::ModLinear, 3)] {
        let options = RefineOptions {
            finest: voxel_levels(constant.dims),
            ..RefineOptions::new(basis, start, 1e-6)
        };
        let (grid, refinement) =
            AdaptiveGrid::refine(options, |x| constant.sample(x), |_| {}).unwrap();
        assert_eq!(
            grid.num_points(),
            RegularGrid::empty(basis, start).unwrap().num_points()
        );
        assert_eq!(
            (refinement.rounds, refinement.unresolved, refinement.floored),
            (0, 0.0, 0.0)
        );
        assert!((grid.evaluate([0.3, 0.9, 0.01]) - 7.0).abs() < 1e-12);
    }
    // The linear basis is zero on the faces: a constant refines towards
    // them, down to the floor (level 3 for 5 voxels).
    let options = RefineOptions {
        finest: voxel_levels(constant.dims),
        ..RefineOptions::new(Basis::Linear, 2, 1e-3)
    };
    let (grid, refinement) = AdaptiveGrid::refine(options, |x| constant.sample(x), |_| {}).unwrap();
    assert_eq!(grid.finest_level(), 3);
    assert!(refinement.floored > 1.0, "{refinement:?}");

    let tiny = Volume::new([2, 2, 2], (0..8).map(|v| v as f64).collect());
    assert_eq!(voxel_levels(tiny.dims), [1, 1, 1]);
    let options = RefineOptions {
        finest: voxel_levels(tiny.dims),
        ..RefineOptions::new(Basis::LinearBoundary, 1, 1e-3)
    };
    let (grid, _) = AdaptiveGrid::refine(options, |x| tiny.sample(x), |_| {}).unwrap();
    assert_eq!(grid.finest_level(), 1);
    assert_eq!(grid.num_points(), 27, "all of levels 0 and 1");

    let mut values = vec![0.0; 9 * 9 * 9];
    values[4 + 9 * (4 + 9 * 4)] = 1e300;
    let huge = Volume::new([9, 9, 9], values);
    let options = RefineOptions {
        finest: voxel_levels(huge.dims),
        ..RefineOptions::new(Basis::LinearBoundary, 2, 1.0)
    };
    let (grid, _) = AdaptiveGrid::refine(options, |x| huge.sample(x), |_| {}).unwrap();
    assert!(grid.coefficients().iter().all(|c| c.is_finite()));
    assert_eq!(grid.finest_level(), 4);
    for p in grid.points() {
        let x = p.coordinates();
        let (want, got) = (huge.sample(x), grid.evaluate(x));
        assert!((got - want).abs() <= 1e-12 * 1e300, "{p:?}");
    }

    let mut values = vec![0.0; 27];
    values[13] = f64::MAX;
    let overflowing = Volume::new([3, 3, 3], values);
    let options = RefineOptions::new(Basis::LinearBoundary, 2, 1.0);
    let error = AdaptiveGrid::refine(options, |x| overflowing.sample(x), |_| {}).unwrap_err();
    assert!(error.to_string().contains("not a finite number"), "{error}");
}

/// What the voxel floor saves and costs on a volume given as
/// `SPARSECAST_VOXEL_FLOOR=path.nrrd[,tolerance]` (linearBoundary, start
/// level 3, as `sgrid build --adaptive` does): points, build seconds, and
/// max and RMS error against the voxels at every voxel centre, with and
/// without the floor. Run with `--ignored --nocapture`.
#[test]
#[ignore = "needs a volume: SPARSECAST_VOXEL_FLOOR=path.nrrd[,tolerance]"]
fn voxel_floor_report() {
    let Ok(given) = std::env::var("SPARSECAST_VOXEL_FLOOR") else {
        return;
    };
    let (path, tolerance) = match given.split_once(',') {
        Some((path, t)) => (path.to_string(), t.parse().unwrap()),
        None => (given, 20.0),
    };
    let volume = Volume::read_nrrd(std::path::Path::new(&path)).unwrap();
    for finest in [voxel_levels(volume.dims), [MAX_LEVEL; 3]] {
        let options = RefineOptions {
            finest,
            ..RefineOptions::new(Basis::LinearBoundary, 3, tolerance)
        };
        let started = std::time::Instant::now();
        let (grid, refinement) =
            AdaptiveGrid::refine(options, |x| volume.sample(x), |_| {}).unwrap();
        let seconds = started.elapsed().as_secs_f64();
        let started = std::time::Instant::now();
        let (max, rms) = voxel_errors(&grid, &volume);
        println!(
            "{path} tolerance {tolerance}, finest levels {finest:?}: {} points, finest level {}, \
             {} subspaces, refined in {seconds:.2} s; against the {} voxels: max error {max:.4e}, \
             RMS {rms:.4e} ({:.1} s); {refinement:?}",
            grid.num_points(),
            grid.finest_level(),
            grid.num_subspaces(),
            volume.voxels(),
            started.elapsed().as_secs_f64(),
        );
    }
}
