//! Agreement with SG++ 3.3.1 itself in d = 4, 6 and 10, every basis,
//! regular and adaptive: grids SG++ made, imported with
//! `sgpp::import_nd`, evaluated at SG++'s points (hard and random), reduced
//! to 3D slices and evaluated at the completed points, and integrated
//! (whole and through the all-but-three marginal) against SG++'s
//! `OperationQuadrature`. The fixtures are `tests/fixtures/nd`, made by
//! `scripts/sgpp-nd-fixtures.py`. Tolerance: 1e-12 of the grid's value range
//! (the spread of its values at its own points).
//!
//! 10D linearBoundary is the exception in how its grids get here: its
//! smallest regular grid (level 1) has 3^10 = 59049 points, and its adaptive
//! grids (SG++'s refinement from that grid, two rounds of two points) have
//! 67753 and 761076, too many to store as SG++ text. The test builds them
//! from the same function (`sampled-...` rows): the regular grid as
//! `NdGrid::regular`, the adaptive ones from the level-1 points plus the
//! points SG++'s refinement added (`.added`: those that are no other point's
//! parent; the others are their ancestors), checked to be as many as SG++'s.
//! SG++'s stored values at the test points, slices and quadrature still
//! check our points, hierarchization, evaluation and reductions.

use sparse_grid::nd::{functions, parents_in, Axis, NdGrid, NdPoint, Reduction};
use sparse_grid::sgpp::{export_nd, import_nd, SgppError};
use sparse_grid::Basis;
use std::collections::{HashMap, HashSet};

const DIMS: [usize; 3] = [4, 6, 10];
const TOLERANCE: f64 = 1e-12;

