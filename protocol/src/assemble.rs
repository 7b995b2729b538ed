//! Rebuilding an image from pixel batches: the viewer's and the tests' half
//! of the implied-position scheme of [`crate::order`].

use crate::message::{FrameStart, PixelBatch};
use crate::order::{PixelOrder, Slots};
use crate::preview::{reconstruct, Fill};

/// What [`FrameAssembler::apply`] did with a batch.
#[derive(Debug, PartialEq, Eq)]
pub enum Applied {
    /// The batch's pixels are now in the image.
    Stored,
    /// The batch belongs to another epoch and was dropped: a stale pixel is
    /// never shown.
    Stale,
}

/// One epoch's image as it fills in.
#[derive(Clone, Debug)]
pub struct FrameAssembler {
    pub start: FrameStart,
    order: PixelOrder,
    slots: Slots,
    /// RGBA8, row-major, top row first.
    pub rgba: Vec<u8>,
    /// The float pixels, row-major, when the frame's format carries them.
    pub float: Option<Vec<[f32; 4]>>,
    received: Vec<bool>,
    pub done: u64,
}

impl FrameAssembler {
    pub fn new(start: FrameStart) -> Self {
        let order = PixelOrder::new(start.view.width, start.view.height);
        let slots = Slots::with_order(&order, start.render_ranks.max(1), start.selector);
        let pixels = order.len();
        let float = (!start.view.pixel_format.is_rgba8()).then(|| vec![[0.0; 4]; pixels]);
        Self {
            start,
            order,
            slots,
            rgba: vec![0; pixels * 4],
            float,
            received: vec![false; pixels],
            done: 0,
        }
    }

    pub fn epoch(&self) -> u64 {
        self.start.epoch
    }

    pub fn total(&self) -> u64 {
        self.slots.pixels
    }

    /// The frame's order and rank assignment (each rank's share of rays).
    pub fn slots(&self) -> &Slots {
        &self.slots
    }

    pub fn is_complete(&self) -> bool {
        self.done == self.total()
    }

    pub fn fraction_done(&self) -> f64 {
        self.done as f64 / self.total() as f64
    }

    pub fn received(&self) -> &[bool] {
        &self.received
    }

    /// Stores a batch of this epoch; refuses one that names rays outside the
    /// frame (a bug or a hostile relay) without touching the image.
    pub fn apply(&mut self, batch: &PixelBatch) -> Result<Applied, String> {
        if batch.epoch != self.start.epoch {
            return Ok(Applied::Stale);
        }
        let format = self.start.view.pixel_format;
        if batch.format != format {
            return Err(format!(
                "pixel batch in format {:?} but the frame's format is {format:?}",
                batch.format
            ));
        }
        if batch.rank >= self.slots.ranks {
            return Err(format!(
                "pixel batch from rank {} but the frame has {} ranks",
                batch.rank, self.slots.ranks
            ));
        }
        let positions: Option<Vec<u64>> = (0..batch.count() as u64)
            .map(|k| self.slots.position(batch.rank, batch.first_slot as u64 + k))
            .collect();
        let positions = positions.ok_or_else(|| {
            format!(
                "pixel batch of rank {} covers slots {}..{}, past the rank's {} rays",
                batch.rank,
                batch.first_slot,
                batch.first_slot as u64 + batch.count() as u64,
                self.slots.rays_of(batch.rank)
            )
        })?;
        let pixels = batch.rgba.chunks_exact(format.bytes_per_pixel());
        for (position, bytes) in positions.into_iter().zip(pixels) {
            let pixel = self.order.pixel(position) as usize;
            let (display, float) = format.split(bytes);
            self.rgba[pixel * 4..pixel * 4 + 4].copy_from_slice(&display);
            if let Some(floats) = &mut self.float {
                floats[pixel] = float;
            }
            if !std::mem::replace(&mut self.received[pixel], true) {
                self.done += 1;
            }
        }
        Ok(Applied::Stored)
    }
}

