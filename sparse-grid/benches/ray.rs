//! Exact ray segments against pointwise sampling, per ray, one core:
//! `cargo bench -p sparse-grid --bench ray`. The rays run from a camera
//! outside the cube through quasi-random points inside it; sampling takes
//! two samples per finest cell along the ray (step `2^-(n+1)`), the
//! resolution at which its quadrature error matches the grid's detail.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use sparse_grid::{analytic, RegularGrid};
use std::hint::black_box;

const EYE: [f64; 3] = [2.1, 1.5, 2.6];

/// Unit directions from `EYE` to quasi-random points, and their intervals
/// inside the cube.
fn rays(count: usize) -> Vec<([f64; 3], f64, f64)> {
    let alpha = [
        0.819_172_513_396_164_4,
        0.671_043_606_703_789_2,
        0.549_700_477_901_970_4,
    ];
    (1..=count)
        .filter_map(|k| {
            let target: [f64; 3] = std::array::from_fn(|j| (k as f64 * alpha[j]).fract());
            let d: [f64; 3] = std::array::from_fn(|j| target[j] - EYE[j]);
            let norm = d.iter().map(|c| c * c).sum::<f64>().sqrt();
            let d = d.map(|c| c / norm);
            let (mut enter, mut leave) = (0.0f64, f64::INFINITY);
            for j in 0..3 {
                let (a, b) = ((0.0 - EYE[j]) / d[j], (1.0 - EYE[j]) / d[j]);
                enter = enter.max(a.min(b));
                leave = leave.min(a.max(b));
            }
            (enter < leave).then_some((d, enter, leave))
        })
        .collect()
}

fn exact(grid: &RegularGrid, rays: &[([f64; 3], f64, f64)]) -> f64 {
    rays.iter()
        .map(|&(d, enter, leave)| {
            grid.ray_segments(EYE, black_box(d), enter, leave)
                .map(|s| s.integral())
                .sum::<f64>()
        })
        .sum()
}

fn sampled(grid: &RegularGrid, rays: &[([f64; 3], f64, f64)]) -> f64 {
    let step = 1.0 / (1u64 << (grid.level() + 1)) as f64;
    rays.iter()
        .map(|&(d, enter, leave)| {
            let samples = ((leave - enter) / step).ceil() as usize;
            let h = (leave - enter) / samples as f64;
            (0..samples)
                .map(|k| {
                    let s = enter + (k as f64 + 0.5) * h;
                    grid.evaluate(std::array::from_fn(|j| EYE[j] + s * black_box(d)[j]))
                })
                .sum::<f64>()
                * h
        })
        .sum()
}

fn ray_integrals(c: &mut Criterion) {
    let mut group = c.benchmark_group("ray_integral");
    group.sample_size(10);
    for level in [6, 8, 10, 12] {
        let grid = RegularGrid::from_function(level, analytic::blobs).unwrap();
        let bundle = rays(if level >= 10 { 16 } else { 64 });
        group.throughput(Throughput::Elements(bundle.len() as u64));
        group.bench_with_input(BenchmarkId::new("exact", level), &grid, |b, grid| {
            b.iter(|| exact(grid, &bundle))
        });
        if level <= 10 {
            group.bench_with_input(BenchmarkId::new("sampled", level), &grid, |b, grid| {
                b.iter(|| sampled(grid, &bundle))
            });
        }
    }
    group.finish();
}

criterion_group!(benches, ray_integrals);
criterion_main!(benches);
