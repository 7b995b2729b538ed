//! Rebuilding an image from pixel batches: the viewer's and the tests' half
//! of the implied-position scheme of [`crate::order`].

use crate::message::{FrameStart, PixelBatch};
use crate::order::{PixelOrder, Slots};
use crate::preview::{reconstruct, Fill};
use crate::relay_checks;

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
    /// The empty image of a frame start from a socket: refused by name
    /// (see [`relay_checks::check_frame_start`]) before anything is
    /// allocated for it, if it is not one a relay can send.
    pub fn try_new(start: FrameStart) -> Result<Self, String> {
        relay_checks::check_frame_start(&start)?;
        Ok(Self::new(start))
    }

    /// The empty image of `start`, trusted: its size is allocated as it
    /// says. A frame start from a socket goes through [`Self::try_new`].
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

    /// Stores a batch of this epoch and drops one of an older epoch;
    /// refuses, without touching the image, one of a newer epoch (no frame
    /// start announced it) or one that does not fit the frame (see
    /// [`relay_checks::check_batch`]): a bug or a hostile relay.
    pub fn apply(&mut self, batch: &PixelBatch) -> Result<Applied, String> {
        if !relay_checks::check_epoch("pixels", batch.epoch, self.start.epoch)? {
            return Ok(Applied::Stale);
        }
        let format = self.start.view.pixel_format;
        relay_checks::check_batch(batch, format, &self.slots)?;
        // Checked: every slot is within the rank's share, so each has a
        // position; a `None` would be a bug of the order, refused all the same.
        let first = batch.first_slot as u64;
        let count = (batch.rgba.len() / format.bytes_per_pixel()) as u64;
        let positions: Option<Vec<u64>> = (first..first + count)
            .map(|slot| self.slots.position(batch.rank, slot))
            .collect();
        let positions = positions.ok_or_else(|| {
            format!(
                "pixels: rank {} slots {first}..{} have no place in the order",
                batch.rank,
                first + count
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
    fn hostile_frame_starts_are_refused_before_anything_is_allocated() {
        let with = |edit: &dyn Fn(&mut FrameStart)| {
            let mut s = start(1, 2);
            edit(&mut s);
            FrameAssembler::try_new(s).map(|_| ()).unwrap_err()
        };
        // 2^64 - 2^33 + 1 pixels: allocated as said, this was an abort.
        let huge = with(&|s| (s.view.width, s.view.height) = (u32::MAX, u32::MAX));
        assert!(
            huge.starts_with("frame start: view: image size 4294967295x4294967295"),
            "{huge}"
        );
        assert!(with(&|s| s.render_ranks = 0).contains("render_ranks is 0"));
        assert!(with(&|s| s.render_ranks = u32::MAX).contains("render_ranks 4294967295 exceeds"));
        assert!(with(&|s| s.selector = Selector::Best).contains("selector is `best`"));
        assert!(
            with(&|s| s.rendering.tolerance = -1.0).contains("frame start: rendering: tolerance")
        );
        for bad in [-1.0, f64::NAN, f64::INFINITY, 256.0] {
            assert!(with(&|s| s.rendering.display_tolerance = bad)
                .contains("frame start: rendering: display_tolerance"));
        }
        assert!(FrameAssembler::try_new(start(1, 2)).is_ok());
    }

    #[test]
    fn hostile_batches_are_refused_by_name_and_leave_the_image_alone() {
        let mut frame = FrameAssembler::try_new(start(4, 2)).unwrap();
        let share = frame.slots().rays_of(0) as u32;
        let batch =
            |epoch, rank, first_slot, format: crate::message::PixelFormat, pixels| PixelBatch {
                epoch,
                rank,
                first_slot,
                format,
                rgba: vec![255; pixels * format.bytes_per_pixel()],
            };
        let rgba8 = crate::message::PixelFormat::Rgba8;
        let float = crate::message::PixelFormat::Rgba8Float;
        let hostile = [
            (
                batch(5, 0, 0, rgba8, 1),
                "pixels: epoch 5 is ahead of the frame's epoch 4",
            ),
            (
                batch(u64::MAX, 0, 0, rgba8, 1),
                "is ahead of the frame's epoch 4",
            ),
            (
                batch(4, 2, 0, rgba8, 1),
                "pixels: rank 2 but the frame has 2 render ranks",
            ),
            (batch(4, u32::MAX, 0, rgba8, 1), "pixels: rank 4294967295"),
            (
                batch(4, 0, u32::MAX, rgba8, 1),
                "first_slot 4294967295 and count 1 reach past",
            ),
            (
                batch(4, 0, u32::MAX, rgba8, 0),
                "first_slot 4294967295 and count 0 reach past",
            ),
            (batch(4, 0, share, rgba8, 1), "reach past the rank's"),
            (
                batch(4, 0, 1, rgba8, share as usize),
                "reach past the rank's",
            ),
            (batch(4, 1, 0, rgba8, 1 << 20), "count 1048576 reach past"),
            (
                batch(4, 0, 0, float, 1),
                "pixels: format Rgba8Float but the frame's format is Rgba8",
            ),
        ];
        for (bad, named) in hostile {
            let error = frame.apply(&bad).unwrap_err();
            assert!(error.contains(named), "{error:?} lacks {named:?}");
        }
        let mut ragged = batch(4, 0, 0, rgba8, 2);
        ragged.rgba.pop();
        assert!(frame
            .apply(&ragged)
            .unwrap_err()
            .contains("7 bytes are not a whole number"));
        assert_eq!(
            frame.apply(&batch(3, 0, u32::MAX, float, 9)),
            Ok(Applied::Stale)
        );
        assert_eq!(frame.done, 0);
        assert!(frame.rgba.iter().all(|&c| c == 0));
        assert!(!frame.received().contains(&true));
        // The rank's last slot is still its own.
        assert_eq!(
            frame.apply(&batch(4, 0, share - 1, rgba8, 1)),
            Ok(Applied::Stored)
        );
        assert_eq!(frame.done, 1);
    }

    use proptest::prelude::*;

    /// A frame start, mostly small and sound, often hostile in one field.
    fn any_start() -> impl Strategy<Value = FrameStart> {
        let side = prop_oneof![
            6 => 0u32..24,
            1 => Just(u32::MAX),
            1 => (View::MAX_SIDE + 1)..=u32::MAX,
        ];
        let ranks = prop_oneof![
            6 => 0u32..9,
            1 => 9u32..70_000,
            1 => Just(u32::MAX),
        ];
        let selector = proptest::sample::select(Selector::ALL.to_vec());
        let float = any::<bool>();
        let tolerance = prop_oneof![8 => Just(0.0), 1 => Just(f64::NAN), 1 => Just(-1.0)];
        let display_tolerance = prop_oneof![
            8 => Just(crate::rendering::DEFAULT_DISPLAY_TOLERANCE),
            1 => Just(f64::NAN),
            1 => Just(-1.0),
        ];
        (
            0u64..5,
            side.clone(),
            side,
            ranks,
            selector,
            float,
            tolerance,
            display_tolerance,
        )
            .prop_map(
                |(epoch, width, height, ranks, selector, float, tolerance, display_tolerance)| {
                    let mut s = start(epoch, ranks);
                    s.view.width = width;
                    s.view.height = height;
                    s.selector = selector;
                    if float {
                        s.view.pixel_format = crate::message::PixelFormat::Rgba8Float;
                    }
                    s.rendering.tolerance = tolerance;
                    s.rendering.display_tolerance = display_tolerance;
                    s
                },
            )
    }

    /// A pixel batch to send to a frame: mostly of its epoch and format,
    /// with fields near its edges, and beyond.
    #[derive(Clone, Debug)]
    struct AnyBatch {
        /// `None`: the frame's epoch.
        epoch: Option<u64>,
        rank: u32,
        first_slot: u32,
        /// `None`: the frame's format.
        format: Option<crate::message::PixelFormat>,
        pixels: usize,
        /// Bytes more (or fewer) than whole pixels.
        ragged: isize,
    }

    impl AnyBatch {
        fn to(&self, frame: &FrameAssembler) -> PixelBatch {
            let format = self.format.unwrap_or(frame.start.view.pixel_format);
            let bytes = (self.pixels * format.bytes_per_pixel()).saturating_add_signed(self.ragged);
            PixelBatch {
                epoch: self.epoch.unwrap_or(frame.epoch()),
                rank: self.rank,
                first_slot: self.first_slot,
                format,
                rgba: (0..bytes).map(|b| b as u8).collect(),
            }
        }
    }

    fn any_batch() -> impl Strategy<Value = AnyBatch> {
        let epoch = prop_oneof![4 => Just(None), 1 => (0u64..6).prop_map(Some)];
        let slot = prop_oneof![
            6 => 0u32..40,
            1 => Just(u32::MAX),
            1 => (u32::MAX - 300)..=u32::MAX,
        ];
        let rank = prop_oneof![6 => 0u32..10, 1 => any::<u32>()];
        let format = prop_oneof![
            4 => Just(None),
            1 => Just(Some(crate::message::PixelFormat::Rgba8)),
            1 => Just(Some(crate::message::PixelFormat::Rgba8Float)),
        ];
        let ragged = prop_oneof![6 => Just(0isize), 1 => -3isize..4];
        (epoch, rank, slot, format, 0usize..40, ragged).prop_map(
            |(epoch, rank, first_slot, format, pixels, ragged)| AnyBatch {
                epoch,
                rank,
                first_slot,
                format,
                pixels,
                ragged,
            },
        )
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        /// Whatever a relay sends, the assembler refuses or applies it and
        /// never panics; its counts stay consistent with what it shows.
        #[test]
        fn arbitrary_frame_starts_and_batches_never_panic_the_assembler(
            messages in proptest::collection::vec(
                prop_oneof![1 => any_start().prop_map(Ok), 4 => any_batch().prop_map(Err)],
                1..40,
            )
        ) {
            let mut frame: Option<FrameAssembler> = None;
            for message in messages {
                match message {
                    Ok(start) => {
                        let sound = crate::relay_checks::check_frame_start(&start).is_ok();
                        match FrameAssembler::try_new(start) {
                            Ok(new) => {
                                prop_assert!(sound);
                                frame = Some(new);
                            }
                            Err(error) => {
                                prop_assert!(!sound);
                                prop_assert!(error.starts_with("frame start: "), "{}", error);
                            }
                        }
                    }
                    Err(batch) => {
                        let Some(frame) = frame.as_mut() else { continue };
                        let batch = batch.to(frame);
                        let before = frame.done;
                        match frame.apply(&batch) {
                            Ok(Applied::Stored) => prop_assert_eq!(batch.epoch, frame.epoch()),
                            Ok(Applied::Stale) => {
                                prop_assert!(batch.epoch < frame.epoch());
                                prop_assert_eq!(frame.done, before);
                            }
                            Err(error) => {
                                prop_assert!(error.starts_with("pixels: "), "{}", error);
                                prop_assert_eq!(frame.done, before);
                            }
                        }
                        let received = frame.received().iter().filter(|&&r| r).count() as u64;
                        prop_assert_eq!(received, frame.done);
                        prop_assert!(frame.done <= frame.total());
                    }
                }
            }
        }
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
