//! Voxels rendered exactly, in every mode, against references computed
//! here from the voxels alone ([`Volume::sample`], not the lattice code
//! the walk and the model's evaluation use): X-ray by Gauss-Legendre per
//! piece between the planes of voxel centres, found by trying every plane
//! ([`crate::reference`]); MIP as the largest per-piece cubic maximum
//! there; volume rendering by compositing the same samples' values; iso
//! hits by bisection of sign changes on a dense scan of every piece.

use super::*;
use crate::reference::{mip_reference, pieces, xray_reference};
use glam::DVec3;
use sparse_grid::volume::{SampleType, Volume, VoxelField};
use std::sync::Arc;

/// Tolerance: 1e-12 of the value range (times the chord, at most
/// `sqrt(3)`, for integrals; of the [0, 1] colour for composites).
const EXACT: f64 = 1e-12;

/// A deterministic pseudo-random number in [0, 1).
fn uniform(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

/// A volume of `dims` stored as `kind`: `scale` times integers 0..=255,
/// zero outside a ball so that whole bricks are empty.
fn ball(dims: [usize; 3], kind: SampleType, scale: f64, seed: u64) -> Volume {
    let mut state = seed;
    let values: Vec<f64> = (0..dims.iter().product::<usize>())
        .map(|v| {
            let voxel = [v % dims[0], v / dims[0] % dims[1], v / dims[0] / dims[1]];
            let r2: f64 = (0..3)
                .map(|j| ((voxel[j] as f64 + 0.5) / dims[j] as f64 - 0.5).powi(2))
                .sum();
            let value = (uniform(&mut state) * 256.0).floor() * scale;
            if r2 < 0.15 {
                value
            } else {
                0.0
            }
        })
        .collect();
    Volume::of_type(dims, &values, kind).expect("values of the type")
}

/// The volumes: four sample types, 1-voxel-thick axes, extreme ranges.
fn volumes() -> Vec<Volume> {
    vec![
        ball([21, 18, 19], SampleType::U8, 1.0, 1),
        ball([12, 9, 1], SampleType::U8, 1.0, 2),
        ball([1, 7, 13], SampleType::I16, -100.0, 3),
        ball([17, 1, 1], SampleType::F32, 0.125, 4),
        ball([16, 16, 16], SampleType::F64, 1e300 / 256.0, 5),
        ball([10, 11, 12], SampleType::F64, 1e-300, 6),
    ]
}

fn ray(origin: [f64; 3], towards: [f64; 3]) -> Ray {
    let origin = DVec3::from_array(origin);
    Ray {
        origin,
        direction: (DVec3::from_array(towards) - origin).normalize(),
    }
}

/// Rays in grid coordinates (the world box is the unit cube): on planes of
/// voxel centres (one and two of them), through centres diagonally (every
/// crossing a corner), grazing the cube's faces and edges, starting
/// inside, oblique from far away, and a fan of random ones.
fn rays(dims: [usize; 3]) -> Vec<Ray> {
    let c = |j: usize, k: usize| (k.min(dims[j] - 1) as f64 + 0.5) / dims[j] as f64;
    let mut rays = vec![
        ray([c(0, 3), -1.0, 0.3], [c(0, 3), 2.0, 0.6]),
        ray([c(0, 4), c(1, 2), -1.0], [c(0, 4), c(1, 2), 2.0]),
        ray([-1.0, c(1, 5), c(2, 5)], [0.0, c(1, 5), c(2, 5)]),
        ray([c(0, 0), c(1, 0), c(2, 0)], [c(0, 1), c(1, 1), c(2, 1)]),
        ray([-1.0, -1.0, -1.0], [0.0, 0.0, 0.0]),
        ray([0.0, 0.0, -1.0], [0.0, 0.0, 0.0]),
        ray([1.0, -1.0, 0.5], [1.0, 0.0, 0.5]),
        ray([0.5, 0.5, 0.5], [0.9, 0.2, 0.7]),
        ray([c(0, 2), 0.4, c(2, 6)], [0.3, 0.9, 0.1]),
        ray([2.1, 1.5, 2.6], [0.45, 0.45, 0.45]),
        ray([-1.3, 0.2, 0.7], [1.0, 0.6, 0.35]),
    ];
    let mut state = 99;
    for _ in 0..40 {
        let mut point = || [0; 3].map(|_| 3.0 * uniform(&mut state) - 1.0);
        rays.push(ray(point(), point()));
    }
    rays
}

fn model(volume: &Volume) -> Model {
    Model::voxels(Arc::new(VoxelField::new(volume.clone())))
}

fn range(volume: &Volume) -> f64 {
    let (low, high) = volume.value_range();
    (high - low).max(f64::MIN_POSITIVE)
}

fn shading(mode: Mode) -> Shading {
    Shading {
        mode,
        method: Method::Exact,
        exposure: 1.0,
        saturation: 0.99,
        ..Shading::default()
    }
}

#[test]
fn xray_and_mip_of_voxels_equal_the_independent_reference() {
    for volume in volumes() {
        let model = model(&volume);
        let tolerance = EXACT * range(&volume);
        for ray in rays(volume.dims) {
            let Some((enter, leave)) = ray.clip_to_unit_cube() else {
                continue;
            };
            let xray = shading(Mode::Xray).trace(&model, &ray).value;
            let reference = xray_reference(&model, &ray, enter, leave);
            assert!(
                (xray - reference).abs() <= 2.0 * tolerance,
                "{:?} {:?}: X-ray {xray} vs {reference}",
                volume.dims,
                ray
            );
            let mip = shading(Mode::Mip).trace(&model, &ray).value;
            let reference = mip_reference(&model, &ray, enter, leave);
            assert!(
                (mip - reference).abs() <= tolerance,
                "{:?} {:?}: MIP {mip} vs {reference}",
                volume.dims,
                ray
            );
        }
    }
}

/// A transfer function transparent below a third of the range (so that
/// empty bricks are skipped), then rising.
fn transfer(volume: &Volume) -> Vec<ControlPoint> {
    let (low, high) = volume.value_range();
    let at = |t: f64| low + t * (high - low);
    vec![
        ControlPoint {
            value: at(0.33),
            color: [0.2, 0.1, 0.0],
            density: 0.0,
        },
        ControlPoint {
            value: at(0.6),
            color: [0.9, 0.5, 0.2],
            density: 3.0,
        },
        ControlPoint {
            value: at(1.0),
            color: [1.0, 1.0, 0.9],
            density: 20.0,
        },
    ]
}

/// Volume rendering, with empty-space skipping, equals compositing the
/// volume's own values at the same samples, nothing skipped.
#[test]
fn volume_rendering_of_voxels_equals_compositing_the_voxels_samples() {
    for volume in volumes() {
        let model = model(&volume);
        let shading = Shading {
            step: 1.0 / 97.0,
            transfer: transfer(&volume),
            ..shading(Mode::Volume)
        };
        for ray in rays(volume.dims) {
            let Some((enter, leave)) = ray.clip_to_unit_cube() else {
                continue;
            };
            let traced = shading.trace(&model, &ray).rgba;
            let samples = Samples::new(enter, leave, shading.step);
            let mut compositor = composite::Compositor::new(shading.saturation);
            for s in samples.positions() {
                let x = ray.at(s).to_array().map(|c| c.clamp(0.0, 1.0));
                let (color, density) = transfer::at(&shading.transfer, volume.sample(x));
                compositor.add(color, 1.0 - (-density * samples.spacing).exp());
                if compositor.saturated() {
                    break;
                }
            }
            let reference = compositor.over(shading.background);
            for (a, b) in traced.iter().zip(reference) {
                assert!(
                    (a - b).abs() <= 1e-10,
                    "{:?} {ray:?}: {traced:?} vs {reference:?}",
                    volume.dims
                );
            }
        }
    }
}

/// Iso-surface hits by brute force: every piece between voxel-centre
/// planes scanned at 256 points, each sign change of `f - iso` bisected
/// to the last bit.
fn reference_hits(model: &Model, volume: &Volume, ray: &Ray, iso: f64) -> Vec<f64> {
    let (enter, leave) = ray.clip_to_unit_cube().expect("a ray that hits");
    let g = |s: f64| volume.sample(ray.at(s).to_array().map(|c| c.clamp(0.0, 1.0))) - iso;
    let mut hits = Vec::new();
    for piece in pieces(model, ray, enter, leave).windows(2) {
        let (a, b) = (piece[0], piece[1]);
        let n = 256;
        for k in 0..n {
            let (mut lo, mut hi) = (
                a + (b - a) * k as f64 / n as f64,
                a + (b - a) * (k + 1) as f64 / n as f64,
            );
            let (glo, ghi) = (g(lo), g(hi));
            if (glo >= 0.0) == (ghi >= 0.0) {
                continue;
            }
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if mid <= lo || mid >= hi {
                    break;
                }
                if (g(mid) >= 0.0) == (glo >= 0.0) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            hits.push(0.5 * (lo + hi));
        }
    }
    hits
}

/// Iso-surfaces of voxels: the exact hits are the roots found by brute
/// force (as many, each to 1e-9 of the chord: the bisection's last bit
/// and the walk's root polishing), so the opacity is the same and the
/// colour within 1e-6 (the normal turns along the chord between roots
/// 1e-9 apart).
#[test]
fn iso_surfaces_of_voxels_are_at_the_brute_force_roots() {
    for volume in volumes() {
        let model = model(&volume);
        let (low, high) = volume.value_range();
        let iso = low + 0.37 * (high - low) + 0.01 * (high - low) / 256.0;
        let surface = IsoSurface {
            value: iso,
            color: [0.8, 0.6, 0.3],
            opacity: 0.2,
        };
        let shading = Shading {
            isosurfaces: vec![surface],
            saturation: 1.0,
            ..shading(Mode::Iso)
        };
        for ray in rays(volume.dims) {
            if ray.clip_to_unit_cube().is_none() {
                continue;
            }
            let hits = reference_hits(&model, &volume, &ray, iso);
            let traced = shading.trace(&model, &ray);
            let opacity = 1.0 - (1.0 - 0.2f64).powi(hits.len() as i32);
            assert!(
                (traced.value - opacity).abs() <= EXACT,
                "{:?} {ray:?}: opacity {} for {} hits",
                volume.dims,
                traced.value,
                hits.len()
            );
            let mut compositor = composite::Compositor::new(1.0);
            for &s in &hits {
                compositor.add(iso::lit(&surface, &model, &ray, s), surface.opacity);
            }
            let reference = compositor.over(shading.background);
            for (a, b) in traced.rgba.iter().zip(reference) {
                assert!((a - b).abs() <= 1e-6, "{:?} {ray:?}", volume.dims);
            }
        }
    }
}

/// A MIP brick whose largest value cannot beat the maximum so far is
/// skipped, and the frame is the same; skipping makes the walk cheaper.
#[test]
fn mip_skipping_changes_nothing_but_the_cost() {
    // A peak at the centre, falling off by 4 per voxel.
    let n = 40;
    let values: Vec<f64> = (0..n * n * n)
        .map(|v| {
            let voxel = [v % n, v / n % n, v / n / n].map(|i| i as f64 - 19.5);
            (255.0 - 4.0 * voxel.iter().map(|c| c * c).sum::<f64>().sqrt())
                .max(0.0)
                .round()
        })
        .collect();
    let volume = Volume::of_type([n; 3], &values, SampleType::U8).unwrap();
    let model = model(&volume);
    let ray = ray([-1.0, 0.45, 0.52], [2.0, 0.55, 0.47]);
    let (enter, leave) = ray.clip_to_unit_cube().unwrap();
    let traced = shading(Mode::Mip).trace(&model, &ray);
    let walked: f64 = model
        .walk(&ray, enter, leave)
        .map(|s| s.max())
        .fold(f64::MIN, f64::max);
    assert_eq!(traced.value, walked);
    let mut all = model.walk(&ray, enter, leave);
    all.by_ref().for_each(drop);
    assert!(
        traced.cost < all.work(),
        "{} vs {}",
        traced.cost,
        all.work()
    );
}

/// Voxels are exact: nothing to select, error bound 0, and the report
/// says so.
#[test]
fn voxels_have_nothing_to_drop() {
    let mut model = model(&ball([9, 9, 9], SampleType::U8, 1.0, 9));
    model.select(sparse_grid::Tolerance::pointwise(10.0));
    assert_eq!(model.error_bound(), 0.0);
    let words = model.describe_walk();
    assert!(words.contains("error bound 0"), "{words}");
    assert!(words.contains("nothing to drop"), "{words}");
    let facts = model.facts(String::new());
    assert_eq!(facts.storage, "voxels");
    assert_eq!(facts.points, 729);
    assert_eq!(
        facts.histogram.iter().sum::<u64>() as usize,
        protocol::HISTOGRAM_SAMPLES
    );
}
