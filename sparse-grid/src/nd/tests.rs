//! d-dimensional grids against the 3D ones (validated against SG++), the
//! interpolation property, exactly representable functions, and the
//! reductions against pointwise evaluation and quadrature.
//!
//! Tolerances: relative to the data's value range, 1e-12 (a few hundred
//! subspaces of rounding) unless a test says otherwise.

use super::*;
use crate::{AdaptiveGrid, RegularGrid};

/// A reproducible stream of uniform numbers in [0, 1).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    fn point(&mut self, dim: usize) -> Vec<f64> {
        (0..dim).map(|_| self.next()).collect()
    }
}

fn smooth(x: &[f64]) -> f64 {
    (x.iter().enumerate())
        .map(|(j, &c)| ((j + 1) as f64 * c + 0.3).sin())
        .sum::<f64>()
        + 1.0
}

fn assert_close(got: f64, want: f64, scale: f64, what: &str) {
    assert!(
        (got - want).abs() <= 1e-12 * scale,
        "{what}: {got} against {want} (difference {:e})",
        (got - want).abs()
    );
}

#[test]
fn point_counts_are_the_3d_ones_and_grids_hold_them() {
    for basis in Basis::ALL {
        for level in 1..=12 {
            assert_eq!(
                regular_point_count(3, basis, level),
                RegularGrid::points_at_level(basis, level).unwrap() as u128,
                "{basis} level {level}"
            );
        }
        for (dim, level) in [(2, 6), (4, 4), (6, 3), (10, 2)] {
            let grid = NdGrid::regular(dim, basis, level).unwrap();
            assert_eq!(
                grid.num_points() as u128,
                regular_point_count(dim, basis, level)
            );
            assert_eq!(grid.regular_level(), Some(level));
        }
    }
    // The closed form for linear: sum over k < n of 2^k C(d - 1 + k, d - 1).
    let binomial = |n: u128, k: u128| (1..=k).fold(1u128, |acc, j| acc * (n + 1 - j) / j);
    for (dim, level) in [(4usize, 4u32), (6, 5), (10, 3), (10, 6)] {
        let closed: u128 = (0..level as u128)
            .map(|k| (1u128 << k) * binomial(dim as u128 - 1 + k, dim as u128 - 1))
            .sum();
        assert_eq!(
            regular_point_count(dim, Basis::Linear, level),
            closed,
            "d={dim} n={level}"
        );
    }
}

#[test]
fn in_three_dimensions_it_is_the_3d_grid() {
    let f3 = |x: [f64; 3]| smooth(&x);
    let mut random = Lcg(7);
    for basis in Basis::ALL {
        let nd = NdGrid::regular(3, basis, 5)
            .unwrap()
            .sample(smooth)
            .unwrap();
        let three = RegularGrid::sample(basis, 5, f3, |_, _| {}).unwrap();
        let mut points: Vec<Vec<f64>> = (0..500).map(|_| random.point(3)).collect();
        points.extend([
            vec![0.0; 3],
            vec![1.0; 3],
            vec![0.5, 0.25, 1.0],
            vec![1.0 / 32.0, 0.0, 0.75],
        ]);
        for x in points {
            let want = three.evaluate([x[0], x[1], x[2]]);
            assert_close(
                nd.evaluate(&x).unwrap(),
                want,
                4.0,
                &format!("{basis} at {x:?}"),
            );
        }
        // Adaptive: the same surpluses as the 3D adaptive grid's.
        let (refined, _) = NdGrid::refine_to_tolerance(3, basis, 2, smooth, 1e-3, 5000).unwrap();
        let points: Vec<crate::GridPoint> = (refined.points().iter())
            .map(|p| crate::GridPoint {
                level: [p.level[0], p.level[1], p.level[2]],
                index: [p.index[0], p.index[1], p.index[2]],
            })
            .collect();
        let three = AdaptiveGrid::from_points(basis, &points, refined.coefficients()).unwrap();
        for _ in 0..200 {
            let x = random.point(3);
            let want = three.evaluate([x[0], x[1], x[2]]);
            assert_close(
                refined.evaluate(&x).unwrap(),
                want,
                4.0,
                &format!("{basis} adaptive"),
            );
        }
    }
}

