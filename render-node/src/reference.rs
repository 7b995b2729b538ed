//! An independent reference for the X-ray integral and the maximum along a
//! ray, built from pointwise evaluation only ([`Grid::evaluate`]), never
//! from the exact walk (`sparse_grid::ray`) that it is there to check.
//!
//! Along `x(s) = o + s d` every basis function of a piecewise-linear sparse
//! grid is a product of three functions, each linear in `s` between two
//! crossings of the dyadic planes `x_j = k 2^-n` (`n` the finest level
//! along any dimension: [`Grid::level`], which is a regular grid's level or
//! an adaptive grid's finest level). So between consecutive crossings, the
//! *pieces* ([`pieces`]), the interpolant is a cubic in `s`. A volume's
//! voxels are trilinear between the planes of voxel centres, so their
//! pieces end there, and their values come from
//! `sparse_grid::volume::Volume::sample`. Here:
//!
//! - **X-ray** ([`xray_reference`]): 3-point Gauss-Legendre quadrature on
//!   each piece (exact for polynomials of degree 5), in f64, the pieces'
//!   integrals summed with Neumaier's compensated summation. The only errors
//!   are the rounding of the evaluations and of where the crossings are.
//! - **MIP** ([`mip_reference`]): on each piece, the cubic through the
//!   values at its ends and at its thirds, its critical points inside the
//!   piece from the cubic's coefficients, and the interpolant evaluated
//!   there; the maximum of all those values over every piece.
//!
//! This costs about three evaluations per piece, like sampling at a third
//! of the finest cell, and is meant for measuring errors
//! (`render-node accuracy`), not for rendering.

use crate::camera::{GridCoordinates, Ray};
use crate::model::{Field, Model};
use crate::shading::Mode;

/// The ray parameters in `[enter, leave]` where the interpolant can bend:
/// `enter`, every crossing of a plane where it may (a sparse grid's dyadic
/// planes `x_j = k 2^-n` of its finest level; a volume's planes of voxel
/// centres `x_j = (k + 1/2) / n_j`) strictly inside, and `leave`,
/// ascending, without repeats. `ray` is in grid coordinates. Empty for an
/// empty or inverted interval.
pub fn pieces(model: &Model, ray: &Ray, enter: f64, leave: f64) -> Vec<f64> {
    // Also empty for NaN bounds.
    if leave.partial_cmp(&enter) != Some(std::cmp::Ordering::Greater) {
        return Vec::new();
    }
    // Planes `(k + offset) / cells` for `k` in `0..=last`, per axis.
    let planes: [(f64, f64, i64); 3] = match &model.field {
        Field::Sparse(sparse) => {
            let cells = (1u64 << sparse.grid.level().min(62)) as f64;
            [(cells, 0.0, cells as i64); 3]
        }
        Field::Voxels(voxels) => voxels.volume().dims.map(|n| (n as f64, 0.5, n as i64 - 1)),
    };
    let mut breaks = vec![enter, leave];
    for (j, (cells, offset, last)) in planes.into_iter().enumerate() {
        let (o, d) = (ray.origin[j], ray.direction[j]);
        if d == 0.0 {
            // Parallel to the planes of this dimension (perhaps in one).
            continue;
        }
        let (a, b) = (o + enter * d, o + leave * d);
        let first = (a.min(b) * cells - offset).ceil().max(0.0) as i64;
        let last = ((a.max(b) * cells - offset).floor() as i64).min(last);
        for k in first..=last {
            let s = ((k as f64 + offset) / cells - o) / d;
            if s > enter && s < leave {
                breaks.push(s);
            }
        }
    }
    breaks.sort_unstable_by(f64::total_cmp);
    breaks.dedup();
    breaks
}

/// The X-ray integral `int f(o + s d) ds` over `[enter, leave]` (`ray` in
/// grid coordinates, `s` its parameter; `[enter, leave]` inside the unit
/// cube), by 3-point Gauss-Legendre quadrature of pointwise values on every
/// piece ([`pieces`]). 0 for an empty interval.
pub fn xray_reference(model: &Model, ray: &Ray, enter: f64, leave: f64) -> f64 {
    xray(model, ray, enter, leave).value
}

