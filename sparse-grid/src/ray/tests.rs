use super::*;
use crate::analytic;
use crate::{AdaptiveGrid, Basis};

/// A small deterministic generator (SplitMix64) so failures repeat.
pub(crate) struct Random(pub(crate) u64);

impl Random {
    pub(crate) fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    pub(crate) fn point(&mut self) -> [f64; 3] {
        [self.next(), self.next(), self.next()]
    }
}

/// The parameter interval of `o + s d` inside the unit cube.
pub(crate) fn clip(o: [f64; 3], d: [f64; 3]) -> Option<(f64, f64)> {
    let (mut enter, mut leave) = (f64::NEG_INFINITY, f64::INFINITY);
    for j in 0..3 {
        if d[j] == 0.0 {
            if !(0.0..=1.0).contains(&o[j]) {
                return None;
            }
            continue;
        }
        let (a, b) = (-o[j] / d[j], (1.0 - o[j]) / d[j]);
        enter = enter.max(a.min(b));
        leave = leave.min(a.max(b));
    }
    (enter < leave).then_some((enter, leave))
}

/// Checks every segment against pointwise evaluation at its ends and at
/// interior points; returns the segments. `tolerance` is relative to
/// `range`, the data's value range.
fn check_ray(
    grid: &RegularGrid,
    o: [f64; 3],
    d: [f64; 3],
    range: f64,
    tolerance: f64,
) -> Vec<Segment> {
    let Some((enter, leave)) = clip(o, d) else {
        return vec![];
    };
    let segments: Vec<Segment> = grid.ray_segments(o, d, enter, leave).collect();
    let at = |s: f64| std::array::from_fn(|j| (o[j] + s * d[j]).clamp(0.0, 1.0));
    let mut covered = enter;
    for segment in &segments {
        assert!(
            (segment.start - covered).abs() <= 1e-12 * (1.0 + covered.abs()),
            "gap before {segment:?}"
        );
        assert!(segment.length >= 0.0);
        covered = segment.end();
        for t in [0.0, 0.25, 0.5, 0.9, 1.0] {
            let u = t * segment.length;
            let exact = grid.evaluate(at(segment.start + u));
            let walked = segment.value_at(u);
            assert!(
                (walked - exact).abs() <= tolerance * range,
                "level {}: ray {o:?} + s {d:?}, s = {}: segment {walked}, pointwise {exact}",
                grid.level(),
                segment.start + u
            );
        }
    }
    assert!(
        (covered - leave).abs() <= 1e-12 * (1.0 + leave.abs()),
        "ends at {covered}, not {leave}"
    );
    segments
}

pub(crate) fn random_ray(random: &mut Random) -> ([f64; 3], [f64; 3]) {
    let a = random.point().map(|c| 1.4 * c - 0.2);
    let b = random.point().map(|c| 1.4 * c - 0.2);
    (a, std::array::from_fn(|j| b[j] - a[j]))
}