#[test]
fn grid_points_are_reproduced_in_every_dimension() {
    for basis in Basis::ALL {
        // linearBoundary has 3^d subspaces at level 1 alone: 10D at level 1.
        let ten = if basis == Basis::LinearBoundary { 1 } else { 3 };
        for (dim, level) in [(2, 7), (4, 4), (6, 3), (10, ten)] {
            let grid = NdGrid::regular(dim, basis, level)
                .unwrap()
                .sample(smooth)
                .unwrap();
            let mut back = grid.clone();
            back.dehierarchize();
            let stride = (grid.num_points() / 300).max(1);
            for (k, (point, &value)) in grid.points().iter().zip(back.coefficients()).enumerate() {
                let x = point.coordinates(dim);
                let scale = dim as f64 + 1.0;
                assert_close(
                    value,
                    smooth(&x),
                    scale,
                    &format!("{basis} d={dim} round trip"),
                );
                if k % stride == 0 {
                    assert_close(
                        grid.evaluate(&x).unwrap(),
                        smooth(&x),
                        scale,
                        "at a grid point",
                    );
                }
            }
        }
    }
}

#[test]
fn functions_in_the_space_are_reproduced_everywhere() {
    let mut random = Lcg(11);
    // linearBoundary holds every multilinear function.
    let multilinear = |x: &[f64]| -> f64 {
        (x.iter().enumerate())
            .map(|(j, &c)| 1.0 + (j as f64 - 2.0) * c)
            .product()
    };
    let grid = NdGrid::regular(6, Basis::LinearBoundary, 2)
        .unwrap()
        .sample(multilinear)
        .unwrap();
    // linear and modlinear hold the level-1 function of every dimension.
    let hat = |x: &[f64]| -> f64 { x.iter().map(|&c| 1.0 - (2.0 * c - 1.0).abs()).product() };
    let hats = NdGrid::regular(5, Basis::Linear, 1)
        .unwrap()
        .sample(hat)
        .unwrap();
    let constant = NdGrid::regular(7, Basis::ModLinear, 3)
        .unwrap()
        .sample(|_| 2.5)
        .unwrap();
    for _ in 0..300 {
        let x = random.point(6);
        assert_close(
            grid.evaluate(&x).unwrap(),
            multilinear(&x),
            100.0,
            "multilinear",
        );
        assert_close(
            hats.evaluate(&x[..5]).unwrap(),
            hat(&x[..5]),
            1.0,
            "level-1 hat",
        );
        let y: Vec<f64> = x.iter().chain(&x).take(7).copied().collect();
        assert_close(
            constant.evaluate(&y).unwrap(),
            2.5,
            2.5,
            "modlinear constant",
        );
    }
    assert_eq!(
        grid.evaluate(&[0.5; 5]),
        Err(NdError::Coordinates {
            dim: 5,
            expected: 6
        })
    );
    assert_eq!(grid.evaluate(&[1.5, 0.5, 0.5, 0.5, 0.5, 0.5]), Ok(0.0));
}

/// Per basis, in `dim` dimensions: a regular grid of `smooth`, an adaptive
/// one refined towards a peak, and one refined along axis 0 only (so the
/// other axes are its coarsest).
fn grids(dim: usize, level: u32) -> Vec<NdGrid> {
    let mut grids = Vec::new();
    for basis in Basis::ALL {
        grids.push(
            NdGrid::regular(dim, basis, level)
                .unwrap()
                .sample(smooth)
                .unwrap(),
        );
        let peaked = |x: &[f64]| functions::genz_gaussian(x) + smooth(x);
        let along_0 = |x: &[f64]| (-40.0 * (x[0] - 0.55).powi(2)).exp() + 0.1 * x[1];
        for f in [&peaked as &dyn Fn(&[f64]) -> f64, &along_0] {
            let (adaptive, _) = NdGrid::refine_to_tolerance(dim, basis, 1, f, 5e-2, 3000).unwrap();
            assert_eq!(adaptive.regular_level(), None, "{basis} d={dim}: refined");
            grids.push(adaptive);
        }
    }
    grids
}

/// Slice values to try on `grid`'s axes: the faces, the centre, a dyadic
/// plane of the finest level, its neighbours in floating point, and a
/// random value.
fn slice_values(grid: &NdGrid, random: &mut Lcg) -> Vec<f64> {
    let finest = (1u64 << grid.finest_level()) as f64;
    let plane = 3.0 / finest;
    vec![
        0.0,
        1.0,
        0.5,
        plane,
        plane.next_up(),
        (1.0 - plane).next_down(),
        random.next(),
    ]
}

