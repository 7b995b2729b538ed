//! The local walk against the global one ([`RaySegments`] over every
//! subspace) and against pointwise evaluation.

use super::*;
use crate::analytic;
use crate::ray::tests::{clip, random_ray, tilted, Random, HARD_RAYS};
use crate::ray::RayTables;

/// The global walk's value and slope at `s`, from its segments (sorted
/// by start).
fn value_at(segments: &[Segment], s: f64) -> (f64, f64) {
    let k = segments.partition_point(|g| g.start <= s).saturating_sub(1);
    let g = &segments[k];
    let u = (s - g.start).clamp(0.0, g.length);
    (g.value_at(u), g.derivative_at(u))
}

/// A grid with its global tables (every subspace) and its local ones.
struct Walks {
    grid: Grid,
    all: RayTables,
    local: LocalTables,
}

impl Walks {
    fn new(grid: Grid) -> Self {
        Self {
            all: grid.ray_tables(0.0),
            local: grid.local_tables(),
            grid,
        }
    }
}

/// Compares the local walk of `grid` with its global walk along one ray:
/// values at every local segment's ends and middle, the integral and the
/// maximum, each within 1e-12 of `range` (times the chord for the
/// integral), or, where the global walk is further than that from pointwise
/// evaluation, within 4x the global walk's largest error on the ray. Values may also
/// differ by the slope times 1e-14 (1 + |s|):
/// each run of bricks re-bases the ray at its start, which moves a
/// position by rounding, and next to a jump refined to level 20 the slope
/// is 10^6. Returns the two walks' work.
fn compare(walks: &Walks, o: [f64; 3], d: [f64; 3], range: f64) -> [u64; 2] {
    match clip(o, d) {
        Some((enter, leave)) => compare_between(walks, o, d, [enter, leave], range),
        None => [0, 0],
    }
}

/// As [`compare`], over `[enter, leave]` (inside the cube).
fn compare_between(
    walks: &Walks,
    o: [f64; 3],
    d: [f64; 3],
    [enter, leave]: [f64; 2],
    range: f64,
) -> [u64; 2] {
    let Walks { grid, all, local } = walks;
    const TOLERANCE: f64 = 1e-12;
    let mut global_walk = grid.ray_segments_with(all, o, d, enter, leave);
    let global: Vec<Segment> = global_walk.by_ref().collect();
    let mut local_walk = grid.local_walk(local, o, d, enter, leave);
    let mine: Vec<Segment> = local_walk.by_ref().collect();
    // The global walk's own largest error against pointwise evaluation on
    // this ray, computed only if needed.
    let mut global_error = None;
    let mut global_error = || {
        *global_error.get_or_insert_with(|| {
            (global.iter())
                .flat_map(|g| [0.0, 0.5, 1.0].map(|t| (g, t * g.length)))
                .map(|(g, u)| {
                    let s = g.start + u;
                    let x = std::array::from_fn(|j| (o[j] + s * d[j]).clamp(0.0, 1.0));
                    (g.value_at(u) - grid.evaluate(x)).abs()
                })
                .fold(0.0, f64::max)
        })
    };
    let mut covered = enter;
    for segment in &mine {
        assert!(
            (segment.start - covered).abs() <= 1e-12 * (1.0 + covered.abs()),
            "gap before {segment:?} on {o:?} + s {d:?}"
        );
        covered = segment.end();
        for t in [0.0, 0.5, 1.0] {
            let u = t * segment.length;
            let s = segment.start + u;
            let (value, slope) = value_at(&global, s);
            let error = (segment.value_at(u) - value).abs();
            let mut allowed = TOLERANCE * range + 1e-14 * (1.0 + s.abs()) * slope.abs();
            if error > allowed {
                // Where the global walk itself is off the interpolant by
                // more (next to a jump refined to level 20 its Taylor shifts
                // lose ~1e-11 of the value), the local walk may be off by
                // as much, refreshed at other places; and a position moved
                // by rounding moves the value by the gradient times it.
                allowed += 4.0 * global_error() + position_error(grid, o, d, s);
            }
            assert!(
                error <= allowed,
                "value {error:e} off at s = {s} (slope {slope:e}) on {o:?} + s {d:?}"
            );
        }
    }
    assert!((covered - leave).abs() <= 1e-12 * (1.0 + leave.abs()));
    let integral = |s: &[Segment]| s.iter().map(Segment::integral).sum::<f64>();
    let max = |s: &[Segment]| s.iter().map(Segment::max).fold(f64::MIN, f64::max);
    let chord = (leave - enter) * d.iter().map(|c| c * c).sum::<f64>().sqrt();
    let error = (integral(&mine) - integral(&global)).abs();
    assert!(
        error <= TOLERANCE * range * chord.max(1.0),
        "integral {error:e} off"
    );
    let steepest = (global.iter())
        .flat_map(|g| [g.derivative_at(0.0), g.derivative_at(g.length)])
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let error = (max(&mine) - max(&global)).abs();
    let allowed = TOLERANCE * range + 1e-14 * (1.0 + leave.abs()) * steepest;
    assert!(
        error <= allowed,
        "maximum {error:e} off (steepest {steepest:e})"
    );
    [local_walk.work(), global_walk.work()]
}

