//! Speed of the d-dimensional grids (issue 20): reducing about a million
//! points to 3D (a slice and a marginal, d = 4, 6, 10), reading and
//! writing them (format version 3), and `NdGrid::evaluate` against the 3D
//! `RegularGrid::evaluate` on the same function.
//! `cargo bench -p sparse-grid --bench nd`.
//!
//! The reduced grids are regular with zero surpluses: a reduction's work
//! does not depend on the values (no branch looks at them), and hierarchizing
//! a 10-dimensional grid of 1.9 M points would take longer than the bench.

use criterion::measurement::WallTime;
use criterion::{
    criterion_group, criterion_main, BenchmarkGroup, BenchmarkId, Criterion, Throughput,
};
use sparse_grid::nd::{functions, Axis, NdGrid, Reduction};
use sparse_grid::{analytic, file, Basis, RegularGrid};
use std::hint::black_box;

mod common;
use common::points;
use std::time::Duration;

/// Levels whose linear regular grid has about a million points (1.2 M,
/// 1.5 M, 1.9 M).
const SIZES: [(usize, u32); 3] = [(4, 12), (6, 10), (10, 8)];

/// x, y, z, then every other axis sliced at a non-dyadic value (at 0.5 only
/// level 1 is non-zero, which would skip most subspaces) or integrated.
fn reduction(dim: usize, marginal: bool) -> Reduction {
    let rest = match marginal {
        true => Axis::Marginal,
        false => Axis::Slice(0.3),
    };
    let axes = (0..dim)
        .map(|k| [Axis::X, Axis::Y, Axis::Z].get(k).copied().unwrap_or(rest))
        .collect();
    Reduction::new(axes).unwrap()
}

/// A group of few samples: each iteration takes tens of milliseconds to
/// seconds on about a million points.
fn light<'c>(c: &'c mut Criterion, name: &str) -> BenchmarkGroup<'c, WallTime> {
    let mut group = c.benchmark_group(name);
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    group
}

fn reduce(c: &mut Criterion) {
    let mut group = light(c, "reduce");
    for (dim, level) in SIZES {
        let grid = NdGrid::regular(dim, Basis::Linear, level).unwrap();
        group.throughput(Throughput::Elements(grid.num_points() as u64));
        for (name, marginal) in [("slice", false), ("marginal", true)] {
            let reduction = reduction(dim, marginal);
            let id = BenchmarkId::new(name, format!("{dim}d-{}", grid.num_points()));
            group.bench_with_input(id, &grid, |b, grid| {
                b.iter(|| grid.reduce(black_box(&reduction)).unwrap())
            });
        }
    }
    group.finish();
}

fn file_format(c: &mut Criterion) {
    let mut group = light(c, "file-v3");
    let grid = NdGrid::regular(6, Basis::Linear, 10).unwrap();
    let bytes = file::encode_nd(&grid);
    group.throughput(Throughput::Elements(grid.num_points() as u64));
    group.bench_function("encode-6d-regular", |b| b.iter(|| file::encode_nd(&grid)));
    group.bench_function("decode-6d-regular", |b| {
        b.iter(|| file::decode_nd(black_box(&bytes)).unwrap())
    });
    group.finish();
}

fn evaluate(c: &mut Criterion) {
    let probes = points(2000);
    let mut group = c.benchmark_group("evaluate-3d");
    group.throughput(Throughput::Elements(probes.len() as u64));
    for level in [6, 8] {
        let nd = (NdGrid::regular(3, Basis::Linear, level).unwrap())
            .sample(functions::genz_gaussian)
            .unwrap();
        let regular = RegularGrid::from_function(level, analytic::genz_gaussian).unwrap();
        group.bench_with_input(BenchmarkId::new("NdGrid", level), &nd, |b, grid| {
            b.iter(|| {
                (probes.iter())
                    .map(|x| grid.evaluate(black_box(x)).unwrap())
                    .sum::<f64>()
            })
        });
        group.bench_with_input(
            BenchmarkId::new("RegularGrid", level),
            &regular,
            |b, grid| {
                b.iter(|| {
                    (probes.iter())
                        .map(|&x| grid.evaluate(black_box(x)))
                        .sum::<f64>()
                })
            },
        );
    }
    group.finish();
}

/// `NdGrid::evaluate` on the grids of the SG++ comparison in BENCHMARKS.md
/// ("Evaluation against SG++ in 6 and 10 dimensions"), at 500 points.
fn evaluate_nd(c: &mut Criterion) {
    let mut group = light(c, "evaluate-nd");
    let cases = [
        (6, Basis::Linear, 8),
        (6, Basis::LinearBoundary, 4),
        (6, Basis::ModLinear, 8),
        (10, Basis::Linear, 6),
        (10, Basis::ModLinear, 6),
    ];
    for (dim, basis, level) in cases {
        let grid = (NdGrid::regular(dim, basis, level).unwrap())
            .sample(functions::genz_gaussian)
            .unwrap();
        // An additive recurrence with the square roots of primes.
        let primes = [2.0f64, 3.0, 5.0, 7.0, 11.0, 13.0, 17.0, 19.0, 23.0, 29.0];
        let probes: Vec<f64> = (1..=500)
            .flat_map(|k| (0..dim).map(move |j| (k as f64 * primes[j].sqrt()).fract()))
            .collect();
        group.throughput(Throughput::Elements(500));
        let id = BenchmarkId::new(format!("{dim}d-{basis}"), level);
        group.bench_with_input(id, &grid, |b, grid| {
            b.iter(|| {
                (probes.chunks(dim))
                    .map(|x| grid.evaluate(black_box(x)).unwrap())
                    .sum::<f64>()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, reduce, file_format, evaluate, evaluate_nd);
criterion_main!(benches);
