//! The window's frame status: the percentage complete, rays/s, elapsed and
//! estimated remaining time (or the frame time when done), and a strip with
//! one bar per render rank, its share of the frame done: the load balance,
//! live.

use eframe::egui;
use protocol::assemble::FrameAssembler;
use protocol::{FrameDone, Progress};
use std::time::Instant;

/// What the status shows of one frame.
pub struct FrameStatus<'a> {
    pub frame: &'a FrameAssembler,
    /// The relay's newest progress report of this frame.
    pub progress: Option<&'a Progress>,
    /// When this viewer saw the frame start.
    pub started: Option<Instant>,
    pub done: Option<&'a FrameDone>,
}

impl FrameStatus<'_> {
    pub fn show(&self, ui: &mut egui::Ui) {
        let frame = self.frame;
        let fraction = frame.fraction_done() as f32;
        ui.add(egui::ProgressBar::new(fraction).text(format!(
            "{:.1}% complete ({}/{} pixels, epoch {})",
            fraction * 100.0,
            frame.done,
            frame.total(),
            frame.epoch()
        )));
        ui.label(self.timing());
        if let Some(progress) = self.progress {
            rank_strip(ui, frame, progress);
        }
    }

    fn timing(&self) -> String {
        if let Some(done) = self.done {
            return format!("frame time {} ms", done.elapsed_ms);
        }
        let elapsed = self.started.map_or(0.0, |t| t.elapsed().as_secs_f64());
        let Some(progress) = self.progress.filter(|p| p.rays_per_second > 0.0) else {
            return format!("elapsed {elapsed:.1} s");
        };
        let left =
            (progress.total - progress.rank_done.iter().sum::<u64>().min(progress.total)) as f64;
        format!(
            "{:.2} M rays/s, elapsed {elapsed:.1} s, about {:.1} s left",
            progress.rays_per_second / 1e6,
            left / progress.rays_per_second
        )
    }
}

/// One bar per render rank, filled to the share of its rays delivered.
fn rank_strip(ui: &mut egui::Ui, frame: &FrameAssembler, progress: &Progress) {
    let ranks = progress.rank_done.len().max(1);
    let (rect, response) =
        ui.allocate_exact_size(egui::vec2(ui.available_width(), 14.0), egui::Sense::hover());
    let painter = ui.painter_at(rect);
    let width = rect.width() / ranks as f32;
    let visuals = ui.visuals();
    for (r, &done) in progress.rank_done.iter().enumerate() {
        let share = frame.slots().rays_of(r as u32).max(1) as f32;
        let filled = (done as f32 / share).clamp(0.0, 1.0);
        let left = rect.left() + r as f32 * width;
        let slot = egui::Rect::from_min_size(
            egui::pos2(left, rect.top()),
            egui::vec2(width, rect.height()),
        );
        painter.rect_filled(slot.shrink(0.5), 0.0, visuals.extreme_bg_color);
        let bar = egui::Rect::from_min_max(
            egui::pos2(slot.left(), slot.bottom() - filled * slot.height()),
            slot.right_bottom(),
        );
        painter.rect_filled(bar.shrink(0.5), 0.0, visuals.selection.bg_fill);
    }
    response.on_hover_text(format!(
        "rays delivered per render rank, of its share: {}",
        progress
            .rank_done
            .iter()
            .enumerate()
            .map(|(r, d)| format!("{}: {d}/{}", r + 1, frame.slots().rays_of(r as u32)))
            .collect::<Vec<_>>()
            .join(", ")
    ));
}
