//! Nodal bricks ([`super::super::nodal`]) against the global walk, with
//! every brick nodal that fits, none, and some; and with a tolerance,
//! against the full interpolant.

use super::*;

/// A ray, and where it is walked if not from its entry into the cube.
type CellRay = ([f64; 3], [f64; 3], Option<[f64; 2]>);

/// Rays that cells make hard: in cell faces and along cell edges of the
/// finest levels (`k / 512`, `k / 4096`), through every node of a diagonal,
/// grazing the cube, and rays that start inside the cube (`enter = 0`).
fn cell_rays() -> Vec<CellRay> {
    let mut rays: Vec<_> = brick_rays()
        .into_iter()
        .map(|(o, d)| (o, d, None))
        .collect();
    let face = 0.5 + 3.0 / 512.0;
    let fine = 0.25 + 5.0 / 4096.0;
    for (o, d) in [
        ([-0.5, 0.3, face], [1.0, 0.3, 0.0]),
        ([fine, -0.5, 0.7], [0.0, 1.0, -0.2]),
        ([fine, face, -1.0], [0.0, 0.0, 1.0]),
        ([face, -1.0, fine], [0.0, 1.0, 0.0]),
        ([1.0 / 512.0, 1.0 / 512.0, 1.0 / 512.0], [1.0, 1.0, 1.0]),
        ([face, fine, 0.0], [-1.0, -1.0, 1.0]),
        ([1.0, face, -0.5], [0.0, 0.0, 1.0]),
        ([fine, 1.0, 0.0], [1.0, 0.0, 0.0]),
    ] {
        rays.push((o, d, None));
    }
    // From inside: at a node, on a cell face, anywhere.
    for (o, d) in [
        ([0.5, 0.5, 0.5], [0.3, -0.7, 0.2]),
        ([face, 0.31, 0.62], [0.0, 1.0, -0.4]),
        ([0.123, 0.456, 0.789], [-0.5, 0.25, -1.0]),
        ([fine, fine, fine], [-1.0, 0.0, 0.0]),
    ] {
        let (_, leave) = clip(o, d).expect("inside");
        rays.push((o, d, Some([0.0, leave])));
    }
    rays
}

fn compare_ray(
    walks: &Walks,
    (o, d, interval): ([f64; 3], [f64; 3], Option<[f64; 2]>),
    range: f64,
) {
    match interval {
        Some(interval) => compare_between(walks, o, d, interval, range),
        None => compare(walks, o, d, range),
    };
}

/// Which bricks are nodal: every one whose block fits `budget` (`true`),
/// or the cost model's within it.
fn walks_with(grid: Grid, budget: usize, everywhere: bool) -> Walks {
    let mut walks = Walks::new(grid);
    walks.local.set_nodal_budget(budget);
    walks.local.set_nodal_everywhere(everywhere);
    walks.local.ensure_nodal(&walks.grid);
    walks
}

fn nodal_count(walks: &Walks) -> usize {
    walks.local.nodal_report().map_or(0, |(n, _, _)| n)
}

/// The exactness figure for nodal bricks: with every brick nodal
/// that fits 256 MiB, the walk is the global one to 1e-12 of the value
/// range, on 10^5 random rays per basis (linear, linearBoundary,
/// modlinear; regular and adaptive grids), and on every hard ray.
#[test]
fn nodal_bricks_walk_what_the_global_walk_walks() {
    const RAYS_PER_BASIS: usize = 100_000;
    let cases = cases();
    for (name, grid, range) in cases {
        let basis = grid.basis();
        let in_basis = cases_in(basis);
        let walks = walks_with(grid, 256 << 20, true);
        let (nodal, bytes, seconds) = walks.local.nodal_report().expect("built");
        assert!(
            nodal * 10 >= walks.local.bricks() * 9,
            "{name}: only {nodal} of {} bricks nodal",
            walks.local.bricks()
        );
        let mut random = Random(2025);
        let mut work = [0u64; 2];
        for _ in 0..RAYS_PER_BASIS / in_basis {
            let (o, d) = random_ray(&mut random);
            let w = compare(&walks, o, d, range);
            work = [work[0] + w[0], work[1] + w[1]];
        }
        for ray in cell_rays() {
            compare_ray(&walks, ray, range);
        }
        eprintln!(
            "{name}: {nodal} of {} bricks nodal, {:.1} B/point, built in {seconds:.2} s; work nodal/global {:.3}",
            walks.local.bricks(),
            bytes as f64 / walks.grid.num_points() as f64,
            work[0] as f64 / work[1] as f64
        );
    }
}