/// How far rounding of a position on `o + s d` (re-based at another
/// start) can move the value: the steepest gradient next to it (on a
/// dyadic plane the gradient jumps, so both sides along each axis) times
/// 1e-15 of the position's scale.
fn position_error(grid: &Grid, o: [f64; 3], d: [f64; 3], s: f64) -> f64 {
    let x: [f64; 3] = std::array::from_fn(|j| (o[j] + s * d[j]).clamp(0.0, 1.0));
    let steepest = (0..7)
        .map(|k| {
            let mut y = x;
            if k > 0 {
                let j = (k - 1) / 2;
                y[j] = (y[j] + if k % 2 == 0 { 1e-12 } else { -1e-12 }).clamp(0.0, 1.0);
            }
            let gradient = grid.evaluate_with_gradient(y).1;
            gradient.iter().map(|g| g.abs()).sum::<f64>()
        })
        .fold(0.0, f64::max);
    let scale = (0..3)
        .map(|j| o[j].abs() + (s * d[j]).abs())
        .fold(1.0, f64::max);
    1e-15 * scale * steepest
}

/// Rays that the bricks make hard: in brick faces (`x_j = k / 16`, the
/// uniform start) and in finer dyadic planes, along brick edges, through
/// brick corners, grazing the cube and starting inside on a corner.
fn brick_rays() -> Vec<([f64; 3], [f64; 3])> {
    let mut rays = HARD_RAYS.to_vec();
    rays.extend([
        ([-0.5, 0.3, 0.4375], [1.0, 0.2, 0.0]),
        ([0.6875, -0.5, 0.3], [0.0, 1.0, 0.25]),
        ([0.125, 0.8125, -1.0], [0.0, 0.0, 1.0]),
        ([0.0625, 0.0625, 0.0625], [1.0, 1.0, 1.0]),
        ([-1.0, 0.1875, 0.5], [1.0, 0.0, 0.0]),
        ([0.5625, 0.4375, 0.3125], [-0.3, 0.7, -0.1]),
        ([0.0, 0.5, -0.25], [0.0, 0.25, 1.0]),
        ([1.0, 1.0, -2.0], [0.0, 0.0, 1.0]),
        ([0.3, -0.2, 0.7], [1e-9, 1.0, -1e-9]),
    ]);
    rays
}

/// The range of a grid's nodal values.
fn value_range(grid: &Grid) -> f64 {
    let values = grid.nodal_values();
    let (low, high) = (values.iter()).fold((f64::MAX, f64::MIN), |(l, h), &v| (l.min(v), h.max(v)));
    high - low
}

