//! Whole frames on one machine, on every core, without MPI: the reference
//! images and per-ray cost maps that the order and preview figures need.

use crate::camera::CameraRays;
use crate::model::Model;
use crate::scene::Scene;
use crate::shading::{to_rgba8, Shading, Trace, Traced};
use anyhow::Result;
use protocol::image_file::{self, Format};
use protocol::View;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

/// One rendered frame, row-major, top row first.
#[derive(Clone, Debug)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    /// Each pixel's value ([`Traced::value`]): the X-ray line integral, the
    /// maximum, or the opacity.
    pub values: Vec<f64>,
    /// The displayed colours before rounding to 8 bits.
    pub colors: Vec<[f32; 4]>,
    pub rgba: Vec<u8>,
    /// Each ray's deterministic cost ([`Traced::cost`]: basis-function
    /// terms). This, not wall time, is what load balance is measured on, so
    /// the figures repeat exactly.
    pub cost: Vec<u64>,
}

/// Renders every pixel of `view`, rows handed out to `threads` workers.
pub fn render_frame(
    model: &Model,
    shading: &Shading,
    view: &View,
    threads: usize,
) -> Result<Frame> {
    render_frame_with_progress(model, shading, view, threads, &|| {})
}

/// As [`render_frame`], calling `row_done` after each row (from any worker).
pub fn render_frame_with_progress(
    model: &Model,
    shading: &Shading,
    view: &View,
    threads: usize,
    row_done: &(dyn Fn() + Sync),
) -> Result<Frame> {
    let (width, height) = (view.width, view.height);
    let rows: Vec<u32> = (0..height).collect();
    let traced = trace_rows(model, shading, view, &rows, 1, threads, row_done)?;
    let pixels: Vec<Traced> = traced.into_iter().flatten().collect();
    Ok(Frame {
        width,
        height,
        values: pixels.iter().map(|p| p.value).collect(),
        colors: pixels.iter().map(|p| p.rgba.map(|c| c as f32)).collect(),
        rgba: pixels.iter().flat_map(|p| to_rgba8(p.rgba)).collect(),
        cost: pixels.iter().map(|p| p.cost).collect(),
    })
}

/// Traces the pixels `(x, y)` of `view` for `y` in `rows` and every
/// `stride`-th `x` from 0, rows handed out to `threads` workers, calling
/// `row_done` after each. Returns each pixel's [`Traced`], row by row in
/// the order of `rows`.
pub fn trace_rows(
    model: &Model,
    shading: &Shading,
    view: &View,
    rows: &[u32],
    stride: u32,
    threads: usize,
    row_done: &(dyn Fn() + Sync),
) -> Result<Vec<Vec<Traced>>> {
    let camera = CameraRays::new(view).map_err(anyhow::Error::msg)?;
    let next_row = AtomicUsize::new(0);
    let work = || {
        let mut done = Vec::new();
        loop {
            let k = next_row.fetch_add(1, Ordering::Relaxed);
            let Some(&y) = rows.get(k) else {
                return done;
            };
            let row: Vec<Traced> = (0..view.width)
                .step_by(stride.max(1) as usize)
                .map(|x| shading.trace(model, &camera.ray(x, y)))
                .collect();
            done.push((k, row));
            row_done();
        }
    };
    let mut traced: Vec<(usize, Vec<Traced>)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads.max(1)).map(|_| scope.spawn(work)).collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().expect("render worker panicked"))
            .collect()
    });
    traced.sort_unstable_by_key(|(k, _)| *k);
    Ok(traced.into_iter().map(|(_, row)| row).collect())
}