/// 5-point Gauss-Legendre nodes and weights on [-1, 1]: exact for
/// polynomials up to degree 9, so for each segment's cubic.
pub(crate) const GAUSS_LEGENDRE: [(f64, f64); 5] = [
    (0.0, 128.0 / 225.0),
    (-0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (-0.906_179_845_938_664, 0.236_926_885_056_189_08),
    (0.906_179_845_938_664, 0.236_926_885_056_189_08),
];

/// The exactness figure: 10^5 random rays (entering, leaving,
/// missing and grazing the cube, from outside and inside) across levels 1 to
/// 14, on a smooth field (blobs) and the hard Marschner-Lobb signal. Every
/// segment's cubic agrees with pointwise evaluation at its ends and at its
/// Gauss-Legendre nodes to 1e-10 of the value range (1 for both fields),
/// and each ray's closed-form integral agrees with Gauss-Legendre
/// quadrature of pointwise values to 1e-10 relative. Fewer rays at the
/// fine levels, where one ray crosses up to 49 000 planes.
#[test]
fn a_hundred_thousand_random_rays_agree_with_pointwise_evaluation_and_quadrature() {
    const RAYS: [(u32, usize); 14] = [
        (1, 10_000),
        (2, 10_000),
        (3, 10_000),
        (4, 20_000),
        (5, 20_000),
        (6, 20_000),
        (7, 6_000),
        (8, 3_000),
        (9, 600),
        (10, 300),
        (11, 60),
        (12, 30),
        (13, 6),
        (14, 4),
    ];
    assert_eq!(RAYS.iter().map(|r| r.1).sum::<usize>(), 100_000);
    let fields: [fn([f64; 3]) -> f64; 2] = [analytic::blobs, analytic::marschner_lobb];
    let checked: usize = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..2)
            .map(|worker| {
                scope.spawn(move || {
                    let mut random = Random(1000 + worker);
                    let mut checked = 0;
                    for (level, rays) in RAYS {
                        let field = fields[(level % 2) as usize];
                        let grid = RegularGrid::from_function(level, field).unwrap();
                        for _ in 0..rays / 2 {
                            let (o, d) = random_ray(&mut random);
                            check_ray_by_quadrature(&grid, o, d);
                            checked += 1;
                        }
                    }
                    checked
                })
            })
            .collect();
        workers.into_iter().map(|w| w.join().unwrap()).sum()
    });
    assert_eq!(checked, 100_000);
}

/// What the exactness checks need of a grid: its walk and its pointwise
/// values.
trait Walked {
    fn segments(&self, o: [f64; 3], d: [f64; 3], enter: f64, leave: f64) -> Vec<Segment>;
    fn evaluate(&self, x: [f64; 3]) -> f64;
    fn level(&self) -> u32;
}

impl Walked for RegularGrid {
    fn segments(&self, o: [f64; 3], d: [f64; 3], enter: f64, leave: f64) -> Vec<Segment> {
        self.ray_segments(o, d, enter, leave).collect()
    }
    fn evaluate(&self, x: [f64; 3]) -> f64 {
        RegularGrid::evaluate(self, x)
    }
    fn level(&self) -> u32 {
        RegularGrid::level(self)
    }
}

/// An adaptive grid with the tables of all its subspaces.
struct Adaptive(AdaptiveGrid, RayTables);

impl Walked for Adaptive {
    fn segments(&self, o: [f64; 3], d: [f64; 3], enter: f64, leave: f64) -> Vec<Segment> {
        self.0
            .ray_segments_with(&self.1, o, d, enter, leave)
            .collect()
    }
    fn evaluate(&self, x: [f64; 3]) -> f64 {
        self.0.evaluate(x)
    }
    fn level(&self) -> u32 {
        self.0.finest_level()
    }
}

fn check_ray_by_quadrature(grid: &impl Walked, o: [f64; 3], d: [f64; 3]) {
    let Some((enter, leave)) = clip(o, d) else {
        assert!(grid.segments(o, d, 1.0, 0.0).is_empty());
        return;
    };
    let at = |s: f64| std::array::from_fn(|j| (o[j] + s * d[j]).clamp(0.0, 1.0));
    let (mut integral, mut quadrature) = (0.0, 0.0);
    let mut covered = enter;
    for segment in grid.segments(o, d, enter, leave) {
        assert!((segment.start - covered).abs() <= 1e-12 * (1.0 + covered.abs()));
        covered = segment.end();
        let half = segment.length / 2.0;
        let nodes = GAUSS_LEGENDRE
            .iter()
            .map(|&(x, w)| (half * (1.0 + x), half * w));
        for (u, weight) in nodes.chain([(0.0, 0.0), (segment.length, 0.0)]) {
            let pointwise = grid.evaluate(at(segment.start + u));
            let walked = segment.value_at(u);
            assert!(
                (walked - pointwise).abs() <= 1e-10,
                "level {}: ray {o:?} + s {d:?} at s = {}: segment {walked}, pointwise {pointwise}",
                grid.level(),
                segment.start + u
            );
            quadrature += weight * pointwise;
        }
        integral += segment.integral();
    }
    assert!((covered - leave).abs() <= 1e-12 * (1.0 + leave.abs()));
    assert!(
        (integral - quadrature).abs() <= 1e-10 * (1.0 + quadrature.abs()),
        "level {}: integral {integral} against quadrature {quadrature}",
        grid.level()
    );
}