/// Regular grids of every basis, adaptive grids, each with the range of its
/// values.
fn cases() -> Vec<(String, Grid, f64)> {
    let step = |x: [f64; 3]| if x[0] + 0.5 * x[1] > 0.6 { 1.0 } else { 0.0 };
    let kink = |x: [f64; 3]| (x[0] - 1.0 / 3.0).abs() + 0.25 * x[1] - 0.5 * x[2];
    let mut cases = vec![];
    for (name, level, f) in [
        ("blobs", 7, analytic::blobs as fn([f64; 3]) -> f64),
        ("marschner-lobb", 6, analytic::marschner_lobb),
        ("step", 6, step),
    ] {
        let grid = RegularGrid::from_function(level, f).unwrap();
        cases.push((format!("linear {name} {level}"), grid.into(), 1.0));
    }
    for basis in [Basis::LinearBoundary, Basis::ModLinear] {
        let grid = RegularGrid::sample(basis, 6, tilted, |_, _| {}).unwrap();
        cases.push((format!("{basis} tilted 6"), grid.into(), 2.0));
    }
    // The interior basis refines without end next to a boundary where the
    // field is not 0, so it gets a field that vanishes there.
    let vanishing = |x: [f64; 3]| {
        let bump: f64 = x.iter().map(|c| (std::f64::consts::PI * c).sin()).product();
        bump * analytic::genz_continuous(x)
    };
    for (basis, f, tolerance) in [
        (Basis::Linear, vanishing as fn([f64; 3]) -> f64, 3e-3),
        (Basis::ModLinear, analytic::genz_continuous, 3e-3),
        (Basis::LinearBoundary, kink, 1e-4),
    ] {
        // Finest levels 8 to 13, so that the global walk (which crosses
        // every plane of the finest level) stays affordable as the
        // reference; level 20 is the next test's, against pointwise values.
        let grid: Grid = AdaptiveGrid::refine_to_tolerance(basis, 2, f, tolerance, 100_000)
            .unwrap()
            .0
            .into();
        let range = value_range(&grid);
        cases.push((format!("adaptive {basis} {}", grid.level()), grid, range));
    }
    cases
}

/// The exactness figure: at tolerance 0 the local walk is the
/// global one to 1e-12 of the value range, on 10^5 random rays per basis
/// and storage over the cases above, and on every hard ray.
#[test]
fn at_tolerance_zero_the_local_walk_is_the_global_one() {
    const RAYS_PER_GROUP: usize = 100_000;
    let cases = cases();
    // Groups: linear regular (3 cases), the two other regular bases, adaptive (3).
    for (name, grid, range) in cases {
        eprintln!("{name}: ...");
        let walks = Walks::new(grid);
        let local = &walks.local;
        assert_eq!(local.error_bound(), 0.0);
        let group = if name.starts_with("linear ") || name.starts_with("adaptive") {
            3
        } else {
            1
        };
        let mut random = Random(2024);
        let mut work = [0u64; 2];
        for _ in 0..RAYS_PER_GROUP / group {
            let (o, d) = random_ray(&mut random);
            let w = compare(&walks, o, d, range);
            work = [work[0] + w[0], work[1] + w[1]];
        }
        for (o, d) in brick_rays() {
            compare(&walks, o, d, range);
        }
        eprintln!(
            "{name}: {} bricks, {:.0} of {} subspaces present per brick, work local/global {:.3}",
            local.bricks(),
            local.mean_present(),
            walks.grid.num_subspaces(),
            work[0] as f64 / work[1] as f64
        );
    }
}

/// With a tolerance, the field the local walk follows is within the left-out
/// local bounds of the brick at every point checked, on random rays; the
/// bound is not loose by more than 100x anywhere it is above rounding.
#[test]
fn a_tolerance_stays_within_the_local_bound_of_every_brick() {
    let blobs = Grid::from(RegularGrid::from_function(9, analytic::blobs).unwrap());
    let ml = Grid::from(RegularGrid::from_function(7, analytic::marschner_lobb).unwrap());
    for (name, grid) in [("blobs 9", &blobs), ("marschner-lobb 7", &ml)] {
        let mut local = grid.local_tables();
        let present = local.mean_present();
        for tolerance in [1e-4, 1e-3, 1e-2, 1e-1] {
            local.select(tolerance);
            assert!(local.error_bound() <= tolerance);
            let mut random = Random(7);
            let (mut worst_ratio, mut largest_error) = (0.0f64, 0.0f64);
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
                    // On a face between bricks, either brick's bound holds.
                    let nudged =
                        |e: f64| std::array::from_fn(|j| (x[j] + e * d[j]).clamp(0.0, 1.0));
                    let bound = local
                        .bound_at(nudged(-1e-9))
                        .max(local.bound_at(nudged(1e-9)));
                    assert!(
                        error <= bound + 1e-12,
                        "{name} at {tolerance}: {error} > {bound}"
                    );
                    largest_error = largest_error.max(error);
                    if error > 1e-9 {
                        worst_ratio = worst_ratio.max(bound / error);
                    }
                }
            }
            eprintln!(
                "{name}, tolerance {tolerance:e}: kept {:.0} of {present:.0} per brick, \
                 bound {:.2e}, largest error {largest_error:.2e}",
                local.mean_kept(),
                local.error_bound(),
            );
        }
    }
}