#[test]
fn a_slice_is_the_grid_at_the_completed_point() {
    let mut random = Lcg(3);
    for dim in [4, 6] {
        for grid in grids(dim, 3) {
            for value in slice_values(&grid, &mut random) {
                // Volume axes in another order, and the coarsest ones.
                let mut axes: Vec<Axis> = vec![Axis::Slice(value); dim];
                let (x, y, z) = (dim - 1, 1, dim - 2);
                axes[x] = Axis::X;
                axes[y] = Axis::Y;
                axes[z] = Axis::Z;
                let reduction = Reduction::new(axes.clone()).unwrap();
                let reduced = grid.reduce(&reduction).unwrap();
                assert_eq!(
                    matches!(reduced, crate::Grid::Regular(_)),
                    grid.regular_level().is_some()
                );
                let scale = grid.magnitude_bound().max(1.0);
                for _ in 0..40 {
                    let v = random.point(3);
                    let mut full = vec![value; dim];
                    (full[x], full[y], full[z]) = (v[0], v[1], v[2]);
                    let want = grid.evaluate(&full).unwrap();
                    let what = format!("{} d={dim} slice at {value}", grid.basis());
                    assert_close(reduced.evaluate([v[0], v[1], v[2]]), want, scale, &what);
                }
            }
        }
    }
}

/// `f` integrated over the axes `integrated` (the others fixed at `x`) by
/// the midpoint rule on the cells of each axis's finest level: exact for a
/// function multilinear on each cell, as a sparse-grid interpolant is.
fn midpoint_quadrature(
    f: impl Fn(&[f64]) -> f64,
    x: &[f64],
    integrated: &[usize],
    finest: &[u32],
) -> f64 {
    let cells: Vec<usize> = integrated
        .iter()
        .map(|&k| 1usize << finest[k].max(1))
        .collect();
    let total: usize = cells.iter().product();
    let mut point = x.to_vec();
    let mut sum = 0.0;
    for mut cell in 0..total {
        for (&k, &n) in integrated.iter().zip(&cells) {
            point[k] = ((cell % n) as f64 + 0.5) / n as f64;
            cell /= n;
        }
        sum += f(&point);
    }
    sum / total as f64
}

#[test]
fn a_marginal_is_the_quadrature_of_the_grid() {
    let mut random = Lcg(5);
    use Axis::{Marginal, Slice, X, Y, Z};
    // One axis integrated; two; and one integrated beside a slice on a
    // dyadic plane.
    let cases: [&[Axis]; 3] = [
        &[Z, Marginal, X, Y],
        &[X, Marginal, Y, Marginal, Z],
        &[X, Slice(0.375), Y, Marginal, Z],
    ];
    for axes in cases {
        let dim = axes.len();
        let reduction = Reduction::new(axes.to_vec()).unwrap();
        let volume = reduction.volume_axes();
        let integrated: Vec<usize> = (0..dim).filter(|&k| axes[k] == Marginal).collect();
        for grid in grids(dim, 3) {
            let reduced = grid.reduce(&reduction).unwrap();
            let scale = grid.magnitude_bound().max(1.0);
            for _ in 0..4 {
                let v = random.point(3);
                let mut x: Vec<f64> = (axes.iter())
                    .map(|a| match a {
                        Slice(c) => *c,
                        _ => 0.0,
                    })
                    .collect();
                for (axis, &k) in volume.iter().enumerate() {
                    x[k] = v[axis];
                }
                let f = |p: &[f64]| grid.evaluate(p).unwrap();
                let want = midpoint_quadrature(f, &x, &integrated, &grid.finest_levels());
                let what = format!("{} {axes:?}", grid.basis());
                assert_close(reduced.evaluate([v[0], v[1], v[2]]), want, scale, &what);
            }
        }
    }
}

#[test]
fn every_axis_but_three_integrated_in_ten_dimensions() {
    let mut random = Lcg(9);
    // linearBoundary's 3^d subspaces make its 10D quadrature too slow for
    // a test: it integrates all but three of 6 axes.
    for (basis, dim) in [
        (Basis::Linear, 10),
        (Basis::ModLinear, 10),
        (Basis::LinearBoundary, 6),
    ] {
        let grid = NdGrid::regular(dim, basis, 2)
            .unwrap()
            .sample(smooth)
            .unwrap();
        let mut axes = vec![Axis::Marginal; dim];
        let volume = [2, 4, dim - 1];
        (axes[volume[0]], axes[volume[1]], axes[volume[2]]) = (Axis::X, Axis::Y, Axis::Z);
        let reduced = grid.reduce(&Reduction::new(axes).unwrap()).unwrap();
        let integrated: Vec<usize> = (0..dim).filter(|k| !volume.contains(k)).collect();
        for _ in 0..3 {
            let v = random.point(3);
            let mut x = vec![0.0; dim];
            (x[volume[0]], x[volume[1]], x[volume[2]]) = (v[0], v[1], v[2]);
            // Level 2: finest level 2, 4 cells per integrated axis.
            let f = |p: &[f64]| grid.evaluate(p).unwrap();
            let want = midpoint_quadrature(f, &x, &integrated, &grid.finest_levels());
            assert_close(
                reduced.evaluate([v[0], v[1], v[2]]),
                want,
                12.0,
                &format!("{basis}"),
            );
        }
    }
}