/// The maximum of `f(o + s d)` over `[enter, leave]` (`ray` in grid
/// coordinates): per piece ([`pieces`]) the cubic through the values at
/// `a + k (b - a) / 3`, `k = 0..=3`, and the interpolant at the cubic's
/// critical points inside the piece; the largest of all these values.
/// `f64::MIN` for an empty interval (as the exact walk's fold).
pub fn mip_reference(model: &Model, ray: &Ray, enter: f64, leave: f64) -> f64 {
    mip(model, ray, enter, leave).value
}

/// A reference value and what it cost.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Referenced {
    pub value: f64,
    /// Pointwise evaluations of the grid.
    pub evaluations: u64,
}

/// What a world ray shows in `mode` by the reference: the X-ray integral or
/// the maximum over the part of the ray inside the grid's cube (the
/// parameter is world distance, as in `Shading::trace`), 0 for a ray that
/// misses; `None` for the composite modes, which have no reference here.
pub fn trace_reference(model: &Model, mode: Mode, world_ray: &Ray) -> Option<Referenced> {
    let ray = model.world.to_grid(world_ray);
    let clipped = ray.clip_to_unit_cube();
    match (mode, clipped) {
        (Mode::Volume | Mode::Iso, _) => None,
        (_, None) => Some(Referenced {
            value: 0.0,
            evaluations: 0,
        }),
        (Mode::Xray, Some((enter, leave))) => Some(xray(model, &ray, enter, leave)),
        (Mode::Mip, Some((enter, leave))) => Some(mip(model, &ray, enter, leave)),
    }
}

fn xray(model: &Model, ray: &Ray, enter: f64, leave: f64) -> Referenced {
    // Nodes and weights on [-1, 1].
    const NODE: f64 = 0.774_596_669_241_483_4; // sqrt(3/5)
    const OUTER: f64 = 5.0 / 9.0;
    const INNER: f64 = 8.0 / 9.0;
    let breaks = pieces(model, ray, enter, leave);
    let f = |s: f64| value(model, ray, s);
    let mut sum = Compensated::default();
    for piece in breaks.windows(2) {
        let (a, b) = (piece[0], piece[1]);
        let (middle, half) = (0.5 * (a + b), 0.5 * (b - a));
        let quadrature =
            OUTER * f(middle - half * NODE) + INNER * f(middle) + OUTER * f(middle + half * NODE);
        sum.add(half * quadrature);
    }
    Referenced {
        value: sum.total(),
        evaluations: 3 * breaks.len().saturating_sub(1) as u64,
    }
}

fn mip(model: &Model, ray: &Ray, enter: f64, leave: f64) -> Referenced {
    let breaks = pieces(model, ray, enter, leave);
    let f = |s: f64| value(model, ray, s);
    let Some(&first) = breaks.first() else {
        return Referenced {
            value: f64::MIN,
            evaluations: 0,
        };
    };
    let mut left = f(first);
    let (mut max, mut evaluations) = (left, 1);
    for piece in breaks.windows(2) {
        let (a, b) = (piece[0], piece[1]);
        let third = (b - a) / 3.0;
        let at = |t: f64| a + t * third;
        let values = [left, f(at(1.0)), f(at(2.0)), f(b)];
        evaluations += 3;
        for t in critical_points(cubic_through(values)) {
            max = max.max(f(at(t)));
            evaluations += 1;
        }
        max = max.max(values[1]).max(values[2]).max(values[3]);
        left = values[3];
    }
    Referenced {
        value: max,
        evaluations,
    }
}

/// The interpolant at parameter `s` of `ray`, the point clamped into the
/// unit cube (the ends of a clipped ray can fall a rounding error outside):
/// [`Grid::evaluate`], or of voxels [`sparse_grid::volume::Volume::sample`]
/// (not the lattice code the walk uses).
fn value(model: &Model, ray: &Ray, s: f64) -> f64 {
    let x = ray.at(s).to_array().map(|c| c.clamp(0.0, 1.0));
    match &model.field {
        Field::Sparse(sparse) => sparse.grid.evaluate(x),
        Field::Voxels(voxels) => voxels.volume().sample(x),
    }
}