/// With a line-integral tolerance (X-ray), every ray's integral through the
/// local walk is within [`LocalTables::line_error_bound`] of the full
/// interpolant's (the global walk over every subspace), for every case above:
/// on random rays in a cone of directions (the frame's speeds are their
/// smallest `|d_j|`) and on axis-aligned rays (speeds 0 across), some in grid
/// planes. The bound is at most the tolerance; the ratio bound / largest
/// error is printed.
#[test]
fn a_line_integral_tolerance_bounds_the_integral_of_every_ray() {
    let unit = |d: [f64; 3]| {
        let length = d.iter().map(|c| c * c).sum::<f64>().sqrt();
        d.map(|c| c / length)
    };
    let mut random = Random(23);
    let axis = unit([0.6, -0.35, 0.72]);
    let cone: Vec<([f64; 3], [f64; 3])> = (0..1000)
        .map(|_| {
            let d = unit(std::array::from_fn(|j| {
                axis[j] + 0.4 * (random.next() - 0.5)
            }));
            let p = random.point();
            (std::array::from_fn(|j| p[j] - 2.0 * d[j]), d)
        })
        .collect();
    let along_x: Vec<([f64; 3], [f64; 3])> = (0..300)
        .map(|k| {
            // Every third ray in a dyadic plane of level 6 along y or z.
            let mut o = [-0.5, random.next(), random.next()];
            if k % 3 == 0 {
                o[1 + k % 2] = (random.next() * 64.0).floor() / 64.0;
            }
            (o, [1.0, 0.0, 0.0])
        })
        .collect();
    for (name, grid, range) in cases() {
        let all = grid.ray_tables(0.0);
        let mut local = grid.local_tables();
        for rays in [&cone, &along_x] {
            let speed = std::array::from_fn(|j| {
                (rays.iter())
                    .map(|(_, d)| d[j].abs())
                    .fold(f64::INFINITY, f64::min)
            });
            for fraction in [1e-3, 1e-2] {
                let integral = fraction * range;
                local.select_within(Tolerance {
                    pointwise: f64::INFINITY,
                    line: Some(LineTolerance {
                        integral,
                        chord: 3f64.sqrt(),
                        speed,
                    }),
                });
                let bound = local.line_error_bound().expect("a line tolerance");
                assert!(
                    bound <= integral * (1.0 + 1e-12),
                    "{name}: {bound} > {integral}"
                );
                let mut largest = 0.0f64;
                for &(o, d) in rays {
                    let Some((enter, leave)) = clip(o, d) else {
                        continue;
                    };
                    let exact: f64 = (grid.ray_segments_with(&all, o, d, enter, leave))
                        .map(|g| g.integral())
                        .sum();
                    let mine: f64 = (grid.local_walk(&local, o, d, enter, leave))
                        .map(|g| g.integral())
                        .sum();
                    let error = (mine - exact).abs();
                    assert!(
                        error <= bound + 1e-12 * range,
                        "{name}, {fraction:e} of the range, ray {o:?} {d:?}: {error} > {bound}"
                    );
                    largest = largest.max(error);
                }
                let ratio = match largest > 1e-12 * range {
                    true => format!("bound / largest error {:.1}", bound / largest),
                    false => format!("largest error {largest:.1e}: rounding"),
                };
                eprintln!(
                    "{name}, speeds {speed:.2?}, line tolerance {fraction:e} of the range: \
                     kept {:.0} of {:.0} per brick, {ratio}",
                    local.mean_kept(),
                    local.mean_present(),
                );
            }
        }
    }
}

