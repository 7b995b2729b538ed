//! Baseline speed of the plain pointwise evaluation and hierarchization
//! (issue 3 makes them fast). `cargo bench -p sparse-grid`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use sparse_grid::{analytic, RegularGrid};
use std::hint::black_box;

/// Deterministic quasi-random points in the unit cube (additive recurrence).
fn points(count: usize) -> Vec<[f64; 3]> {
    let alpha = [
        0.819_172_513_396_164_4,
        0.671_043_606_703_789_2,
        0.549_700_477_901_970_4,
    ];
    (1..=count)
        .map(|k| std::array::from_fn(|j| (k as f64 * alpha[j]).fract()))
        .collect()
}

fn evaluate(c: &mut Criterion) {
    let probes = points(2000);
    let mut group = c.benchmark_group("evaluate");
    group.throughput(Throughput::Elements(probes.len() as u64));
    for level in [6, 8, 10] {
        let grid = RegularGrid::from_function(level, analytic::blobs).unwrap();
        group.bench_with_input(BenchmarkId::from_parameter(level), &grid, |b, grid| {
            b.iter(|| {
                probes
                    .iter()
                    .map(|&x| grid.evaluate(black_box(x)))
                    .sum::<f64>()
            })
        });
    }
    group.finish();
}

fn hierarchize(c: &mut Criterion) {
    let mut group = c.benchmark_group("hierarchize");
    group.sample_size(10);
    for level in [8, 10] {
        let grid = RegularGrid::from_function(level, analytic::blobs).unwrap();
        group.throughput(Throughput::Elements(grid.num_points() as u64));
        group.bench_with_input(BenchmarkId::from_parameter(level), &grid, |b, grid| {
            b.iter_batched(
                || grid.clone(),
                |mut g| g.hierarchize(),
                criterion::BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, evaluate, hierarchize);
criterion_main!(benches);