#[test]
fn a_segment_count_matches_the_planes_crossed() {
    // Along x at y = z = 0.3 a level-4 grid has planes every 1/16: 16 cells.
    let grid = RegularGrid::from_function(4, analytic::blobs).unwrap();
    let segments = check_ray(&grid, [-1.0, 0.3, 0.3], [1.0, 0.0, 0.0], 1.0, 1e-12);
    assert_eq!(segments.len(), 16);
    assert!(segments
        .iter()
        .all(|s| (s.length - 1.0 / 16.0).abs() < 1e-15));
}

/// Rays in dyadic planes, through vertices, along grid lines, grazing
/// faces and edges, and starting inside.
pub(crate) const HARD_RAYS: [([f64; 3], [f64; 3]); 8] = [
    // In the dyadic plane z = 1/2, and in z = 3/8.
    ([-0.5, 0.2, 0.5], [1.0, 0.3, 0.0]),
    ([-0.5, 0.2, 0.375], [1.0, 0.31, 0.0]),
    // Along the main diagonal, through every grid vertex (x,x,x).
    ([-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]),
    // Through vertices on a plane diagonal, exactly on grid lines.
    ([0.25, -1.0, -1.0], [0.0, 1.0, 1.0]),
    // Axis-aligned on a grid line (y = z = 1/4).
    ([0.25, 0.25, -3.0], [0.0, 0.0, 1.0]),
    // Grazing a face (x = 1) and an edge (x = 0, y = 0).
    ([1.0, -0.5, 0.4], [0.0, 1.0, 0.1]),
    ([0.0, 0.0, -1.0], [0.0, 0.0, 1.0]),
    // Starting inside, towards a corner.
    ([0.5, 0.5, 0.5], [1.0, 1.0, 1.0]),
];

#[test]
fn hard_rays_in_planes_through_vertices_along_axes_and_grazing() {
    let grid = RegularGrid::from_function(6, analytic::blobs).unwrap();
    for (o, d) in HARD_RAYS {
        check_ray(&grid, o, d, 1.0, 1e-12);
    }
    // Missing the cube: no segments.
    assert!(clip([2.0, 2.0, 2.0], [1.0, 0.0, 0.0]).is_none());
    assert_eq!(
        grid.ray_segments([0.5; 3], [1.0, 0.0, 0.0], 0.3, 0.3)
            .count(),
        0
    );
}

#[test]
fn a_camera_a_million_box_sizes_away_keeps_full_precision() {
    let grid = RegularGrid::from_function(8, analytic::blobs).unwrap();
    let target = [0.43, 0.51, 0.62];
    let eye = [1.0e6, 0.7e6, 0.4e6];
    let d: [f64; 3] = std::array::from_fn(|j| target[j] - eye[j]);
    let norm = d.iter().map(|c| c * c).sum::<f64>().sqrt();
    let d = d.map(|c| c / norm);
    let (enter, leave) = clip(eye, d).unwrap();
    let total: f64 = grid
        .ray_segments(eye, d, enter, leave)
        .map(|s| s.integral())
        .sum();
    // The same ray described from its entry point.
    let near: [f64; 3] = std::array::from_fn(|j| eye[j] + enter * d[j]);
    let reference: f64 = grid
        .ray_segments(near, d, 0.0, leave - enter)
        .map(|s| s.integral())
        .sum();
    assert!(
        (total - reference).abs() <= 1e-12 * reference.abs(),
        "{total} against {reference}"
    );
    check_ray(&grid, eye, d, 1.0, 1e-9);
}

