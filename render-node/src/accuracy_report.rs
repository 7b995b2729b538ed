//! `render-node accuracy`: speed against error, for any mode. Renders one
//! view of a scene's sparse grid with a reference, the exact method, the
//! exact method with each tolerance (and, for volume and iso-surfaces,
//! without early ray termination), and the sampled method at several steps,
//! and reports each one's time per frame and error against the reference:
//! of the raw values for X-ray and MIP, of the colour channels (in [0, 1])
//! for volume and iso-surfaces. The output's second line names the
//! reference.
//!
//! The references:
//!
//! - **X-ray and MIP**: [`crate::reference`], independent of the exact walk:
//!   pointwise evaluation of the whole grid only, on the pieces between the
//!   ray's crossings of the finest level's dyadic planes, where the
//!   interpolant is a cubic: 3-point Gauss-Legendre per piece (exact for
//!   cubics) for the integral, the exact maximum of the cubic through four
//!   values per piece for MIP. So the exact method's error column is its
//!   real error (rounding, about 1e-15 to 1e-13 of the values), and the
//!   tolerance rows are measured against the full interpolant. (Until
//!   2026-12-16 this was the exact method itself, and its error column was 0
//!   by construction.)
//! - **Volume**: the exact method without early termination and with a step
//!   8 times finer than the scene's. Its samples come from the same walk's
//!   cubics, so its error column measures what the step and early
//!   termination cost, not the walk; the walk's cubics are checked against
//!   pointwise evaluation to 1e-12 by the shading tests (exact against
//!   sampled at the same step).
//! - **Iso-surfaces**: the exact method without early termination (the same
//!   roots of the walk's cubics): the exact rows measure early termination
//!   only, so their 0 is by construction; the sampled rows' errors are real.
//!
//! Sampling at fine steps on fine grids takes hours per frame, so every
//! method can render a regular subset of the pixels (every `stride`-th in x
//! and y, the same pixels for all); the frame time is then the subset's time
//! times `stride^2`, and is reported as such.

use crate::camera::CameraRays;
use crate::model::Model;
use crate::reference::{trace_reference, Referenced};
use crate::render::{default_threads, trace_rows};
use crate::shading::{Method, Mode, Shading};
use anyhow::Result;
use protocol::View;
use sparse_grid::Grid;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// One method's result on the chosen pixels.
pub struct Run {
    pub label: String,
    /// Per pixel the raw value (X-ray, MIP) or the three colour channels.
    pub values: Vec<f64>,
    /// Estimated seconds per full frame.
    pub frame_seconds: f64,
    pub work: u64,
    pub pixels: usize,
}

/// The pixels `(x, y)` with `x, y` multiples of `stride`.
pub fn run(
    model: &Model,
    shading: &Shading,
    view: &View,
    stride: u32,
    label: String,
) -> Result<Run> {
    let rows: Vec<u32> = (0..view.height).step_by(stride as usize).collect();
    let started = Instant::now();
    let traced = trace_rows(
        model,
        shading,
        view,
        &rows,
        stride,
        default_threads(),
        &|| {},
    )?;
    let seconds = started.elapsed().as_secs_f64();
    let pixels: Vec<_> = traced.into_iter().flatten().collect();
    let values = if shading.is_composite() {
        pixels
            .iter()
            .flat_map(|p| [p.rgba[0], p.rgba[1], p.rgba[2]])
            .collect()
    } else {
        pixels.iter().map(|p| p.value).collect()
    };
    Ok(Run {
        label,
        values,
        frame_seconds: seconds * (stride as f64).powi(2),
        work: pixels.iter().map(|p| p.cost).sum(),
        pixels: pixels.len(),
    })
}

