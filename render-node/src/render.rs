//! Whole frames on one machine, on every core, without MPI: the reference
//! images and per-ray cost maps that the order and preview figures need.

use crate::camera::PinholeCamera;
use crate::model::Model;
use crate::shading::Shading;
use anyhow::Result;
use protocol::View;
use std::sync::atomic::{AtomicU32, Ordering};

/// One rendered frame, row-major, top row first.
#[derive(Clone, Debug)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    /// Each pixel's value: the X-ray line integral or the maximum.
    pub integral: Vec<f64>,
    pub rgba: Vec<u8>,
    /// Each ray's deterministic cost ([`Shading::integrate`]: basis-function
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
    xray: &Shading,
    view: &View,
    threads: usize,
    row_done: &(dyn Fn() + Sync),
) -> Result<Frame> {
    let camera = PinholeCamera::new(view).map_err(anyhow::Error::msg)?;
    let (width, height) = (view.width, view.height);
    let next_row = AtomicU32::new(0);
    let render_rows = || {
        let mut rows = Vec::new();
        loop {
            let y = next_row.fetch_add(1, Ordering::Relaxed);
            if y >= height {
                return rows;
            }
            let row: Vec<(f64, u64)> = (0..width)
                .map(|x| xray.trace(model, &camera.ray(x, y)))
                .collect();
            rows.push((y, row));
            row_done();
        }
    };
    let mut rows: Vec<(u32, Vec<(f64, u64)>)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads.max(1))
            .map(|_| scope.spawn(render_rows))
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().expect("render worker panicked"))
            .collect()
    });
    rows.sort_unstable_by_key(|(y, _)| *y);
    let pixels = rows.into_iter().flat_map(|(_, row)| row);
    let (integral, cost): (Vec<f64>, Vec<u64>) = pixels.unzip();
    Ok(Frame {
        width,
        height,
        rgba: integral
            .iter()
            .flat_map(|&i| {
                let g = xray.grey(i);
                [g, g, g, 255]
            })
            .collect(),
        integral,
        cost,
    })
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
        let camera = PinholeCamera::new(&view).unwrap();
        for (pixel, rgba) in frame.rgba.chunks_exact(4).enumerate() {
            let ray = camera.ray(pixel as u32 % 16, pixel as u32 / 16);
            assert_eq!(rgba, scene.shading.shade(&grid, &ray));
            assert_eq!(frame.cost[pixel], scene.shading.trace(&grid, &ray).1);
        }
        // The default camera sees the cube in the middle, not in the corner.
        assert_eq!(frame.cost[0], 0);
        assert!(frame.cost[6 * 16 + 8] > 0);
    }
}
