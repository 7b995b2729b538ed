//! The window's frame status: the percentage complete, rays/s, elapsed and
//! estimated remaining time (or the frame time when done), the tolerances
//! the frame was rendered with, and a strip with one bar per render rank,
//! its share of the frame done: the load balance, live.

use eframe::egui;
use protocol::assemble::FrameAssembler;
use protocol::{FrameDone, Progress, Rendering};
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
        // One line, as tall as before: the timing, then the tolerances.
        ui.label(format!(
            "{}  ·  {}",
            self.timing(),
            tolerances(&frame.start.rendering)
        ))
        .on_hover_text(
            "after the timing, the tolerances this frame was rendered with: on the \
             display, in 8-bit steps, and in data units (the stricter one holds); \
             exact: both are 0",
        );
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

/// The tolerances `rendering` lets the renderer use, for the status line:
/// "±0.5 step" (display, in 8-bit steps), "±0.001 data units", both, or
/// "exact" when both are 0.
pub fn tolerances(rendering: &Rendering) -> String {
    let display = rendering.display_tolerance;
    let data = rendering.tolerance;
    let display = (display != 0.0).then(|| {
        let unit = if display > 1.0 { "steps" } else { "step" };
        format!("±{} {unit}", short(display))
    });
    let data = (data != 0.0).then(|| format!("±{} data units", short(data)));
    match (display, data) {
        (None, None) => "exact".into(),
        (Some(one), None) | (None, Some(one)) => one,
        (Some(display), Some(data)) => format!("{display}, {data}"),
    }
}

/// `x` with about 3 significant digits, no trailing zeros; tiny and huge
/// magnitudes in exponent form.
fn short(x: f64) -> String {
    let magnitude = x.abs();
    if !(1e-3..1e5).contains(&magnitude) {
        let text = format!("{x:.2e}");
        // "1.00e-9" -> "1e-9", "2.50e-4" -> "2.5e-4"
        return match text.split_once('e') {
            Some((mantissa, exponent)) if mantissa.contains('.') => format!(
                "{}e{exponent}",
                mantissa.trim_end_matches('0').trim_end_matches('.')
            ),
            _ => text,
        };
    }
    let decimals = (2 - magnitude.log10().floor() as i32).max(0) as usize;
    let text = format!("{x:.decimals$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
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

#[cfg(test)]
mod tests {
    use super::*;

    fn with(tolerance: f64, display_tolerance: f64) -> String {
        tolerances(&Rendering {
            tolerance,
            display_tolerance,
            ..Rendering::default()
        })
    }

    #[test]
    fn the_status_names_the_frames_tolerances_or_says_exact() {
        assert_eq!(tolerances(&Rendering::default()), "±0.5 step");
        assert_eq!(with(0.0, 0.0), "exact");
        assert_eq!(with(0.0, 1.0), "±1 step");
        assert_eq!(with(0.0, 2.5), "±2.5 steps");
        assert_eq!(with(0.0, 255.0), "±255 steps");
        assert_eq!(with(1e-3, 0.0), "±0.001 data units");
        assert_eq!(with(0.0125, 0.25), "±0.25 step, ±0.0125 data units");
        assert_eq!(with(1e-9, 0.0), "±1e-9 data units");
        assert_eq!(with(2.5e-4, 0.0), "±2.5e-4 data units");
        assert_eq!(with(123456.0, 0.0), "±1.23e5 data units");
        assert_eq!(with(1.0 / 3.0, 0.0), "±0.333 data units");
        assert_eq!(with(42.0, 0.0), "±42 data units");
    }
}