/// The independent reference ([`crate::reference`]) of `mode` (X-ray or
/// MIP) on the pixels [`run`] traces with the same `stride`, rows handed out
/// to every core; its cost is pointwise evaluations times subspaces, as the
/// sampled method's. `None` for the composite modes.
pub fn reference_run(model: &Model, mode: Mode, view: &View, stride: u32) -> Result<Option<Run>> {
    if !matches!(mode, Mode::Xray | Mode::Mip) {
        return Ok(None);
    }
    let camera = CameraRays::new(view).map_err(anyhow::Error::msg)?;
    let rows: Vec<u32> = (0..view.height).step_by(stride as usize).collect();
    let next_row = AtomicUsize::new(0);
    let started = Instant::now();
    let work = || {
        let mut done = Vec::new();
        while let Some(&y) = rows.get(next_row.fetch_add(1, Ordering::Relaxed)) {
            let row: Vec<Referenced> = (0..view.width)
                .step_by(stride.max(1) as usize)
                .map(|x| trace_reference(model, mode, &camera.ray(x, y)).expect("X-ray or MIP"))
                .collect();
            done.push((y, row));
        }
        done
    };
    let mut traced: Vec<(u32, Vec<Referenced>)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..default_threads().max(1))
            .map(|_| scope.spawn(work))
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().expect("reference worker panicked"))
            .collect()
    });
    let seconds = started.elapsed().as_secs_f64();
    traced.sort_unstable_by_key(|(y, _)| *y);
    let pixels: Vec<Referenced> = traced.into_iter().flat_map(|(_, row)| row).collect();
    let subspaces = model.evaluation_cost();
    Ok(Some(Run {
        label: "reference (pointwise quadrature, independent of the walk)".into(),
        values: pixels.iter().map(|p| p.value).collect(),
        frame_seconds: seconds * (stride as f64).powi(2),
        work: pixels.iter().map(|p| p.evaluations * subspaces).sum(),
        pixels: pixels.len(),
    }))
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

/// Renders the reference, the exact method (with each tolerance), and the
/// sampled method at each step; prints one line per method.
pub fn report(
    grid: Grid,
    shading: &Shading,
    view: &View,
    steps: &[f64],
    tolerances: &[f64],
    stride: u32,
) -> Result<()> {
    let exact = Shading {
        method: Method::Exact,
        ..shading.clone()
    };
    let reference_shading = Shading {
        saturation: 1.0,
        step: match shading.mode {
            Mode::Volume => shading.step / 8.0,
            _ => shading.step,
        },
        ..exact.clone()
    };
    println!(
        "{:?}, {} basis, level {}, {} points, {}x{} (every {stride}th pixel)",
        shading.mode,
        grid.basis(),
        grid.level(),
        grid.num_points(),
        view.width,
        view.height
    );
    let mut model = Model::exact(grid.clone());
    let reference = match reference_run(&model, shading.mode, view, stride)? {
        Some(reference) => {
            println!(
                "reference: pointwise evaluation, 3-point Gauss-Legendre (X-ray) or the exact \
                 cubic maximum (MIP) per piece between finest-level plane crossings \
                 (render_node::reference), independent of the exact walk"
            );
            reference
        }
        None => {
            println!(
                "reference: the exact method without early termination{} (the same walk's \
                 cubics: the exact rows' errors measure the step and early termination only)",
                match shading.mode {
                    Mode::Volume => ", step / 8",
                    _ => "",
                }
            );
            run(&model, &reference_shading, view, stride, "reference".into())?
        }
    };
    let base = run(&model, &exact, view, stride, "exact".into())?;
    let mut runs = vec![];
    if shading.is_composite() {
        let unstopped = Shading {
            saturation: 1.0,
            ..exact.clone()
        };
        runs.push(run(
            &model,
            &unstopped,
            view,
            stride,
            "exact, no early termination".into(),
        )?);
    }
    for &step in steps {
        let sampled = Shading {
            step,
            method: Method::Sampled,
            ..exact.clone()
        };
        let label = format!("sampled, step 1/{:.0}", 1.0 / step);
        runs.push(run(&model, &sampled, view, stride, label)?);
        if shading.mode == Mode::Volume {
            let label = format!("exact, step 1/{:.0}", 1.0 / step);
            runs.push(run(
                &model,
                &Shading {
                    step,
                    ..exact.clone()
                },
                view,
                stride,
                label,
            )?);
        }
    }
    for &tolerance in tolerances {
        model = Model::new(grid.clone(), tolerance);
        let t = grid.ray_tables(tolerance);
        let label = format!(
            "exact, tolerance {tolerance:.0e} (bound {:.1e}, {} subspaces, finest {:?})",
            t.error_bound(),
            t.kept_subspaces(),
            t.finest_levels()
        );
        runs.push(run(&model, &exact, view, stride, label)?);
    }
    let peak = reference.values.iter().cloned().fold(0.0f64, f64::max);
    println!("largest reference value {peak:.6}; errors against the reference");
    println!("frame (s)  x exact  terms/ray  max error  RMS error  method");
    for run in [&base].into_iter().chain(&runs).chain([&reference]) {
        let (max, rms) = errors(&run.values, &reference.values);
        println!(
            "{:>9.2} {:>7.2}x {:>10.0} {:>10.2e} {:>10.2e}  {}",
            run.frame_seconds,
            run.frame_seconds / base.frame_seconds,
            run.work as f64 / run.pixels.max(1) as f64,
            max,
            rms,
            run.label
        );
    }
    Ok(())
}