/// How many of [`cases`] have `basis`.
fn cases_in(basis: Basis) -> usize {
    match basis {
        Basis::Linear => 4,
        _ => 2,
    }
}

/// With no budget nothing is nodal, with a budget for some bricks some
/// are, and every choice walks what the global walk walks (1e-12 of the
/// range, 2000 random rays and the hard ones per case and budget).
#[test]
fn every_nodal_budget_walks_the_same_field() {
    for (name, grid, range) in cases() {
        let all = walks_with(grid.clone(), 256 << 20, true);
        let (everything, bytes, _) = all.local.nodal_report().expect("built");
        let none = walks_with(grid.clone(), 0, false);
        assert_eq!(nodal_count(&none), 0, "{name}");
        let some = walks_with(grid.clone(), bytes / 3, true);
        let part = nodal_count(&some);
        assert!(
            0 < part && part < everything,
            "{name}: {part} of {everything}"
        );
        let model = walks_with(grid, DEFAULT_NODAL_BUDGET, false);
        eprintln!(
            "{name}: nodal bricks: {everything} fit 256 MiB, {part} a third of it, the cost model takes {}",
            nodal_count(&model)
        );
        for walks in [&none, &some, &model] {
            let mut random = Random(77);
            for _ in 0..2000 {
                let (o, d) = random_ray(&mut random);
                compare(walks, o, d, range);
            }
            for ray in cell_rays() {
                compare_ray(walks, ray, range);
            }
        }
    }
}

/// With a display tolerance, nodal bricks walk exactly what the kept
/// subspaces give: the walk stays within the left-out local bounds of the
/// brick against the full interpolant (so within
/// [`LocalTables::error_bound`]), at every segment's middle on random
/// rays (1e-12 more for rounding, and what rounding of a position can
/// do next to the jump).
#[test]
fn at_a_tolerance_nodal_bricks_keep_the_bound() {
    let blobs = Grid::from(RegularGrid::from_function(8, analytic::blobs).unwrap());
    let jump = Grid::from(jump_grid());
    for (name, grid) in [("blobs 8", &blobs), ("jump", &jump)] {
        let mut local = grid.local_tables();
        local.set_nodal_everywhere(true);
        for tolerance in [1e-3, 1e-2, 1e-1] {
            local.select(tolerance);
            let bound = local.error_bound();
            assert!(bound <= tolerance);
            let mut random = Random(11);
            let mut largest = 0.0f64;
            for _ in 0..2000 {
                let (o, d) = random_ray(&mut random);
                let Some((enter, leave)) = clip(o, d) else {
                    continue;
                };
                for segment in grid.local_walk(&local, o, d, enter, leave) {
                    let u = 0.5 * segment.length;
                    let s = segment.start + u;
                    let x = std::array::from_fn(|j| (o[j] + s * d[j]).clamp(0.0, 1.0));
                    let error = (segment.value_at(u) - grid.evaluate(x)).abs();
                    let nudged =
                        |e: f64| std::array::from_fn(|j| (x[j] + e * d[j]).clamp(0.0, 1.0));
                    let brick = local
                        .bound_at(nudged(-1e-9))
                        .max(local.bound_at(nudged(1e-9)));
                    // Rounding: 1e-12, and a position moved by it next to
                    // the jump's level-20 slopes ([`position_error`]).
                    let allowed = brick + 1e-12 + position_error(grid, o, d, s);
                    assert!(error <= allowed, "{name} at {tolerance}: {error} > {brick}");
                    largest = largest.max(error);
                }
            }
            let (nodal, _, _) = local.nodal_report().expect("walked");
            assert!(nodal > 0);
            eprintln!(
                "{name}, tolerance {tolerance:e}: {nodal} of {} bricks nodal, bound {bound:.2e}, largest error {largest:.2e}",
                local.bricks()
            );
        }
    }
}

