//! `render-node preview`: how good the early images are. Renders a scene,
//! then rebuilds the image from the rays the ranks would have sent after a
//! fraction of the frame (every rank equally far, as the order intends) with
//! each fill of `protocol::preview`, and compares with the final image.

use crate::render::{default_threads, render_frame, Frame};
use crate::scene::Scene;
use anyhow::Result;
use protocol::order::{PixelOrder, Selector, Slots};
use protocol::preview::{psnr, reconstruct, Fill};

/// The paper's Fig. 12 fractions (and 1/64, which completes a coarse grid).
pub const FRACTIONS: [f64; 4] = [0.00625, 0.015625, 0.03125, 0.0625];

/// Which pixels have arrived when each of `ranks` ranks has rendered
/// `fraction` of its rays.
pub fn received_after(order: &PixelOrder, ranks: u32, fraction: f64) -> Vec<bool> {
    let slots = Slots::with_order(order, ranks, Selector::default());
    let mut received = vec![false; order.len()];
    for rank in 0..ranks {
        let rays = (fraction * slots.rays_of(rank) as f64).ceil() as u64;
        for slot in 0..rays {
            if let Some(position) = slots.position(rank, slot) {
                received[order.pixel(position) as usize] = true;
            }
        }
    }
    received
}

/// PSNR (dB) against the final frame for each fraction and fill.
pub struct Quality {
    pub fraction: f64,
    pub received: usize,
    pub nearest: f64,
    pub pull_push: f64,
}

pub fn measure(frame: &Frame, ranks: u32) -> Vec<Quality> {
    let order = PixelOrder::new(frame.width, frame.height);
    FRACTIONS
        .iter()
        .map(|&fraction| {
            let received = received_after(&order, ranks, fraction);
            let known: Vec<u8> = frame
                .rgba
                .chunks_exact(4)
                .zip(&received)
                .flat_map(|(p, &r)| if r { [p[0], p[1], p[2], p[3]] } else { [0; 4] })
                .collect();
            let quality = |fill| {
                psnr(
                    &reconstruct(fill, frame.width, frame.height, &known, &received),
                    &frame.rgba,
                )
            };
            Quality {
                fraction,
                received: received.iter().filter(|&&r| r).count(),
                nearest: quality(Fill::Nearest),
                pull_push: quality(Fill::PullPush),
            }
        })
        .collect()
}

/// Renders `scene` at its view and prints the table.
pub fn report(scene: &Scene, ranks: u32) -> Result<()> {
    let frame = render_frame(
        &scene.build_model()?,
        &scene.shading,
        &scene.view,
        default_threads(),
    )?;
    println!(
        "{}, {}x{}, {ranks} ranks ({})",
        scene.description(),
        frame.width,
        frame.height,
        Selector::default().name()
    );
    println!("rays done   pixels   nearest fill (dB)   pull-push (dB)   gain (dB)");
    for q in measure(&frame, ranks) {
        println!(
            "{:>8.4}% {:>8} {:>19.2} {:>16.2} {:>11.2}",
            q.fraction * 100.0,
            q.received,
            q.nearest,
            q.pull_push,
            q.pull_push - q.nearest
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Model;
    use sparse_grid::RegularGrid;

    #[test]
    fn after_a_sixty_fourth_the_stride_8_grid_has_arrived_and_pull_push_wins() {
        let order = PixelOrder::new(64, 64);
        let received = received_after(&order, 3, 1.0 / 64.0);
        for (p, &r) in received.iter().enumerate() {
            let on_grid = p % 64 % 8 == 0 && p / 64 % 8 == 0;
            assert!(!on_grid || r, "pixel {p} of the coarse grid missing");
        }
        let scene = Scene::default();
        let grid =
            Model::exact(RegularGrid::from_function(4, sparse_grid::analytic::blobs).unwrap());
        let mut view = scene.view;
        (view.width, view.height) = (64, 64);
        let frame = render_frame(&grid, &scene.shading, &view, 2).unwrap();
        for q in measure(&frame, 3) {
            assert!(
                q.pull_push > q.nearest,
                "{}: {} against {}",
                q.fraction,
                q.pull_push,
                q.nearest
            );
        }
    }
}