/// Gauss-Legendre on each segment (5 points: exact for degree 9) of the
/// pointwise interpolant, against the segments' closed-form integrals.
#[test]
fn integrals_agree_with_gauss_legendre_quadrature_of_pointwise_values() {
    let nodes = GAUSS_LEGENDRE;
    let mut random = Random(11);
    for level in [3, 7, 10] {
        let grid = RegularGrid::from_function(level, analytic::marschner_lobb).unwrap();
        for _ in 0..5 {
            let (o, d) = random_ray(&mut random);
            let Some((enter, leave)) = clip(o, d) else {
                continue;
            };
            let (mut exact, mut quadrature) = (0.0, 0.0);
            for segment in grid.ray_segments(o, d, enter, leave) {
                exact += segment.integral();
                let half = segment.length / 2.0;
                for (x, w) in nodes {
                    let s = segment.start + half * (1.0 + x);
                    let p = std::array::from_fn(|j| (o[j] + s * d[j]).clamp(0.0, 1.0));
                    quadrature += half * w * grid.evaluate(p);
                }
            }
            assert!(
                (exact - quadrature).abs() <= 1e-10 * (1.0 + quadrature.abs()),
                "level {level}: {exact} against {quadrature}"
            );
        }
    }
}

#[test]
fn the_maximum_of_a_segment_is_exact() {
    // f = u (1 - u) ... as a cubic: max of -u^3 + u at u = 1/sqrt(3).
    let segment = Segment {
        start: 0.0,
        length: 1.0,
        cubic: [0.0, 1.0, 0.0, -1.0],
    };
    let expected = 2.0 / (3.0 * 3f64.sqrt());
    assert!((segment.max() - expected).abs() < 1e-15);
    let rising = Segment {
        start: 0.0,
        length: 2.0,
        cubic: [1.0, 2.0, 0.0, 0.0],
    };
    assert_eq!(rising.max(), 5.0);
}

/// The running maximum's shortcut never changes it: for random cubics and
/// running maxima below, inside and above their range, `max_with` is the
/// larger of the two, bit for bit.
#[test]
fn the_running_maximums_shortcut_is_exact() {
    let mut random = Random(23);
    for _ in 0..100_000 {
        let c = random.point();
        let d = random.point();
        let segment = Segment {
            start: 0.0,
            length: 0.01 + d[0],
            cubic: [
                2.0 * c[0] - 1.0,
                4.0 * c[1] - 2.0,
                8.0 * c[2] - 4.0,
                8.0 * d[1] - 4.0,
            ],
        };
        let best = 6.0 * d[2] - 3.0;
        assert_eq!(
            segment.max_with(best),
            best.max(segment.max()),
            "{segment:?}, {best}"
        );
    }
}

/// Values around 1e6 with detail 1e-3: segments agree with pointwise
/// evaluation to 1e-13 of the value range (about 25 ulps of 1e6: sums of
/// surpluses that large round so), and the detail survives as well as f64
/// allows: walking `1e6 + 1e-3 g` minus walking `1e6` gives `1e-3 g` to
/// 1e-13 of the value range (1e-7, a 1e-4 part of the detail), as pointwise
/// evaluation does.
#[test]
fn values_around_a_million_with_detail_a_thousandth_stay_exact() {
    let level = 7;
    let with_detail =
        RegularGrid::from_function(level, |x| 1.0e6 + 1.0e-3 * analytic::blobs(x)).unwrap();
    let offset = RegularGrid::from_function(level, |_| 1.0e6).unwrap();
    let detail = RegularGrid::from_function(level, analytic::blobs).unwrap();
    let mut random = Random(3);
    for _ in 0..20 {
        let (o, d) = random_ray(&mut random);
        let Some((enter, leave)) = clip(o, d) else {
            continue;
        };
        check_ray(&with_detail, o, d, 1.0e6, 1e-13);
        let walks = [&with_detail, &offset, &detail]
            .map(|g| g.ray_segments(o, d, enter, leave).collect::<Vec<_>>());
        for ((a, b), c) in walks[0].iter().zip(&walks[1]).zip(&walks[2]) {
            for t in [0.0, 0.5, 1.0] {
                let u = t * a.length;
                let difference = a.value_at(u) - b.value_at(u);
                let expected = 1.0e-3 * c.value_at(u);
                assert!(
                    (difference - expected).abs() <= 1e-13 * 1.0e6,
                    "detail {difference} against {expected}"
                );
            }
        }
    }
}