/// `render-node render`: renders `scene` with a progress bar and writes
/// `output` by its extension, PNG (the display) or EXR (floats: the raw
/// values of X-ray and MIP, the composited colours otherwise); prints a
/// one-line summary. `global_walk` walks over the whole cube's tables
/// instead of the local ones (to compare against them); `nodal_budget`
/// (bytes) replaces the local tables' default memory for nodal bricks.
pub fn render_to_file(
    scene: &Scene,
    output: &Path,
    threads: usize,
    global_walk: bool,
    nodal_budget: Option<usize>,
) -> Result<()> {
    let format = Format::of(output)?;
    let mut model = scene.build_model()?;
    if global_walk {
        model.use_global_walk();
    }
    if let Some(bytes) = nodal_budget {
        model.set_nodal_budget(bytes);
    }
    let bar = indicatif::ProgressBar::new(scene.view.height as u64).with_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} rows, eta {eta}",
        )
        .expect("a valid template"),
    );
    let started = std::time::Instant::now();
    let frame =
        render_frame_with_progress(&model, &scene.shading, &scene.view, threads, &|| bar.inc(1))?;
    bar.finish_and_clear();
    match format {
        Format::Png => image_file::write_png(output, frame.width, frame.height, &frame.rgba)?,
        Format::Exr if scene.shading.is_composite() => {
            image_file::write_exr_colors(output, frame.width, frame.height, &frame.colors)?
        }
        Format::Exr => {
            image_file::write_exr_values(output, frame.width, frame.height, &frame.values)?
        }
    }
    let (low, high) = frame
        .values
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    println!(
        "{}: {}x{} in {:.2} s on {threads} threads; values {low:.6e}..{high:.6e}; {:?} {:?}, {:.0} terms per ray, {}; wrote {}",
        scene.description(),
        frame.width,
        frame.height,
        started.elapsed().as_secs_f64(),
        scene.shading.mode,
        scene.shading.method,
        frame.cost.iter().sum::<u64>() as f64 / frame.cost.len().max(1) as f64,
        model.describe_walk(),
        output.display()
    );
    Ok(())
}

/// Worker threads for a local render: every core.
pub fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;

    #[test]
    fn a_local_frame_matches_the_ranks_shading_and_costs() {
        let scene = Scene::default();
        let grid = Model::exact(
            sparse_grid::RegularGrid::from_function(2, sparse_grid::analytic::blobs).unwrap(),
        );
        let mut view = scene.view;
        (view.width, view.height) = (16, 12);
        let frame = render_frame(&grid, &scene.shading, &view, 3).unwrap();
        let camera = CameraRays::new(&view).unwrap();
        for (pixel, rgba) in frame.rgba.chunks_exact(4).enumerate() {
            let ray = camera.ray(pixel as u32 % 16, pixel as u32 / 16);
            assert_eq!(rgba, scene.shading.shade(&grid, &ray));
            assert_eq!(frame.cost[pixel], scene.shading.trace(&grid, &ray).cost);
        }
        // The default camera sees the cube in the middle, not in the corner.
        assert_eq!(frame.cost[0], 0);
        assert!(frame.cost[6 * 16 + 8] > 0);
    }

    #[test]
    fn a_world_box_twice_the_size_seen_from_twice_as_far_doubles_every_integral() {
        let scene = Scene::default();
        let mut view = scene.view;
        (view.width, view.height) = (24, 24);
        let model = scene.build_model().unwrap();
        let near = render_frame(&model, &scene.shading, &view, 2).unwrap();
        let mut far_view = view;
        let camera = &mut far_view.camera;
        (camera.eye, camera.target) = (camera.eye.map(|c| 2.0 * c), camera.target.map(|c| 2.0 * c));
        let mut big = scene.build_model().unwrap();
        big.world = crate::camera::WorldBox {
            min: [0.0; 3],
            max: [2.0; 3],
        };
        let far = render_frame(&big, &scene.shading, &far_view, 2).unwrap();
        assert!(near.values.iter().any(|&v| v > 0.1));
        for (a, b) in near.values.iter().zip(&far.values) {
            assert!((2.0 * a - b).abs() < 1e-12, "{a} against {b}");
        }
    }

    #[test]
    fn an_orthographic_view_down_an_axis_integrates_along_it() {
        // f = hat(x) hat(y) hat(z): along z at (x, y) the integral is
        // hat(x) hat(y) / 2.
        let model = Model::exact(
            sparse_grid::RegularGrid::from_function(1, |x| {
                x.iter().map(|&c| 1.0 - (2.0 * c - 1.0).abs()).product()
            })
            .unwrap(),
        );
        let view = View {
            camera: protocol::Camera {
                eye: [0.5, 0.5, 5.0],
                target: [0.5, 0.5, 0.0],
                up: [0.0, 1.0, 0.0],
                vertical_fov_deg: 30.0,
                orthographic_height: Some(1.0),
            },
            width: 8,
            height: 8,
            pixel_format: Default::default(),
        };
        let frame = render_frame(&model, &Scene::default().shading, &view, 1).unwrap();
        let hat = |c: f64| 1.0 - (2.0 * c - 1.0).abs();
        for (pixel, value) in frame.values.iter().enumerate() {
            let x = (pixel % 8) as f64 / 8.0 + 1.0 / 16.0;
            let y = 1.0 - ((pixel / 8) as f64 / 8.0 + 1.0 / 16.0);
            assert!(
                (value - hat(x) * hat(y) / 2.0).abs() < 1e-15,
                "pixel {pixel}: {value}"
            );
        }
    }
}
