//! Rebuilding an image from pixel batches: the viewer's and the tests' half
//! of the implied-position scheme of [`crate::order`].

use crate::message::{FrameStart, PixelBatch, PixelFormat};
use crate::order::{PixelOrder, Slots};
use crate::preview::{reconstruct, Fill};
use crate::relay_checks;
use crate::rendering::{Rendering, Shading};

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
    /// The X-ray or MIP values, row-major, of a frame whose pixels travel
    /// as values ([`PixelFormat::carries_values`]): `rgba` is their mapping.
    values: Option<Vec<f32>>,
    /// The mapping the values are shown with, when it is not the frame's
    /// own (see [`Self::remap`]).
    shown: Option<Shading>,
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
        let format = start.view.pixel_format;
        let float = (format == PixelFormat::Rgba8Float).then(|| vec![[0.0; 4]; pixels]);
        let values = format
            .carries_values(&start.rendering.shading)
            .then(|| vec![0.0; pixels]);
        Self {
            start,
            order,
            slots,
            rgba: vec![0; pixels * 4],
            float,
            values,
            shown: None,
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
        let shading = self.shown.as_ref().unwrap_or(&self.start.rendering.shading);
        for (position, bytes) in positions.into_iter().zip(pixels) {
            let pixel = self.order.pixel(position) as usize;
            let (mut display, float) = format.split(bytes);
            if let Some(values) = &mut self.values {
                values[pixel] = f32::from_le_bytes(display);
                display = shading.value_rgba8(values[pixel]);
            }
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

/// Why [`FrameAssembler::remap`] cannot show a frame with other settings.
#[derive(Debug, PartialEq, Eq)]
pub enum NotRemapped {
    /// Its pixels are colours, not values (volume, iso, or a format other
    /// than `Value`).
    NoValues,
    /// The settings change more than the mapping of the values: a new
    /// frame must be rendered.
    OtherValues,
}

impl FrameAssembler {
    /// The shading the frame is shown with: its own, or the mapping it was
    /// last [remapped](Self::remap) to.
    pub fn shading_shown(&self) -> &Shading {
        self.shown.as_ref().unwrap_or(&self.start.rendering.shading)
    }

    /// The rendering the frame is shown with (see [`Self::shading_shown`]).
    pub fn rendering_shown(&self) -> Rendering {
        Rendering {
            shading: self.shading_shown().clone(),
            ..self.start.rendering.clone()
        }
    }

    /// Shows the frame as one of `rendering` by mapping its values again,
    /// at once and without a new frame, if its pixels are values and
    /// `rendering` differs from the frame's only in how they are mapped
    /// ([`Rendering::differs_only_in_mapping`]). Whether the frame keeps
    /// the display bound of `rendering` is
    /// [`Rendering::mapping_keeps_bound`]'s to say.
    pub fn remap(&mut self, rendering: &Rendering) -> Result<(), NotRemapped> {
        let Some(values) = &self.values else {
            return Err(NotRemapped::NoValues);
        };
        if !self.start.rendering.differs_only_in_mapping(rendering) {
            return Err(NotRemapped::OtherValues);
        }
        let shading = &rendering.shading;
        for (pixel, &value) in values.iter().enumerate() {
            if self.received[pixel] {
                self.rgba[pixel * 4..pixel * 4 + 4].copy_from_slice(&shading.value_rgba8(value));
            }
        }
        self.shown = (*shading != self.start.rendering.shading).then(|| shading.clone());
        Ok(())
    }

    /// Whether [`Self::float_pixels`] has any.
    pub fn has_float_pixels(&self) -> bool {
        self.float.is_some() || self.values.is_some()
    }

    /// The float pixels, as an EXR holds them, if the frame has them: those
    /// of the float format, or a value frame's values in R, G and B with
    /// alpha 1 (as `render-node render` writes X-ray and MIP).
    pub fn float_pixels(&self) -> Option<Vec<[f32; 4]>> {
        match (&self.float, &self.values) {
            (Some(float), _) => Some(float.clone()),
            (None, Some(values)) => Some(values.iter().map(|&v| [v, v, v, 1.0]).collect()),
            (None, None) => None,
        }
    }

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

    /// A one-rank frame of `start(1, 1)` in `format` with `shading`, every
    /// pixel's value (or display bytes) from `pixel`.
    fn whole_frame(
        format: crate::message::PixelFormat,
        shading: Shading,
        pixel: impl Fn(u32) -> [u8; 4],
    ) -> FrameAssembler {
        let mut start = start(1, 1);
        start.view.pixel_format = format;
        start.rendering.shading = shading;
        let mut frame = FrameAssembler::new(start);
        let rays = frame.slots().rays_of(0);
        let batch = PixelBatch {
            epoch: 1,
            rank: 0,
            first_slot: 0,
            format,
            rgba: (0..rays as u32).flat_map(&pixel).collect(),
        };
        assert_eq!(frame.apply(&batch), Ok(Applied::Stored));
        assert!(frame.is_complete());
        frame
    }

    #[test]
    fn a_value_frame_is_mapped_here_and_again_with_a_new_exposure_and_colour_map() {
        use crate::message::PixelFormat;
        use crate::rendering::{Colormap, Mode};
        let value = |slot: u32| 0.01 * slot as f32 - 0.1;
        let frame_of = |shading: &Shading| {
            whole_frame(PixelFormat::Value, shading.clone(), |slot| {
                value(slot).to_le_bytes()
            })
        };
        let xray = Shading::default();
        let mut frame = frame_of(&xray);
        // One rank: slot t is order position t.
        let mapped = |frame: &FrameAssembler, shading: &Shading| {
            (0..45u32).all(|slot| {
                let at = frame.order.pixel(slot as u64) as usize * 4;
                frame.rgba[at..at + 4] == shading.value_rgba8(value(slot))
            })
        };
        assert!(mapped(&frame, &xray));
        let float = frame.float_pixels().unwrap();
        let seventh = frame.order.pixel(7) as usize;
        assert_eq!(float[seventh], [value(7), value(7), value(7), 1.0]);

        let mut new = frame.start.rendering.clone();
        new.shading.exposure = 2.5;
        new.shading.colormap = Colormap::Inferno;
        new.shading.signed = true;
        let done = frame.done;
        assert_eq!(frame.remap(&new), Ok(()));
        assert!(mapped(&frame, &new.shading), "the new mapping, at once");
        assert_eq!((frame.done, frame.epoch()), (done, 1), "no new frame");
        assert_eq!(frame.rendering_shown(), new);
        assert_eq!(*frame.shading_shown(), new.shading);
        // The same image as a frame rendered with the new mapping.
        assert_eq!(frame.rgba, frame_of(&new.shading).rgba);
        // Back to the frame's own.
        let own = frame.start.rendering.clone();
        assert_eq!(frame.remap(&own), Ok(()));
        assert!(mapped(&frame, &xray));

        let mut mip = own.clone();
        mip.shading.mode = Mode::Mip;
        assert_eq!(frame.remap(&mip), Err(NotRemapped::OtherValues));
        assert!(mapped(&frame, &xray), "a refused remap changes nothing");
    }

    #[test]
    fn volume_pixels_in_the_value_format_are_colours_with_nothing_to_map() {
        use crate::message::PixelFormat;
        use crate::rendering::Mode;
        let volume = Shading {
            mode: Mode::Volume,
            ..Shading::default()
        };
        let mut frame = whole_frame(PixelFormat::Value, volume, |slot| [slot as u8, 2, 3, 255]);
        let ninth = frame.order.pixel(9) as usize * 4;
        assert_eq!(frame.rgba[ninth..ninth + 4], [9, 2, 3, 255]);
        assert_eq!(frame.float_pixels(), None);
        let mut brighter = frame.start.rendering.clone();
        brighter.shading.exposure = 9.0;
        assert_eq!(frame.remap(&brighter), Err(NotRemapped::NoValues));
        // Nor does an RGBA8 X-ray frame have values.
        let mut xray = whole_frame(PixelFormat::Rgba8, Shading::default(), |_| [1; 4]);
        let mut brighter = xray.start.rendering.clone();
        brighter.shading.exposure = 9.0;
        assert_eq!(xray.remap(&brighter), Err(NotRemapped::NoValues));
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
        let format = proptest::sample::select(vec![
            crate::message::PixelFormat::Rgba8,
            crate::message::PixelFormat::Rgba8Float,
            crate::message::PixelFormat::Value,
        ]);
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
            format,
            tolerance,
            display_tolerance,
        )
            .prop_map(
                |(epoch, width, height, ranks, selector, format, tolerance, display_tolerance)| {
                    let mut s = start(epoch, ranks);
                    s.view.width = width;
                    s.view.height = height;
                    s.selector = selector;
                    s.view.pixel_format = format;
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
            1 => Just(Some(crate::message::PixelFormat::Value)),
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
