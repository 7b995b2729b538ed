//! The window's side of the slice player ([`crate::player`]): what is on
//! screen, and each step's slice value sent as a rendering change. Kept
//! apart from `app.rs`, which only calls in here.

use super::ViewerApp;
use crate::dimensions::{editable_reduction, frame_reduction, volume_name};
use crate::player::Shown;
use protocol::rendering::AxisUse;

/// The preview on screen: its frame's epoch and how many pixels it was
/// made of.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct OnScreen {
    pub epoch: u64,
    pub pixels: u64,
}

impl ViewerApp {
    /// The data's axes (3 until the relay says otherwise).
    pub(super) fn dimensions(&self) -> usize {
        self.dataset.as_ref().map_or(3, |f| f.dimensions as usize)
    }

    /// The frame on screen as the player sees it: `None` while the texture
    /// is of an older frame than the newest one started.
    fn shown(&self, axis: usize) -> Option<Shown> {
        let frame = self.reception.frame.as_ref()?;
        let on_screen = self.on_screen.filter(|s| s.epoch == frame.epoch())?;
        let reduction = frame_reduction(&frame.start.rendering, self.dimensions());
        let slice = match reduction.and_then(|r| r.axes.get(axis).copied()) {
            Some(AxisUse::Slice(value)) => Some(value),
            _ => None,
        };
        Some(Shown {
            epoch: on_screen.epoch,
            slice,
            fraction: on_screen.pixels as f64 / frame.total().max(1) as f64,
        })
    }

    /// Once per UI frame: when the player steps, asks for its axis at the
    /// step's value (the rendering being steered to, otherwise unchanged).
    /// It stops if its axis is no longer a slice or marginal.
    pub(super) fn play(&mut self, ctx: &eframe::egui::Context) {
        self.scripted_start();
        let Some(before) = self.settings.dimensions.player.step() else {
            return;
        };
        let dimensions = self.dimensions();
        let axis = self.settings.dimensions.player.axis;
        let (Some(view), Some(mut rendering)) = (self.steered_view(), self.steered_rendering())
        else {
            return;
        };
        let mut reduction = editable_reduction(&rendering, dimensions);
        let free = reduction
            .axes
            .get(axis)
            .is_some_and(|&a| volume_name(a).is_none());
        if dimensions <= 3 || !free {
            self.settings.dimensions.player.stop();
            return;
        }
        let newest = self.reception.frame.as_ref().map(|f| f.epoch());
        let shown = self.shown(axis);
        let value_before = self.settings.dimensions.player.value(before);
        if let Some(value) = self.settings.dimensions.player.next(newest, shown) {
            reduction.axes[axis] = AxisUse::Slice(value);
            rendering.reduction = Some(reduction);
            self.want(view, rendering);
        }
        let player = &self.settings.dimensions.player;
        // `--play`: the step just left was on screen, far enough along.
        let (Some(_), Some(shown)) = (self.scripted_play, shown) else {
            return;
        };
        if player.step() == Some(before) {
            return;
        }
        let frame = self.reception.frame.as_ref();
        crate::say!(
            "slice player: step {} of {} (axis {axis} at {value_before}) shown, epoch {}, {:.1} % of the frame, complete: {}",
            before + 1,
            player.steps,
            shown.epoch,
            100.0 * shown.fraction,
            frame.is_some_and(|f| f.epoch() == shown.epoch && f.is_complete())
        );
        if player.step().is_none() {
            crate::say!("slice player: stopped");
            ctx.send_viewport_cmd(eframe::egui::ViewportCommand::Close);
        }
    }

    /// `--play`: once the first frame is on screen, Play on the first
    /// axis the player may step, from its current value.
    fn scripted_start(&mut self) {
        if self.scripted_play != Some(false) || self.on_screen.is_none() {
            return;
        }
        let Some(rendering) = self.steered_rendering() else {
            return;
        };
        let reduction = editable_reduction(&rendering, self.dimensions());
        let Some(axis) =
            (0..reduction.axes.len()).find(|&a| volume_name(reduction.axes[a]).is_none())
        else {
            return;
        };
        self.scripted_play = Some(true);
        let player = &mut self.settings.dimensions.player;
        player.axis = axis;
        player.play_on(&reduction);
        crate::say!(
            "slice player: playing axis {axis} in {} steps",
            player.steps
        );
    }
}