#[test]
fn a_discontinuous_field_is_walked_exactly_as_its_interpolant() {
    let step = |x: [f64; 3]| if x[0] + 0.5 * x[1] > 0.6 { 1.0 } else { 0.0 };
    let grid = RegularGrid::from_function(8, step).unwrap();
    let mut random = Random(5);
    for _ in 0..40 {
        let (o, d) = random_ray(&mut random);
        check_ray(&grid, o, d, 1.0, 1e-10);
    }
}

#[test]
fn leaving_out_small_subspaces_stays_within_the_stated_bound() {
    let grid = RegularGrid::from_function(10, analytic::blobs).unwrap();
    let full_work: u64;
    {
        let (o, d) = ([2.1, 1.5, 2.6], [-0.6, -0.45, -0.66]);
        let (enter, leave) = clip(o, d).unwrap();
        let mut walk = grid.ray_segments(o, d, enter, leave);
        walk.by_ref().for_each(drop);
        full_work = walk.work();
    }
    let mut random = Random(17);
    // Per-subspace maxima bound the whole cube, so little goes at 1e-4.
    for tolerance in [1e-4, 1e-3, 1e-2] {
        let tables = grid.ray_tables(tolerance);
        assert!(tables.error_bound() <= tolerance);
        assert!(tables.kept_subspaces() < grid.subspaces().len());
        for _ in 0..20 {
            let (o, d) = random_ray(&mut random);
            let Some((enter, leave)) = clip(o, d) else {
                continue;
            };
            for segment in grid.ray_segments_with(&tables, o, d, enter, leave) {
                for t in [0.0, 0.5, 1.0] {
                    let u = t * segment.length;
                    let s = segment.start + u;
                    let x = std::array::from_fn(|j| (o[j] + s * d[j]).clamp(0.0, 1.0));
                    let error = (segment.value_at(u) - grid.evaluate(x)).abs();
                    assert!(
                        error <= tables.error_bound() + 1e-12,
                        "tolerance {tolerance}: error {error} above bound {}",
                        tables.error_bound()
                    );
                }
            }
        }
        // The same ray as above costs less.
        let (o, d) = ([2.1, 1.5, 2.6], [-0.6, -0.45, -0.66]);
        let (enter, leave) = clip(o, d).unwrap();
        let mut walk = grid.ray_segments_with(&tables, o, d, enter, leave);
        walk.by_ref().for_each(drop);
        assert!(walk.work() < full_work, "tolerance {tolerance}");
    }
    // A smooth field needs fewer fine levels at a loose tolerance.
    assert!(grid
        .ray_tables(1e-2)
        .finest_levels()
        .iter()
        .any(|&l| l < 10));
}

#[test]
fn a_zero_field_keeps_no_subspace_and_walks_as_one_zero_segment() {
    let grid = RegularGrid::new(6).unwrap();
    let tables = grid.ray_tables(0.0);
    assert_eq!(tables.kept_subspaces(), 0);
    assert_eq!(tables.error_bound(), 0.0);
    let segments: Vec<Segment> = grid
        .ray_segments_with(&tables, [-1.0, 0.3, 0.4], [1.0, 0.0, 0.0], 1.0, 2.0)
        .collect();
    assert_eq!(segments.len(), 1);
    assert_eq!(segments[0].cubic, [0.0; 4]);
    assert_eq!(segments[0].length, 1.0);
}

/// A smooth field that is far from zero on the whole boundary, so that the
/// boundary functions of linearBoundary and modlinear carry weight.
pub(crate) fn tilted(x: [f64; 3]) -> f64 {
    1.0 + 0.5 * x[0] - 0.3 * x[1] * x[2] + 0.2 * (4.0 * x[2]).sin() + 0.5 * analytic::blobs(x)
}

