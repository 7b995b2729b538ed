//! Baseline speed of the plain pointwise evaluation and hierarchization
//! (issue 3 makes them fast). `cargo bench -p sparse-grid`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use sparse_grid::{analytic, RegularGrid};
use std::hint::black_box;

mod common;
use common::points;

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