#[test]
fn bad_reductions_and_grids_are_named() {
    use ReductionError as E;
    let s = Axis::Slice;
    assert_eq!(
        Reduction::new(vec![Axis::X, Axis::X, Axis::Z, s(0.5)]),
        Err(E::Twice {
            name: "x",
            first: 0,
            second: 1
        })
    );
    assert_eq!(
        Reduction::new(vec![Axis::X, Axis::Y, s(0.5)]),
        Err(E::Missing("z"))
    );
    assert_eq!(
        Reduction::new(vec![Axis::X, Axis::Y, Axis::Z, s(1.5)]),
        Err(E::OutOfRange {
            axis: 3,
            value: 1.5
        })
    );
    assert!(matches!(
        Reduction::new(vec![Axis::X, Axis::Y, Axis::Z, s(f64::NAN)]),
        Err(E::NotFinite { axis: 3, .. })
    ));
    assert!(matches!(
        Reduction::new(vec![Axis::X, Axis::Y, Axis::Z, s(-0.0 - 1e-300)]),
        Err(E::OutOfRange { axis: 3, .. })
    ));
    let grid = NdGrid::regular(5, Basis::Linear, 2).unwrap();
    let four = Reduction::first_three(4, 0.5).unwrap();
    assert_eq!(
        grid.reduce(&four).unwrap_err(),
        E::Length { got: 4, dim: 5 }
    );
    for message in [
        E::Missing("z").to_string(),
        E::OutOfRange {
            axis: 3,
            value: 1.5,
        }
        .to_string(),
    ] {
        assert!(
            message.contains('z') || message.contains("axis 3"),
            "{message}"
        );
    }

    assert_eq!(
        NdGrid::regular(11, Basis::Linear, 2).unwrap_err(),
        NdError::Dimension(11)
    );
    assert_eq!(
        NdGrid::regular(1, Basis::Linear, 2).unwrap_err(),
        NdError::Dimension(1)
    );
    assert!(matches!(
        NdGrid::regular(10, Basis::LinearBoundary, 12),
        Err(NdError::TooManyPoints { .. })
    ));
    let mut orphan = NdPoint::default();
    orphan.level[..4].copy_from_slice(&[2, 1, 1, 1]);
    orphan.index[..4].copy_from_slice(&[1, 1, 1, 1]);
    assert!(matches!(
        NdGrid::from_points(4, Basis::Linear, vec![orphan], vec![1.0]),
        Err(NdError::Orphan {
            k: 0,
            dimension: 0,
            ..
        })
    ));
    assert!(matches!(
        NdGrid::from_points(4, Basis::Linear, vec![orphan], vec![]),
        Err(NdError::Count {
            points: 1,
            coefficients: 0
        })
    ));
    let mut root = orphan;
    root.level[0] = 1;
    assert!(matches!(
        NdGrid::from_points(4, Basis::Linear, vec![root, root], vec![1.0, 2.0]),
        Err(NdError::Repeated { k: 1, .. })
    ));
    assert!(matches!(
        NdGrid::from_points(4, Basis::Linear, vec![root], vec![f64::NAN]),
        Err(NdError::NonFinite { k: 0, .. })
    ));
    let mut even = root;
    even.index[2] = 2;
    assert!(matches!(
        NdGrid::from_points(4, Basis::Linear, vec![even], vec![1.0]),
        Err(NdError::Invalid { k: 0, .. })
    ));
    let mut beyond = root;
    beyond.level[4] = 1;
    assert!(matches!(
        NdGrid::from_points(4, Basis::Linear, vec![beyond], vec![1.0]),
        Err(NdError::Invalid { k: 0, .. })
    ));
    let huge = NdGrid::regular(4, Basis::Linear, 2)
        .unwrap()
        .sample(|_| 1e308)
        .unwrap();
    let marginal = Reduction::new(vec![Axis::X, Axis::Y, Axis::Z, Axis::Marginal]).unwrap();
    assert!(huge.reduce(&marginal).is_ok());
    let overflow = NdGrid::regular(4, Basis::LinearBoundary, 2).unwrap();
    let overflow = NdGrid::from_points(
        4,
        Basis::LinearBoundary,
        overflow.points().to_vec(),
        vec![f64::MAX; overflow.num_points()],
    )
    .unwrap();
    assert!(matches!(
        overflow.reduce(&marginal),
        Err(ReductionError::Overflow { .. })
    ));
}