/// Coefficients `c` of `p(t) = c0 + c1 t + c2 t^2 + c3 t^3` with
/// `p(k) = values[k]`, `k = 0..=3` (Newton's forward differences).
fn cubic_through(values: [f64; 4]) -> [f64; 4] {
    let [f0, f1, f2, f3] = values;
    let d1 = f1 - f0;
    let d2 = f2 - 2.0 * f1 + f0;
    let d3 = f3 - 3.0 * f2 + 3.0 * f1 - f0;
    // f0 + d1 t + d2 t (t - 1) / 2 + d3 t (t - 1) (t - 2) / 6.
    [f0, d1 - d2 / 2.0 + d3 / 3.0, (d2 - d3) / 2.0, d3 / 6.0]
}

/// The roots of `p'` strictly inside `(0, 3)` for the cubic `p` with
/// coefficients `c` (none, one or two; a constant or linear `p` has none).
fn critical_points(c: [f64; 4]) -> impl Iterator<Item = f64> {
    // Scaled to the largest coefficient, so that `b^2` neither overflows
    // nor underflows for data near 1e300 or 1e-300 (the roots stay).
    let largest = c[1..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let c = c.map(|v| if largest > 0.0 { v / largest } else { v });
    let (a, b, q) = (3.0 * c[3], 2.0 * c[2], c[1]);
    let roots = if a == 0.0 {
        [if b == 0.0 { f64::NAN } else { -q / b }, f64::NAN]
    } else {
        let discriminant = b * b - 4.0 * a * q;
        if discriminant < 0.0 {
            [f64::NAN; 2]
        } else {
            // Without cancellation: q / r and r / a with r the larger root
            // numerator.
            let r = -0.5 * (b + b.signum() * discriminant.sqrt());
            if r == 0.0 {
                [0.0, f64::NAN]
            } else {
                [r / a, q / r]
            }
        }
    };
    roots.into_iter().filter(|&t| t > 0.0 && t < 3.0)
}

/// Neumaier's compensated sum.
#[derive(Clone, Copy, Debug, Default)]
struct Compensated {
    sum: f64,
    compensation: f64,
}

impl Compensated {
    fn add(&mut self, x: f64) {
        let t = self.sum + x;
        self.compensation += if self.sum.abs() >= x.abs() {
            (self.sum - t) + x
        } else {
            (x - t) + self.sum
        };
        self.sum = t;
    }

    fn total(&self) -> f64 {
        self.sum + self.compensation
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shading::{Method, Shading, Trace};
    use glam::DVec3;
    use sparse_grid::{AdaptiveGrid, Basis, RegularGrid};

    fn shading(mode: Mode) -> Shading {
        Shading {
            mode,
            method: Method::Exact,
            step: 1.0 / 256.0,
            exposure: 1.0,
            saturation: 1.0,
            ..Shading::default()
        }
    }

    fn ray(origin: [f64; 3], towards: [f64; 3]) -> Ray {
        let origin = DVec3::from_array(origin);
        Ray {
            origin,
            direction: (DVec3::from_array(towards) - origin).normalize(),
        }
    }

    /// Rays of every kind the walk must get right: oblique ones from far
    /// away, axis-aligned ones lying exactly in dyadic planes (also in
    /// faces and edges of the cube), rays through corners of the cube and
    /// of grid cells, rays starting inside, and one that misses.
    fn rays() -> Vec<Ray> {
        let mut rays = vec![
            ray([2.1, 1.5, 2.6], [0.45, 0.45, 0.45]),
            ray([-1.3, 0.2, 0.7], [1.0, 0.6, 0.35]),
            ray([0.3, -2.0, -1.5], [0.6, 0.9, 1.0]),
            // Axis-aligned in the planes x = 1/2, y = 1/4 (and 3/8, 5/8).
            ray([0.5, 0.25, -1.0], [0.5, 0.25, 0.0]),
            ray([-1.0, 0.375, 0.625], [0.0, 0.375, 0.625]),
            ray([0.5, 2.0, 0.5], [0.5, 0.0, 0.5]),
            // Along an edge and in a face of the cube.
            ray([0.0, 0.0, -1.0], [0.0, 0.0, 0.0]),
            ray([1.0, -1.0, 0.5], [1.0, 0.0, 0.5]),
            // Through corners: the cube's diagonal, and across cell corners.
            ray([-1.0, -1.0, -1.0], [0.0, 0.0, 0.0]),
            ray([1.5, 1.5, -0.5], [1.0, 1.0, 0.0]),
            ray([0.25, 0.5, -1.0], [0.75, 1.0, 1.0]),
            // Starting inside: at the centre, on a plane, at a cell corner.
            ray([0.5, 0.5, 0.5], [0.9, 0.2, 0.7]),
            ray([0.3, 0.125, 0.6], [0.3, 0.9, 0.1]),
            ray([0.25, 0.75, 0.5], [1.0, 0.0, 0.0]),
            // Misses.
            ray([2.0, 2.0, 2.0], [3.0, 2.0, 2.0]),
        ];
        // A fan of oblique rays from one eye.
        for k in 0..6 {
            let t = k as f64 / 5.0;
            rays.push(ray([1.8, -1.1, 2.3], [t, 0.35 + 0.3 * t, 0.8 - 0.6 * t]));
        }
        rays
    }

    /// The value range of the grid's interpolant at its points.
    fn value_range(model: &Model) -> f64 {
        let facts = model.facts(String::new());
        (facts.value_range[1] - facts.value_range[0]).max(f64::MIN_POSITIVE)
    }

    /// The reference agrees with the exact walk on every ray, to 1e-12 of
    /// the value range (times the chord for the integral).
    fn agrees_with_the_walk(model: &Model) {
        let range = value_range(model);
        for ray in rays() {
            let chord = model
                .world
                .to_grid(&ray)
                .clip_to_unit_cube()
                .map_or(0.0, |(a, b)| b - a);
            for (mode, scale) in [(Mode::Xray, range * chord), (Mode::Mip, range)] {
                let walk = shading(mode).trace(model, &ray).value;
                let reference = trace_reference(model, mode, &ray).unwrap().value;
                assert!(
                    (walk - reference).abs() <= 1e-12 * scale,
                    "{mode:?} {ray:?}: walk {walk}, reference {reference}"
                );
            }
        }
    }

    #[test]
    fn the_reference_agrees_with_the_exact_walk_on_regular_grids() {
        for basis in [Basis::Linear, Basis::LinearBoundary, Basis::ModLinear] {
            let grid = RegularGrid::sample(basis, 5, sparse_grid::analytic::blobs, |_, _| {});
            agrees_with_the_walk(&Model::exact(grid.unwrap()));
        }
        let grid = RegularGrid::from_function(6, sparse_grid::analytic::marschner_lobb).unwrap();
        let mut model = Model::exact(grid);
        agrees_with_the_walk(&model);
        // A world box that is not the unit cube: the parameter stays world
        // distance.
        model.world = crate::camera::WorldBox {
            min: [-0.5, 0.0, 0.25],
            max: [1.5, 0.5, 1.0],
        };
        agrees_with_the_walk(&model);
    }

    #[test]
    fn the_reference_agrees_with_the_exact_walk_on_adaptive_grids() {
        let (refined, _) = AdaptiveGrid::refine_to_tolerance(
            Basis::ModLinear,
            2,
            sparse_grid::analytic::genz_continuous,
            1e-2,
            100_000,
        )
        .unwrap();
        assert!(refined.finest_level() > 5, "{}", refined.finest_level());
        agrees_with_the_walk(&Model::exact(refined));
        let (refined, _) = AdaptiveGrid::refine_to_tolerance(
            Basis::LinearBoundary,
            2,
            sparse_grid::analytic::blobs,
            1e-2,
            100_000,
        )
        .unwrap();
        agrees_with_the_walk(&Model::exact(refined));
    }

    /// The single level-1 hat `h(x) h(y) h(z)`, `h(t) = 1 - |2t - 1|`.
    fn hat() -> Model {
        let grid = RegularGrid::from_function(1, |x| {
            x.iter().map(|&c| 1.0 - (2.0 * c - 1.0).abs()).product()
        });
        Model::exact(grid.unwrap())
    }

    /// `int_a^b prod_j (p_j + q_j s) ds`, expanded into a cubic in
    /// `u = s - a` (so that nothing cancels for a far origin).
    fn product_integral(p: [f64; 3], q: [f64; 3], a: f64, b: f64) -> f64 {
        let p = [0, 1, 2].map(|j| p[j] + q[j] * a);
        let c = [
            p[0] * p[1] * p[2],
            q[0] * p[1] * p[2] + p[0] * q[1] * p[2] + p[0] * p[1] * q[2],
            p[0] * q[1] * q[2] + q[0] * p[1] * q[2] + q[0] * q[1] * p[2],
            q[0] * q[1] * q[2],
        ];
        let h = b - a;
        h * (c[0] + h * (c[1] / 2.0 + h * (c[2] / 3.0 + h * c[3] / 4.0)))
    }

    /// The hat's integral along `ray` in closed form: split where the ray
    /// crosses the three planes `x_j = 1/2`, each factor is `2 x_j` or
    /// `2 - 2 x_j` in between, a linear function of `s`.
    fn hat_integral(ray: &Ray) -> f64 {
        let (enter, leave) = ray.clip_to_unit_cube().unwrap();
        let (o, d) = (ray.origin.to_array(), ray.direction.to_array());
        let mut breaks = vec![enter, leave];
        for j in 0..3 {
            let s = (0.5 - o[j]) / d[j];
            if d[j] != 0.0 && s > enter && s < leave {
                breaks.push(s);
            }
        }
        breaks.sort_by(f64::total_cmp);
        breaks
            .windows(2)
            .map(|w| {
                let middle = ray.at(0.5 * (w[0] + w[1]));
                let (mut p, mut q) = ([0.0; 3], [0.0; 3]);
                for j in 0..3 {
                    (p[j], q[j]) = if middle[j] < 0.5 {
                        (2.0 * o[j], 2.0 * d[j])
                    } else {
                        (2.0 - 2.0 * o[j], -2.0 * d[j])
                    };
                }
                product_integral(p, q, w[0], w[1])
            })
            .sum()
    }

    #[test]
    fn the_reference_integrates_a_hat_in_closed_form() {
        let model = hat();
        // The cube's diagonal: chord sqrt(3), h(t)^3 integrates to 1/4 over
        // t in [0, 1], the maximum 1 at the centre.
        let diagonal = ray([-1.0, -1.0, -1.0], [0.0, 0.0, 0.0]);
        let xray = trace_reference(&model, Mode::Xray, &diagonal)
            .unwrap()
            .value;
        assert!((xray - 3f64.sqrt() / 4.0).abs() < 1e-15, "{xray}");
        let mip = trace_reference(&model, Mode::Mip, &diagonal).unwrap().value;
        assert!((mip - 1.0).abs() < 1e-15, "{mip}");
        // Along z through the peak: the hat's area, 1/2.
        let axis = ray([0.5, 0.5, -1.0], [0.5, 0.5, 0.0]);
        let xray = trace_reference(&model, Mode::Xray, &axis).unwrap().value;
        assert!((xray - 0.5).abs() < 1e-15, "{xray}");
        // Oblique rays, with kinks at three different places.
        for ray in rays()
            .into_iter()
            .filter(|r| r.clip_to_unit_cube().is_some())
        {
            let reference = trace_reference(&model, Mode::Xray, &ray).unwrap().value;
            let exact = hat_integral(&ray);
            assert!(
                (reference - exact).abs() < 1e-14,
                "{ray:?}: {reference} against {exact}"
            );
        }
        // The test has teeth: Gauss-Legendre over the whole chord, not split
        // at the kinks, misses by far more.
        let oblique = ray([-1.3, 0.2, 0.7], [1.0, 0.6, 0.35]);
        let (enter, leave) = oblique.clip_to_unit_cube().unwrap();
        let unsplit = {
            let (middle, half) = (0.5 * (enter + leave), 0.5 * (leave - enter));
            let node = 0.6f64.sqrt();
            let f = |s: f64| value(&model, &oblique, s);
            half * (5.0 * f(middle - half * node) + 8.0 * f(middle) + 5.0 * f(middle + half * node))
                / 9.0
        };
        assert!((unsplit - hat_integral(&oblique)).abs() > 1e-3, "{unsplit}");
    }

    #[test]
    fn the_reference_maximum_of_a_hat_is_where_the_closed_form_puts_it() {
        let model = hat();
        // Along x at height y = 0.3, z = 0.6: 0.6 * 0.8 * h(x), maximum 0.48
        // at the kink x = 1/2.
        let along = ray([-1.0, 0.3, 0.6], [0.0, 0.3, 0.6]);
        let max = trace_reference(&model, Mode::Mip, &along).unwrap().value;
        assert!((max - 0.48).abs() < 1e-15, "{max}");
        // Inside the cell [1/2, 1] x [0, 1/2] x [0, 1/2] along
        // (t, t, 0.25) - the ray x = 0.5 + t, y = t, z = 0.25: the field is
        // (1 - 2t) (2t) (0.5), a parabola with its top 1/8 at t = 1/4,
        // inside the one piece (not at a break).
        let inside = Ray {
            origin: DVec3::new(0.5, 0.0, 0.25),
            direction: DVec3::new(1.0, 1.0, 0.0),
        };
        let max = mip_reference(&model, &inside, 0.0, 0.5);
        assert!((max - 0.125).abs() < 1e-15, "{max}");
    }

    /// Dense sampling (64 points per piece) never exceeds the reference
    /// maximum by more than 1e-12 of the value range.
    #[test]
    fn no_dense_sample_exceeds_the_reference_maximum() {
        let grid = RegularGrid::from_function(5, sparse_grid::analytic::marschner_lobb).unwrap();
        let (adaptive, _) = AdaptiveGrid::refine_to_tolerance(
            Basis::LinearBoundary,
            2,
            sparse_grid::analytic::genz_product_peak,
            1e-2,
            100_000,
        )
        .unwrap();
        for model in [Model::exact(grid), Model::exact(adaptive)] {
            let range = value_range(&model);
            for world_ray in rays().into_iter().step_by(3) {
                let ray = model.world.to_grid(&world_ray);
                let Some((enter, leave)) = ray.clip_to_unit_cube() else {
                    continue;
                };
                let max = mip_reference(&model, &ray, enter, leave);
                for w in pieces(&model, &ray, enter, leave).windows(2) {
                    for k in 0..=64 {
                        let s = w[0] + (w[1] - w[0]) * k as f64 / 64.0;
                        let v = value(&model, &ray, s);
                        assert!(v <= max + 1e-12 * range, "{world_ray:?}: {v} over {max}");
                    }
                }
            }
        }
    }

    #[test]
    fn pieces_split_at_every_finest_plane_and_only_there() {
        let grid = Model::exact(RegularGrid::new(3).unwrap());
        // Along x from inside: planes k/8 for k = 2..=7 strictly inside
        // (0.25 is the start itself), and the cube's face at 1.
        let along = Ray {
            origin: DVec3::new(0.25, 0.5, 0.5),
            direction: DVec3::X,
        };
        let expected: Vec<f64> = (2..=8).map(|k| k as f64 / 8.0 - 0.25).collect();
        assert_eq!(pieces(&grid, &along, 0.0, 0.75), expected);
        // A diagonal crosses the planes of all three dimensions at once.
        let diagonal = Ray {
            origin: DVec3::ZERO,
            direction: DVec3::ONE,
        };
        let expected: Vec<f64> = (0..=8).map(|k| k as f64 / 8.0).collect();
        assert_eq!(pieces(&grid, &diagonal, 0.0, 1.0), expected);
        assert!(pieces(&grid, &diagonal, 0.5, 0.5).is_empty());
        assert!(pieces(&grid, &diagonal, f64::NAN, 1.0).is_empty());
    }
}