impl FrameAssembler {
    /// The image with the missing pixels filled by `fill` (see [`crate::preview`]).
    pub fn preview_rgba(&self, fill: Fill) -> Vec<u8> {
        let view = &self.start.view;
        reconstruct(fill, view.width, view.height, &self.rgba, &self.received)
    }

    /// The preview made from the first `positions` of the order alone (the
    /// coarse-to-fine prefix, whatever else has arrived), once every one of
    /// them has arrived; `None` before. It does not depend on the rank count
    /// or on timing, which makes it a snapshot of "the preview after this
    /// fraction of the rays".
    pub fn prefix_preview(&self, positions: usize, fill: Fill) -> Option<Vec<u8>> {
        let prefix = &self.order.as_slice()[..positions.min(self.order.len())];
        if !prefix.iter().all(|&pixel| self.received[pixel as usize]) {
            return None;
        }
        let mut in_prefix = vec![false; self.received.len()];
        for &pixel in prefix {
            in_prefix[pixel as usize] = true;
        }
        let view = &self.start.view;
        Some(reconstruct(
            fill,
            view.width,
            view.height,
            &self.rgba,
            &in_prefix,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::message::{Camera, View};
    use crate::order::Selector;

    fn start(epoch: u64, ranks: u32) -> FrameStart {
        let camera = Camera {
            eye: [1.0; 3],
            target: [0.0; 3],
            up: [0.0, 1.0, 0.0],
            vertical_fov_deg: 30.0,
            orthographic_height: None,
        };
        FrameStart {
            epoch,
            view: View {
                camera,
                width: 9,
                height: 5,
                pixel_format: Default::default(),
            },
            rendering: Default::default(),
            render_ranks: ranks,
            selector: Selector::Linear,
        }
    }

    #[test]
    fn batches_of_every_rank_fill_the_image_and_stale_ones_are_dropped() {
        let mut frame = FrameAssembler::new(start(4, 2));
        let slots = Slots::new(9, 5, 2, Selector::Linear);
        assert_eq!(
            frame.apply(&PixelBatch {
                epoch: 3,
                rank: 0,
                first_slot: 0,
                format: crate::message::PixelFormat::Rgba8,
                rgba: vec![9; 4]
            }),
            Ok(Applied::Stale)
        );
        assert_eq!(frame.done, 0);
        for rank in 0..2 {
            let rays = slots.rays_of(rank) as usize;
            let batch = PixelBatch {
                epoch: 4,
                rank,
                first_slot: 0,
                format: crate::message::PixelFormat::Rgba8,
                rgba: vec![rank as u8 + 1; rays * 4],
            };
            assert_eq!(frame.apply(&batch), Ok(Applied::Stored));
        }
        assert!(frame.is_complete());
        assert!(frame.rgba.iter().all(|&c| c == 1 || c == 2));
    }

    #[test]
    fn batches_past_a_ranks_share_are_refused() {
        let mut frame = FrameAssembler::new(start(1, 2));
        let too_many = PixelBatch {
            epoch: 1,
            rank: 1,
            first_slot: 20,
            format: crate::message::PixelFormat::Rgba8,
            rgba: vec![0; 12],
        };
        assert!(frame
            .apply(&too_many)
            .unwrap_err()
            .contains("past the rank's"));
        let bad_rank = PixelBatch {
            epoch: 1,
            rank: 2,
            first_slot: 0,
            format: crate::message::PixelFormat::Rgba8,
            rgba: vec![0; 4],
        };
        assert!(frame.apply(&bad_rank).is_err());
        assert_eq!(frame.done, 0);
    }

    #[test]
    fn preview_fills_from_the_coarse_grid() {
        let mut frame = FrameAssembler::new(start(1, 1));
        // One rank: its first ray is order position 0, the top-left pixel.
        frame
            .apply(&PixelBatch {
                epoch: 1,
                rank: 0,
                first_slot: 0,
                format: crate::message::PixelFormat::Rgba8,
                rgba: vec![200, 100, 50, 255],
            })
            .unwrap();
        let preview = frame.preview_rgba(Fill::PullPush);
        assert!(preview.chunks_exact(4).all(|p| p == [200, 100, 50, 255]));
    }
}