/// The cost ratio [`super::super::nodal::CELL_COST`] is measured by:
/// nanoseconds per cell of nodal bricks against nanoseconds per term of
/// the global walk, on one core, over the same random rays.
#[test]
#[ignore = "a micro-benchmark: cargo test --release -p sparse-grid --lib cell_cost_ratio -- --ignored --nocapture"]
fn cell_cost_ratio() {
    {
        use crate::ray::cells::{Lattice, LatticeAxis};
        let n = 65;
        let values: Vec<f64> = (0..n * n * n).map(|k| (k % 97) as f64).collect();
        let lattice = Lattice::dense(&values, [LatticeAxis::spanning(0.0, 1.0, n - 1); 3]);
        let mut random = Random(5);
        let started = std::time::Instant::now();
        let (mut cells, mut sum) = (0, 0.0);
        for _ in 0..20_000 {
            let (o, d) = random_ray(&mut random);
            if let Some((a, b)) = clip(o, d) {
                let mut walk = lattice.walk(o, d, a, b);
                sum += walk.by_ref().map(|s| s.integral()).sum::<f64>();
                cells += walk.cells();
            }
        }
        let seconds = started.elapsed().as_secs_f64();
        eprintln!(
            "one lattice: {:.2} ns per cell ({sum})",
            seconds * 1e9 / cells as f64
        );
    }
    for (name, grid) in [
        (
            "blobs 7",
            Grid::from(RegularGrid::from_function(7, analytic::blobs).unwrap()),
        ),
        ("jump (adaptive)", Grid::from(jump_grid())),
    ] {
        let walks = walks_with(grid, 1 << 30, true);
        // As a frame traces them: parallel rays in raster order, 200 x 200.
        let d = [0.3, 0.5, 1.0];
        let rays: Vec<_> = (0..40_000)
            .filter_map(|k| {
                let (x, y) = ((k % 200) as f64 / 200.0, (k / 200) as f64 / 200.0);
                let o = [1.6 * x - 0.5, 1.6 * y - 0.7, -0.2];
                clip(o, d).map(|(a, b)| (o, d, a, b))
            })
            .collect();
        type Ray = ([f64; 3], [f64; 3], f64, f64);
        let timed = |walk: &dyn Fn(&Ray) -> (u64, f64)| {
            let started = std::time::Instant::now();
            let (mut work, mut sum) = (0, 0.0);
            for ray in &rays {
                let (w, s) = walk(ray);
                work += w;
                sum += s;
            }
            let seconds = started.elapsed().as_secs_f64();
            eprintln!("  {work} in {seconds:.3} s");
            (seconds * 1e9 / work as f64, sum)
        };
        let (per_term, global) = timed(&|&(o, d, a, b)| {
            let mut walk = walks.grid.ray_segments_with(&walks.all, o, d, a, b);
            let sum: f64 = walk.by_ref().map(|s| s.integral()).sum();
            (walk.work(), sum)
        });
        let (per_cell, nodal) = timed(&|&(o, d, a, b)| {
            let mut walk = walks.grid.local_walk(&walks.local, o, d, a, b);
            let sum: f64 = walk.by_ref().map(|s| s.integral()).sum();
            (walk.work(), sum)
        });
        assert!((global - nodal).abs() <= 1e-9 * global.abs().max(1.0));
        eprintln!(
            "{name}: {per_cell:.2} ns per cell, {per_term:.2} ns per term: ratio {:.2}",
            per_cell / per_term
        );
    }
}

/// A new selection takes over the blocks of the one before where a brick
/// holds the same terms, and walks exactly (bit for bit) what tables that
/// build every block afresh walk.
#[test]
fn a_new_selection_reuses_the_blocks_that_hold_the_same_terms() {
    let grid = Grid::from(RegularGrid::from_function(8, analytic::blobs).unwrap());
    let mut local = grid.local_tables();
    local.set_nodal_everywhere(true);
    local.select(1e-3);
    local.prepare_nodal(&grid);
    local.select(1.001e-3);
    local.prepare_nodal(&grid);
    let nodal = local.nodal.get().expect("prepared");
    assert!(
        0 < nodal.reused,
        "{} of {} reused",
        nodal.reused,
        nodal.len()
    );
    let mut fresh = grid.local_tables();
    fresh.set_nodal_everywhere(true);
    fresh.select(1.001e-3);
    let mut random = Random(3);
    for _ in 0..500 {
        let (o, d) = random_ray(&mut random);
        let Some((enter, leave)) = clip(o, d) else {
            continue;
        };
        let walk =
            |tables| -> Vec<Segment> { grid.local_walk(tables, o, d, enter, leave).collect() };
        assert_eq!(walk(&local), walk(&fresh));
    }
}