fn fixture(name: &str) -> String {
    let path = format!("{}/tests/fixtures/nd/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The grid a fixture row names for `function`: SG++'s grid text and
/// coefficients, or (a grid too large to store) sampled from the same
/// function here: `sampled-BASIS-lLEVEL`, the regular grid, and
/// `sampled-BASIS-adaptive-lLEVEL`, SG++'s refinement of it
/// ([`refined_by_sgpp`]).
fn load(name: &str, function: &str, dim: usize) -> NdGrid {
    if let Some(rest) = name.strip_prefix("sampled-") {
        let (kind, level) = rest.rsplit_once("-l").unwrap();
        let level = level.parse().unwrap();
        let (f, _) = functions::by_name(function).unwrap();
        let grid = match kind.strip_suffix("-adaptive") {
            None => NdGrid::regular(dim, Basis::from_sgpp_name(kind).unwrap(), level).unwrap(),
            Some(basis) => refined_by_sgpp(dim, basis, level, function),
        };
        return grid.sample(f).unwrap();
    }
    let alpha = match name.ends_with("-regular") {
        true => format!("{name}-{function}.alpha"),
        false => format!("{name}.alpha"),
    };
    let grid = import_nd(&fixture(&format!("{name}.grid")), &fixture(&alpha))
        .unwrap_or_else(|e| panic!("{name} {function}: {e}"));
    assert_eq!(grid.dim(), dim, "{name}");
    // SG++'s regular(n) is recognised (and reduces to the regular layout).
    let regular = name.ends_with("-regular");
    assert_eq!(grid.regular_level().is_some(), regular, "{name}");
    grid
}

/// The points of SG++'s refinement of the regular level-`level` grid of
/// `basis` for `function` (`dD-BASIS-adaptive-FUNCTION.added`), zero
/// coefficients: the regular grid's points, the stored points (those SG++
/// added that are no other point's parent) and their ancestors, as many as
/// SG++'s grid has (the file's header, from SG++'s `getSize`).
fn refined_by_sgpp(dim: usize, basis: &str, level: u32, function: &str) -> NdGrid {
    let path = format!("d{dim}-{basis}-adaptive-{function}.added");
    let text = fixture(&path);
    let basis = Basis::from_sgpp_name(basis).unwrap();
    let count: usize = (text.lines().nth(1).and_then(|l| l.strip_prefix("# ")))
        .and_then(|l| l.split_once(" points;"))
        .map(|(n, _)| n.parse().unwrap())
        .unwrap_or_else(|| panic!("{path}: no point count"));
    let mut points = NdGrid::regular(dim, basis, level)
        .unwrap()
        .points()
        .to_vec();
    let mut seen: HashSet<NdPoint> = points.iter().copied().collect();
    let mut todo: Vec<NdPoint> = (text.lines().filter(|l| !l.starts_with('#')))
        .map(|line| {
            let numbers: Vec<u32> = line.split(' ').map(|t| t.parse().unwrap()).collect();
            assert_eq!(numbers.len(), 2 * dim, "{path}: {line}");
            let mut p = NdPoint::default();
            for j in 0..dim {
                (p.level[j], p.index[j]) = (numbers[2 * j] as u8, numbers[2 * j + 1]);
            }
            p
        })
        .collect();
    todo.reverse();
    while let Some(p) = todo.pop() {
        if seen.insert(p) {
            points.push(p);
            for j in 0..dim {
                todo.extend(parents_in(basis, &p, j));
            }
        }
    }
    assert_eq!(points.len(), count, "{path}: SG++'s point count");
    let zeros = vec![0.0; points.len()];
    let grid = NdGrid::from_points(dim, basis, points, zeros).unwrap();
    assert_eq!(grid.regular_level(), None, "{path}");
    grid
}

/// The spread of the grid's values at its points (at least the smallest
/// positive f64): the scale the tolerance is relative to.
fn value_range(grid: &NdGrid) -> f64 {
    let mut nodal = grid.clone();
    nodal.dehierarchize();
    let values = nodal.coefficients();
    let high = values.iter().cloned().fold(f64::MIN, f64::max);
    let low = values.iter().cloned().fold(f64::MAX, f64::min);
    (high - low).max(f64::MIN_POSITIVE)
}

/// A CSV's rows past its comment line: the grid, the function, the other
/// fields as numbers.
fn rows(csv: &str) -> impl Iterator<Item = (&str, &str, Vec<f64>)> {
    csv.lines().filter(|l| !l.starts_with('#')).map(|line| {
        let mut fields = line.split(',');
        let (grid, function) = (fields.next().unwrap(), fields.next().unwrap());
        let numbers = fields.map(|t| t.parse().unwrap()).collect();
        (grid, function, numbers)
    })
}

/// Grids loaded once per (name, function), with their value range.
#[derive(Default)]
struct Grids(HashMap<(String, String), (NdGrid, f64)>);

impl Grids {
    fn get(&mut self, name: &str, function: &str, dim: usize) -> &(NdGrid, f64) {
        let key = (name.to_string(), function.to_string());
        self.0.entry(key).or_insert_with(|| {
            let grid = load(name, function, dim);
            let range = value_range(&grid);
            (grid, range)
        })
    }
}

/// The worst error relative to the range, with where it was.
#[derive(Default, Debug)]
struct Worst(f64, String);

impl Worst {
    fn check(&mut self, ours: f64, sgpp: f64, range: f64, at: impl Fn() -> String) {
        let error = (ours - sgpp).abs() / range;
        assert!(
            error <= TOLERANCE,
            "{}: ours {ours}, SG++ {sgpp} (error {error:e} of the range)",
            at()
        );
        if error >= self.0 {
            *self = Worst(error, at());
        }
    }
}

/// Every basis, regular and adaptive, both functions: the grids a CSV
/// covers, as (basis, kind) pairs.
fn covered<'a>(names: impl Iterator<Item = &'a str>) -> Vec<(String, &'static str)> {
    let mut kinds: Vec<_> = names
        .map(|name| {
            let basis = Basis::ALL
                .into_iter()
                .filter(|b| name.contains(&format!("-{}-", b.sgpp_name())))
                .max_by_key(|b| b.sgpp_name().len())
                .unwrap();
            let kind = match name.contains("-adaptive-") {
                true => "adaptive",
                false => "regular",
            };
            (basis.sgpp_name().to_string(), kind)
        })
        .collect();
    kinds.sort();
    kinds.dedup();
    kinds
}

#[test]
fn grids_made_by_sgpp_evaluate_as_sgpp_evaluates_them_in_4_6_and_10_dimensions() {
    for dim in DIMS {
        let csv = fixture(&format!("d{dim}-evals.csv"));
        let (mut grids, mut worst, mut checked) = (Grids::default(), Worst::default(), 0);
        for (name, function, numbers) in rows(&csv) {
            let (grid, range) = grids.get(name, function, dim);
            let (x, sgpp) = (&numbers[..dim], numbers[dim]);
            let ours = grid.evaluate(x).unwrap();
            worst.check(ours, sgpp, *range, || format!("{name} {function} at {x:?}"));
            checked += 1;
        }
        // Both functions of every basis, regular and adaptive, in every
        // dimension (10D linearBoundary's built here from SG++'s points).
        let kinds = covered(grids.0.keys().map(|(n, _)| n.as_str()));
        assert_eq!(kinds.len(), 6, "{kinds:?}");
        assert_eq!(checked, grids.0.len() * 28);
        eprintln!(
            "d = {dim}: {checked} values of {} grids, worst {:.2e} of the range ({})",
            grids.0.len(),
            worst.0,
            worst.1
        );
    }
}

/// The reduction of a fixture slice: volume axes (d-1, 1, 0), every other
/// axis fixed at the completed point's coordinate.
fn slice_of(x: &[f64]) -> Reduction {
    let dim = x.len();
    let axes = (0..dim)
        .map(|k| match k {
            0 => Axis::Z,
            1 => Axis::Y,
            _ if k == dim - 1 => Axis::X,
            _ => Axis::Slice(x[k]),
        })
        .collect();
    Reduction::new(axes).unwrap()
}

#[test]
fn slices_of_sgpp_grids_are_sgpp_at_the_completed_points() {
    for dim in DIMS {
        let csv = fixture(&format!("d{dim}-slices.csv"));
        let mut grids = Grids::default();
        let mut reduced = HashMap::new();
        let (mut worst, mut checked) = (Worst::default(), 0);
        for (name, function, numbers) in rows(&csv) {
            let (slice, x, sgpp) = (numbers[0], &numbers[1..=dim], numbers[dim + 1]);
            let (grid, range) = grids.get(name, function, dim);
            let key = (name, function, slice as u32);
            let volume = reduced
                .entry(key)
                .or_insert_with(|| grid.reduce(&slice_of(x)).unwrap());
            let ours = volume.evaluate([x[dim - 1], x[1], x[0]]);
            worst.check(ours, sgpp, *range, || {
                format!("{name} {function} slice {slice} at {x:?}")
            });
            checked += 1;
        }
        assert_eq!(checked, grids.0.len() * 3 * 10);
        eprintln!(
            "d = {dim}: {checked} slice values, {} slices, worst {:.2e} of the range ({})",
            reduced.len(),
            worst.0,
            worst.1
        );
    }
}

#[test]
fn integrals_and_the_all_but_three_marginal_keep_sgpp_quadrature() {
    for dim in DIMS {
        let csv = fixture(&format!("d{dim}-quadrature.csv"));
        let (mut grids, mut worst) = (Grids::default(), Worst::default());
        for (name, function, numbers) in rows(&csv) {
            let (points, sgpp) = (numbers[0] as usize, numbers[1]);
            let (grid, range) = grids.get(name, function, dim);
            assert_eq!(grid.num_points(), points, "{name}");
            let at = || format!("{name} {function}");
            worst.check(grid.integral(), sgpp, *range, at);
            let axes = (0..dim)
                .map(|k| match k {
                    0 => Axis::Z,
                    1 => Axis::Y,
                    _ if k == dim - 1 => Axis::X,
                    _ => Axis::Marginal,
                })
                .collect();
            let marginal = grid.reduce(&Reduction::new(axes).unwrap()).unwrap();
            // The 3D grid as a grid of NdGrid, for its integral.
            let (points, surpluses): (Vec<NdPoint>, Vec<f64>) = (marginal.points().into_iter())
                .map(|(p, c)| {
                    let mut q = NdPoint::default();
                    q.level[..3].copy_from_slice(&p.level);
                    q.index[..3].copy_from_slice(&p.index);
                    (q, c)
                })
                .unzip();
            let three = NdGrid::from_points(3, grid.basis(), points, surpluses).unwrap();
            worst.check(three.integral(), sgpp, *range, || {
                format!("{} marginal", at())
            });
        }
        eprintln!(
            "d = {dim}: {} quadratures, worst {:.2e} of the range ({})",
            grids.0.len(),
            worst.0,
            worst.1
        );
    }
}

/// Every stored fixture grid with each of its functions.
fn stored_grids(dim: usize) -> impl Iterator<Item = NdGrid> {
    let csv = fixture(&format!("d{dim}-quadrature.csv"));
    let names: Vec<(String, String)> = rows(&csv)
        .filter(|(name, _, _)| !name.starts_with("sampled-"))
        .map(|(n, f, _)| (n.to_string(), f.to_string()))
        .collect();
    names.into_iter().map(move |(n, f)| load(&n, &f, dim))
}

#[test]
fn export_then_import_is_bit_exact_in_every_dimension() {
    let bits = |g: &NdGrid| -> Vec<u64> { g.coefficients().iter().map(|c| c.to_bits()).collect() };
    for dim in DIMS {
        for grid in stored_grids(dim) {
            let (text, vector) = export_nd(&grid);
            assert!(text.starts_with(&format!(
                "{}\n9 {dim} {}\n0\n",
                grid.basis().sgpp_name(),
                grid.num_points()
            )));
            let again = import_nd(&text, &vector).unwrap();
            assert_eq!(again.points(), grid.points());
            assert_eq!(bits(&again), bits(&grid));
            assert_eq!(again.regular_level(), grid.regular_level());
        }
    }
    // A grid sampled here, exported and read back.
    let f = functions::genz_discontinuous;
    let grid = NdGrid::regular(7, Basis::LinearBoundary, 2).unwrap();
    let grid = grid.sample(f).unwrap();
    let (text, vector) = export_nd(&grid);
    assert_eq!(bits(&import_nd(&text, &vector).unwrap()), bits(&grid));
}

/// With `SGPP_ND_EXPORT` set to a directory: writes there our export of
/// two fixture grids per dimension and the points to evaluate them at, for
/// `scripts/sgpp-nd-fixtures.py EXPORTED.grid EXPORTED.alpha POINTS.csv`
/// (SG++ unserializes them and prints its values), with our values beside.
#[test]
#[ignore = "writes files for SG++ to read: SGPP_ND_EXPORT=DIR"]
fn export_for_sgpp() {
    // A tool, not a check (the checks are the tests above): without its
    // directory (as in `--include-ignored` runs) there is nothing to write.
    let Ok(dir) = std::env::var("SGPP_ND_EXPORT") else {
        eprintln!("export_for_sgpp: set SGPP_ND_EXPORT=DIR to write the files");
        return;
    };
    for dim in DIMS {
        for (k, grid) in stored_grids(dim).enumerate() {
            let stem = format!("{dir}/d{dim}-{k}");
            let (text, vector) = export_nd(&grid);
            std::fs::write(format!("{stem}.grid"), text).unwrap();
            std::fs::write(format!("{stem}.alpha"), vector).unwrap();
            let (mut points, mut ours) = (String::new(), String::new());
            for n in 0..20 {
                let x: Vec<f64> = (0..dim)
                    .map(|j| ((n * 7 + j * 13) % 23) as f64 / 22.0)
                    .collect();
                let line: Vec<String> = x.iter().map(|v| format!("{v:?}")).collect();
                points.push_str(&format!("{}\n", line.join(",")));
                ours.push_str(&format!("{:?}\n", grid.evaluate(&x).unwrap()));
            }
            std::fs::write(format!("{stem}.csv"), points).unwrap();
            std::fs::write(format!("{stem}.ours"), ours).unwrap();
        }
    }
}

#[test]
fn what_cannot_be_imported_in_d_dimensions_is_named() {
    let grid = fixture("d4-linear-regular.grid");
    let alpha = fixture("d4-linear-regular-genz_gaussian.alpha");
    let error = |g: &str, a: &str| import_nd(g, a).unwrap_err();
    let header = |dim: &str| grid.replacen("9 4 769", &format!("9 {dim} 769"), 1);
    for dim in ["0", "1", "11", "4294967296", "18446744073709551615"] {
        let e = error(&header(dim), &alpha);
        assert!(matches!(e, SgppError::NdDimension(_)), "{dim}: {e}");
        assert!(e.to_string().contains("2 to 10 dimensions"), "{e}");
    }
    assert!(matches!(
        error(&header("99999999999999999999"), &alpha),
        SgppError::Number { .. }
    ));
    // A grid said to be 5-dimensional has 4 bounding-box entries, and a
    // 5-dimensional box points of 4 coordinates (its 769 points fit the
    // text only as 4-dimensional ones: fewer are announced here).
    let five = grid.replacen("9 4 769", "9 5 700", 1);
    assert!(matches!(error(&five, &alpha), SgppError::BoundingBox(4, _)));
    let boxed = five.replacen(" 0 0 \n", " 0 0 0.0 1.0 0 0\n", 1);
    assert!(matches!(
        error(&boxed, &alpha),
        SgppError::Point { point: 0, .. }
    ));
    // Lying point counts: more than the text holds, or fewer than it has.
    let lie = |count: &str| grid.replacen("9 4 769", &format!("9 4 {count}"), 1);
    for count in ["770", "100000", "18446744073709551615"] {
        assert!(matches!(
            error(&lie(count), &alpha),
            SgppError::Truncated(_)
        ));
    }
    assert!(matches!(
        error(&lie("768"), &alpha),
        SgppError::CountMismatch {
            grid: 768,
            coefficients: 769
        }
    ));
    assert!(matches!(
        error(&grid[..grid.len() * 2 / 3], &alpha),
        SgppError::Truncated(_)
    ));
    for bad in ["nan", "inf", "-inf", "1e999"] {
        let alpha = alpha.replacen("e", &format!("e0, {bad}, 1"), 1);
        let e = error(&grid, &alpha);
        assert!(matches!(e, SgppError::Coefficient { .. }), "{bad}: {e}");
    }
    assert!(matches!(error(&alpha, &grid), SgppError::SwappedFiles));
    // Drop a coarse point: its children are orphans, named by the grid.
    let orphan = grid.replacen("\n4\n1 1 1 1 1 1 1 1 \n", "\n4\n4 1 4 1 4 1 4 1 \n", 1);
    assert_ne!(orphan, grid);
    assert!(matches!(error(&orphan, &alpha), SgppError::Nd(_)));
    // A 3D grid is a d-dimensional grid too; the 3D import names 4D.
    let three = include_str!("fixtures/linear-l4.grid");
    let three_alpha = include_str!("fixtures/linear-l4.alpha");
    assert_eq!(import_nd(three, three_alpha).unwrap().dim(), 3);
    let e = sparse_grid::sgpp::import(&grid, &alpha).unwrap_err();
    assert_eq!(e, SgppError::Dimension(4));
}

/// sparsecast's side of `scripts/bench_sgpp_nd.py`: with `SGPP_ND_BENCH`
/// set to a stem, imports STEM.grid/.alpha (SG++'s grid), evaluates at the
/// points of STEM.csv with `evaluate_batch` on one thread, best of 5, and
/// prints `sparsecast POINTS_PER_SECOND SUM`.
#[test]
#[ignore = "a benchmark run by scripts/bench_sgpp_nd.py: SGPP_ND_BENCH=STEM"]
fn bench_evaluate_batch() {
    // A benchmark, not a check: without its files there is nothing to time.
    let Ok(stem) = std::env::var("SGPP_ND_BENCH") else {
        eprintln!("bench_evaluate_batch: run by scripts/bench_sgpp_nd.py (SGPP_ND_BENCH=STEM)");
        return;
    };
    let read = |ext: &str| std::fs::read_to_string(format!("{stem}.{ext}")).unwrap();
    let grid = import_nd(&read("grid"), &read("alpha")).unwrap();
    let points: Vec<f64> = (read("csv").split([',', '\n']))
        .filter(|t| !t.is_empty())
        .map(|t| t.parse().unwrap())
        .collect();
    let count = points.len() / grid.dim();
    let (mut best, mut sum) = (f64::INFINITY, 0.0);
    for _ in 0..5 {
        let started = std::time::Instant::now();
        let values = grid.evaluate_batch(&points, 1).unwrap();
        best = best.min(started.elapsed().as_secs_f64());
        sum = values.iter().sum();
    }
    println!("sparsecast {:e} {sum:e}", count as f64 / best);
}