/// Where an adaptive grid has no point, its fine subspaces cost nothing:
/// `genz_discontinuous` refined to level 20 (31 k points) walks no more
/// terms per ray than 3x the regular level-10 grid (115 k points), on the
/// same 500 rays (deterministic: 2.96x), and its segments agree with pointwise evaluation. (The global
/// walk would cross every level-20 plane: about 2 10^8 terms per ray.)
#[test]
fn an_adaptive_grid_pays_for_its_fine_levels_only_near_them() {
    let f = analytic::genz_discontinuous;
    let adaptive: Grid =
        AdaptiveGrid::refine_to_tolerance(Basis::LinearBoundary, 2, f, 1e-2, 200_000)
            .unwrap()
            .0
            .into();
    assert_eq!(adaptive.level(), 20);
    let regular: Grid = RegularGrid::sample(Basis::LinearBoundary, 10, f, |_, _| {})
        .unwrap()
        .into();
    let [a_local, r_local] = [&adaptive, &regular].map(|g| g.local_tables());
    const RAYS: usize = 500;
    let mut random = Random(3);
    let mut work = [0u64; 2];
    for _ in 0..RAYS {
        let (o, d) = random_ray(&mut random);
        let Some((enter, leave)) = clip(o, d) else {
            continue;
        };
        let mut walk = adaptive.local_walk(&a_local, o, d, enter, leave);
        for segment in walk.by_ref() {
            for t in [0.0, 0.5, 1.0] {
                let u = t * segment.length;
                let s = segment.start + u;
                let x = std::array::from_fn(|j| (o[j] + s * d[j]).clamp(0.0, 1.0));
                let error = (segment.value_at(u) - adaptive.evaluate(x)).abs();
                let allowed = 1e-10 + position_error(&adaptive, o, d, s);
                assert!(error <= allowed, "{error:e} > {allowed:e} at {x:?}");
            }
        }
        work[0] += walk.work();
        let mut walk = regular.local_walk(&r_local, o, d, enter, leave);
        walk.by_ref().for_each(drop);
        work[1] += walk.work();
    }
    eprintln!(
        "genz_discontinuous adaptive to level 20, {} points, {} bricks: work per ray {:.0}, \
         regular level 10 {:.0} (ratio {:.2})",
        adaptive.num_points(),
        a_local.bricks(),
        work[0] as f64 / RAYS as f64,
        work[1] as f64 / RAYS as f64,
        work[0] as f64 / work[1] as f64
    );
    assert!(work[0] <= 3 * work[1], "{work:?}");
}

/// Every brick's value range holds the interpolant at random points of the
/// brick and at its corners, for both bases that get ranges; a walk that
/// skips bricks entirely above a value yields constant segments there and
/// the walked segments elsewhere.
#[test]
fn brick_ranges_hold_the_field_and_skipped_bricks_are_constant() {
    let blobs = Grid::from(RegularGrid::from_function(8, analytic::blobs).unwrap());
    let tilted =
        Grid::from(RegularGrid::sample(Basis::LinearBoundary, 6, tilted, |_, _| {}).unwrap());
    let mut random = Random(11);
    for grid in [&blobs, &tilted] {
        let local = grid.local_tables();
        assert!(
            local.brick_range(0)[0].is_infinite(),
            "no range before ensure_ranges"
        );
        local.ensure_ranges(grid);
        for _ in 0..20_000 {
            let x = random.point();
            let mut node = local.nodes[0];
            while node.dim != LEAF {
                node =
                    local.nodes[(node.next + (x[node.dim as usize] >= node.mid) as u32) as usize];
            }
            let [low, high] = local.brick_range(node.next as usize);
            let value = grid.evaluate(x);
            assert!(
                low <= value && value <= high,
                "{value} outside [{low}, {high}] at {x:?}"
            );
        }
    }
    let local = blobs.local_tables();
    local.ensure_ranges(&blobs);
    let invisible = |low: f64, _high: f64| low > 1e-3;
    let mut skipped = 0;
    for _ in 0..500 {
        let (o, d) = random_ray(&mut random);
        let Some((enter, leave)) = clip(o, d) else {
            continue;
        };
        for segment in blobs
            .local_walk(&local, o, d, enter, leave)
            .skipping(&invisible)
        {
            let x = std::array::from_fn(|j| {
                (o[j] + (segment.start + 0.5 * segment.length) * d[j]).clamp(0.0, 1.0)
            });
            if segment.cubic[1..] == [0.0; 3] && segment.cubic[0] > 1e-3 {
                skipped += 1;
                assert!(blobs.evaluate(x) >= segment.cubic[0] - 1e-12);
            }
        }
    }
    assert!(skipped > 0);
}