/// The other two bases walk exactly too: 12 000 random rays per basis over
/// levels 1 to 14 on a field with large boundary values, the kinked Genz
/// function and Marschner-Lobb (values within [0, 2]; the 1e-10 tolerance
/// of the check is relative to that range), and the hard rays of the
/// linear basis.
#[test]
fn boundary_and_modified_bases_walk_exactly_on_random_and_hard_rays() {
    const RAYS: [(u32, usize); 12] = [
        (1, 2000),
        (2, 2000),
        (3, 2000),
        (4, 2000),
        (5, 1500),
        (6, 1500),
        (7, 600),
        (8, 300),
        (9, 60),
        (10, 30),
        (12, 6),
        (14, 4),
    ];
    let fields: [fn([f64; 3]) -> f64; 3] =
        [tilted, analytic::genz_continuous, analytic::marschner_lobb];
    std::thread::scope(|scope| {
        for basis in [Basis::LinearBoundary, Basis::ModLinear] {
            scope.spawn(move || {
                let mut random = Random(7 + basis.code() as u64);
                for (level, rays) in RAYS {
                    let field = fields[level as usize % 3];
                    let grid = RegularGrid::sample(basis, level, field, |_, _| {}).unwrap();
                    for _ in 0..rays {
                        let (o, d) = random_ray(&mut random);
                        check_ray_by_quadrature(&grid, o, d);
                    }
                }
                let grid = RegularGrid::sample(basis, 6, tilted, |_, _| {}).unwrap();
                for (o, d) in HARD_RAYS {
                    check_ray(&grid, o, d, 2.0, 1e-12);
                }
            });
        }
    });
}

/// Adaptive grids walk exactly: every basis refined to a tolerance from
/// level 2 (the kinked Genz function, finest levels 9 to 13) and a grid
/// refined to level 13 along x only, 50 random rays each (a ray crosses up
/// to 3 x 2^13 planes, each segment checked at 7 points), against
/// pointwise evaluation and quadrature (1e-10); and a walk that leaves out
/// small subspaces stays within its bound.
#[test]
fn adaptive_grids_walk_exactly() {
    let kink = |x: [f64; 3]| (x[0] - 1.0 / 3.0).abs() + 0.25 * x[1] - 0.5 * x[2];
    // The interior basis refines without end next to a boundary where the
    // field is not 0, so it gets a field that vanishes there.
    let vanishing = |x: [f64; 3]| {
        let bump: f64 = x.iter().map(|c| (std::f64::consts::PI * c).sin()).product();
        bump * analytic::genz_continuous(x)
    };
    let mut cases: Vec<AdaptiveGrid> = [
        (Basis::Linear, vanishing as fn([f64; 3]) -> f64),
        (Basis::LinearBoundary, analytic::genz_continuous),
        (Basis::ModLinear, analytic::genz_continuous),
    ]
    .into_iter()
    .map(|(basis, f)| {
        let grid = AdaptiveGrid::refine_to_tolerance(basis, 2, f, 3e-3, 100_000)
            .unwrap()
            .0;
        assert!(
            (7..=13).contains(&grid.finest_level()),
            "{basis}: {}",
            grid.finest_level()
        );
        grid
    })
    .collect();
    let one_way =
        AdaptiveGrid::refine_to_tolerance(Basis::LinearBoundary, 2, kink, 1e-4, 100_000).unwrap();
    assert_eq!(one_way.0.finest_level(), 13);
    cases.push(one_way.0);
    const RAYS: usize = 50;
    for grid in cases {
        let mut random = Random(99);
        let tables = grid.ray_tables(0.0);
        let walked = Adaptive(grid, tables);
        for _ in 0..RAYS {
            let (o, d) = random_ray(&mut random);
            check_ray_by_quadrature(&walked, o, d);
        }
        let Adaptive(grid, _) = walked;
        let tables = grid.ray_tables(1e-2);
        assert!(tables.kept_subspaces() < grid.num_subspaces());
        for _ in 0..RAYS {
            let (o, d) = random_ray(&mut random);
            let Some((enter, leave)) = clip(o, d) else {
                continue;
            };
            for segment in grid.ray_segments_with(&tables, o, d, enter, leave) {
                let x = std::array::from_fn(|j| (o[j] + segment.start * d[j]).clamp(0.0, 1.0));
                let error = (segment.value_at(0.0) - grid.evaluate(x)).abs();
                assert!(
                    error <= tables.error_bound() + 1e-12,
                    "{error} > {}",
                    tables.error_bound()
                );
            }
        }
    }
}
