//! `render-node accuracy`: X-ray speed against error. Renders one view of a
//! function's sparse grid with the exact segment integrals and with the
//! sampled midpoint rule at several steps, and reports each one's time per
//! frame and error against the exact integrals (which the sparse-grid tests
//! check against Gauss-Legendre quadrature to 1e-10).
//!
//! Sampling at fine steps on fine grids takes hours per frame, so every
//! method can render a regular subset of the pixels (every `stride`-th in x
//! and y, the same pixels for all); the frame time is then the subset's time
//! times `stride^2`, and is reported as such.

use crate::model::Model;
use crate::render::{default_threads, trace_rows};
use crate::shading::{Method, Mode, Shading};
use anyhow::Result;
use protocol::View;
use sparse_grid::RegularGrid;
use std::time::Instant;

/// One method's result on the chosen pixels.
pub struct Run {
    pub label: String,
    pub integrals: Vec<f64>,
    /// Estimated seconds per full frame.
    pub frame_seconds: f64,
    pub work: u64,
}

/// Integrals of the pixels `(x, y)` with `x, y` multiples of `stride`.
pub fn run(model: &Model, xray: &Shading, view: &View, stride: u32, label: String) -> Result<Run> {
    let rows: Vec<u32> = (0..view.height).step_by(stride as usize).collect();
    let started = Instant::now();
    let traced = trace_rows(model, xray, view, &rows, stride, default_threads(), &|| {})?;
    let seconds = started.elapsed().as_secs_f64();
    let pixels: Vec<(f64, u64)> = traced.into_iter().flatten().collect();
    Ok(Run {
        label,
        integrals: pixels.iter().map(|p| p.0).collect(),
        frame_seconds: seconds * (stride as f64).powi(2),
        work: pixels.iter().map(|p| p.1).sum(),
    })
}

/// Max and RMS of `a - b`.
pub fn errors(a: &[f64], b: &[f64]) -> (f64, f64) {
    let (mut max, mut sum) = (0.0f64, 0.0);
    for (x, y) in a.iter().zip(b) {
        let e = (x - y).abs();
        max = max.max(e);
        sum += e * e;
    }
    (max, (sum / a.len().max(1) as f64).sqrt())
}

/// Renders exact, exact with each tolerance, and sampled at each step;
/// prints one line per method, errors against the exact frame.
pub fn report(
    grid: RegularGrid,
    view: &View,
    steps: &[f64],
    tolerances: &[f64],
    stride: u32,
) -> Result<()> {
    let exact = Shading {
        mode: Mode::Xray,
        method: Method::Exact,
        step: 1.0,
        exposure: 1.0,
    };
    println!(
        "level {}, {} points, {}x{} (every {stride}th pixel)",
        grid.level(),
        grid.num_points(),
        view.width,
        view.height
    );
    let mut model = Model::exact(grid);
    let reference = run(&model, &exact, view, stride, "exact".into())?;
    let mut runs = vec![];
    for &step in steps {
        let sampled = Shading {
            step,
            method: Method::Sampled,
            ..exact
        };
        let label = format!("sampled, step 1/{:.0}", 1.0 / step);
        runs.push(run(&model, &sampled, view, stride, label)?);
    }
    for &tolerance in tolerances {
        model = Model::new(model.grid, tolerance);
        let t = &model.tables;
        let label = format!(
            "exact, tolerance {tolerance:.0e} (bound {:.1e}, {} subspaces, finest {:?})",
            t.error_bound(),
            t.kept_subspaces(),
            t.finest_levels()
        );
        runs.push(run(&model, &exact, view, stride, label)?);
    }
    let peak = reference.integrals.iter().cloned().fold(0.0f64, f64::max);
    println!("max integral {peak:.6}; errors against the exact frame");
    println!("frame (s)  speed-up  terms/ray  max error  RMS error  method");
    for run in runs.iter().chain([&reference]) {
        let (max, rms) = errors(&run.integrals, &reference.integrals);
        println!(
            "{:>9.2} {:>8.2}x {:>10.0} {:>10.2e} {:>10.2e}  {}",
            run.frame_seconds,
            reference.frame_seconds / run.frame_seconds,
            run.work as f64 / run.integrals.len() as f64,
            max,
            rms,
            run.label
        );
    }
    Ok(())
}