#[test]
fn bound_codes_round_up_by_at_most_an_eighth_of_an_octave() {
    let scale = 3.0;
    let mut b = scale;
    while b > 1e-300 {
        let decoded = decode(encode(b, scale), scale);
        if b >= scale * (-254.0 / 8.0f64).exp2() {
            assert!(
                decoded >= b && decoded <= b * (1.0f64 / 8.0).exp2() * (1.0 + 1e-15),
                "{b}"
            );
        } else {
            assert!(decoded >= b);
        }
        b *= 0.77;
    }
    assert_eq!(encode(0.0, scale), 0);
}

/// Report (issue 17's memory goal, 2 B per point): the blobs at level 12
/// with uniform starts of 4³, 8³ and 16³ bricks (the default), at the
/// tolerance that the blobs scene's display tolerance gives (1.9e-4): the
/// tables' bytes per point, their build time, and the terms walked per ray
/// on the same random rays, against the global walk's exact terms.
/// `cargo test --release -p sparse-grid brick_depth_report -- --ignored --nocapture`
#[test]
#[ignore = "a report: builds three sets of level-12 tables"]
fn brick_depth_report() {
    const RAYS: usize = 2000;
    let grid: Grid = RegularGrid::from_function(12, analytic::blobs)
        .unwrap()
        .into();
    let exact = grid.ray_tables(0.0);
    for min_depth in [2, 3, 4] {
        let options = LocalOptions {
            min_depth,
            ..LocalOptions::for_points(grid.num_points())
        };
        let started = std::time::Instant::now();
        let mut local = grid.local_tables_with(options);
        let built = started.elapsed().as_secs_f64();
        local.select(1.9e-4);
        let mut random = Random(17);
        let (mut work, mut seconds, mut refreshed) = ([0u64; 2], [0.0f64; 2], 0);
        for _ in 0..RAYS {
            let (o, d) = random_ray(&mut random);
            let Some((enter, leave)) = clip(o, d) else {
                continue;
            };
            let started = std::time::Instant::now();
            let mut walk = grid.local_walk(&local, o, d, enter, leave);
            walk.by_ref().for_each(drop);
            work[0] += walk.work();
            refreshed += walk.refreshed();
            seconds[0] += started.elapsed().as_secs_f64();
            let started = std::time::Instant::now();
            let mut walk = grid.ray_segments_with(&exact, o, d, enter, leave);
            walk.by_ref().for_each(drop);
            work[1] += walk.work();
            seconds[1] += started.elapsed().as_secs_f64();
        }
        let per_point = |bytes: usize| bytes as f64 / grid.num_points() as f64;
        eprintln!(
            "start {0}³ bricks: {1} bricks, {2:.2} B/point (and {3:.2} kept at this tolerance), \
             built in {built:.2} s, {4:.0} terms per ray at 1.9e-4 against {5:.0} exact global \
             ({6:.2}x fewer; {10:.0} % of them in refreshes); walk time {7:.1} ms against {8:.1} ms \
             exact global ({9:.2}x)",
            1 << min_depth,
            local.bricks(),
            per_point(local.bound_bytes()),
            per_point(local.kept_bytes()),
            work[0] as f64 / RAYS as f64,
            work[1] as f64 / RAYS as f64,
            work[1] as f64 / work[0] as f64,
            seconds[0] * 1e3,
            seconds[1] * 1e3,
            seconds[1] / seconds[0],
            100.0 * refreshed as f64 / work[0] as f64,
        );
    }
}

mod nodal;
