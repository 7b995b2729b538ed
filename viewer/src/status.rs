//! The window's frame status: the percentage complete, rays/s, elapsed and
//! estimated remaining time (or the frame time when done), the tolerances
//! the frame was rendered with (and, of data of more than three axes, the
//! reduction it shows: its frame start's, not a setting still on its way),
//! and a strip with one bar per render rank,
//! its share of the frame done: the load balance, live.

use eframe::egui;
use protocol::assemble::FrameAssembler;
use protocol::{FrameDone, Progress, Rendering};
use std::time::Instant;

/// How long an incomplete frame may go without new pixels before the
/// status says so.
pub const STALLED_AFTER: std::time::Duration = std::time::Duration::from_secs(10);

/// What the status shows of one frame.
pub struct FrameStatus<'a> {
    pub frame: &'a FrameAssembler,
    /// The data's axes (from the welcome).
    pub dimensions: usize,
    /// The relay's newest progress report of this frame.
    pub progress: Option<&'a Progress>,
    /// When this viewer saw the frame start.
    pub started: Option<Instant>,
    /// When the frame's newest pixels arrived.
    pub last_pixels: Option<Instant>,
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
        // One line, as tall as before: the timing, the tolerances, the
        // reduction if there is one to name.
        let rendering = &frame.start.rendering;
        let mut line = format!("{}  ·  {}", self.timing(), tolerances(rendering));
        let mut hover = "after the timing, the tolerances this frame was rendered with: on the \
                         display, in 8-bit steps, and in data units (the stricter one holds); \
                         exact: both are 0"
            .to_string();
        if let Some(reduction) = crate::dimensions::frame_reduction(rendering, self.dimensions) {
            line += &format!("  ·  axes {}", reduction.describe());
            hover += "; then what each axis of the data is in the volume shown: x, y, z, \
                      fixed at a value, or ∫ (integrated over [0, 1])";
        }
        ui.label(line).on_hover_text(hover);
        if let Some(stalled) = self.stalled() {
            ui.colored_label(ui.visuals().warn_fg_color, stalled);
        }
        if let Some(progress) = self.progress {
            rank_strip(ui, frame, progress);
        }
    }

    /// Said when an incomplete frame has had no new pixels for
    /// [`STALLED_AFTER`]: the job may be stuck, or its rays very slow.
    pub fn stalled(&self) -> Option<String> {
        let quiet = self.last_pixels?.elapsed();
        (self.done.is_none() && quiet >= STALLED_AFTER).then(|| {
            format!(
                "no new pixels for {:.0} s: the job may be stalled (or its rays are very slow)",
                quiet.as_secs_f64().floor()
            )
        })
    }

    fn timing(&self) -> String {
        if let Some(done) = self.done {
            return format!("frame time {} ms", done.elapsed_ms);
        }
        let elapsed = self.started.map_or(0.0, |t| t.elapsed().as_secs_f64());
        let Some(progress) = self.progress.filter(|p| p.rays_per_second > 0.0) else {
            return format!("elapsed {elapsed:.1} s");
        };
        format!(
            "{} rays/s, elapsed {elapsed:.1} s, about {:.1} s left",
            rate(progress.rays_per_second),
            seconds_left(progress, self.frame.slots())
        )
    }
}

/// When the frame will be complete, in seconds from the relay's `progress`:
/// when its slowest rank will be, each going on at its own rate so far
/// (its rays delivered over the time the whole job took to deliver its
/// own), not the rays left over the job's rate, which a rank that is done
/// early makes optimistic.
pub fn seconds_left(progress: &Progress, slots: &protocol::order::Slots) -> f64 {
    let delivered: u64 = progress.rank_done.iter().sum();
    if delivered == 0 || progress.rays_per_second <= 0.0 {
        return f64::INFINITY;
    }
    let seconds_so_far = delivered as f64 / progress.rays_per_second;
    let rank_left = |(rank, &done): (usize, &u64)| {
        let left = slots.rays_of(rank as u32).saturating_sub(done);
        match (left, done) {
            (0, _) => 0.0,
            // A rank with nothing delivered yet: at the job's mean rate.
            (_, 0) => left as f64 * slots.ranks as f64 / progress.rays_per_second,
            _ => left as f64 * seconds_so_far / done as f64,
        }
    };
    progress
        .rank_done
        .iter()
        .enumerate()
        .map(rank_left)
        .fold(0.0, f64::max)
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

/// A rate with 3 significant digits and a k or M prefix: "18.4 k",
/// "1.25 M", "999" (below a thousand, whole numbers: fractions of a ray
/// per second say nothing).
pub fn rate(per_second: f64) -> String {
    if !per_second.is_finite() || per_second < 0.0 {
        return "?".into();
    }
    if per_second < 999.5 {
        return format!("{per_second:.0}");
    }
    // The prefix after rounding to 3 digits: 999 960 is "1.00 M", not
    // "1000 k".
    let (scaled, prefix) = if per_second < 999.5e3 {
        (per_second / 1e3, "k")
    } else if per_second < 999.5e6 {
        (per_second / 1e6, "M")
    } else {
        (per_second / 1e9, "G")
    };
    let decimals = match scaled {
        s if s < 9.995 => 2,
        s if s < 99.95 => 1,
        _ => 0,
    };
    format!("{scaled:.decimals$} {prefix}")
}

/// Height of the per-rank strip, in points: room for a rank number.
const STRIP_HEIGHT: f32 = 16.0;

/// One bar per render rank, filled to the share of its rays delivered,
/// each labelled with its MPI rank (render ranks are 1 to N; the relay is
/// 0) where the bar is wide enough; hovering a bar names its rank, its rays
/// so far and its share of the frame's rays.
fn rank_strip(ui: &mut egui::Ui, frame: &FrameAssembler, progress: &Progress) {
    let ranks = progress.rank_done.len().max(1);
    let (rect, response) = ui.allocate_exact_size(
        egui::vec2(ui.available_width(), STRIP_HEIGHT),
        egui::Sense::hover(),
    );
    let painter = ui.painter_at(rect);
    let width = rect.width() / ranks as f32;
    let visuals = ui.visuals();
    let font = egui::FontId::proportional(11.0);
    // Wide enough for the widest rank number, with a margin.
    let labelled = width >= 8.0 * format!("{ranks}").len() as f32 + 4.0;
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
        if labelled {
            painter.text(
                slot.center(),
                egui::Align2::CENTER_CENTER,
                format!("{}", r + 1),
                font.clone(),
                visuals.strong_text_color(),
            );
        }
    }
    let hovered = response
        .hover_pos()
        .map(|pos| (((pos.x - rect.left()) / width) as usize).min(ranks - 1));
    if let Some(r) = hovered.filter(|&r| r < progress.rank_done.len()) {
        response.on_hover_text(rank_line(frame, progress, r));
    }
}

/// "rank 2: 1200 of 16384 rays (25.0% of the frame's rays)".
fn rank_line(frame: &FrameAssembler, progress: &Progress, r: usize) -> String {
    let share = frame.slots().rays_of(r as u32);
    let total = frame.total().max(1);
    format!(
        "rank {}: {} of {share} rays ({:.1}% of the frame's rays)",
        r + 1,
        progress.rank_done[r],
        100.0 * share as f64 / total as f64
    )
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

    /// Ten seconds without new pixels in an incomplete frame say so; a
    /// complete frame, or one still receiving, says nothing.
    #[test]
    fn an_incomplete_frame_without_new_pixels_is_reported_as_stalled() {
        let start = protocol::FrameStart {
            epoch: 1,
            view: protocol::View {
                camera: protocol::Camera {
                    eye: [0.0, 0.0, 3.0],
                    target: [0.0; 3],
                    up: [0.0, 1.0, 0.0],
                    vertical_fov_deg: 30.0,
                    orthographic_height: None,
                },
                width: 8,
                height: 8,
                pixel_format: protocol::PixelFormat::Rgba8,
            },
            rendering: Rendering::default(),
            render_ranks: 1,
            selector: protocol::order::Selector::Shuffled,
        };
        let frame = FrameAssembler::new(start);
        let ago =
            |seconds: u64| Instant::now().checked_sub(std::time::Duration::from_secs(seconds));
        let status = |last_pixels, done| FrameStatus {
            frame: &frame,
            dimensions: 3,
            progress: None,
            started: ago(60),
            last_pixels,
            done,
        };
        let quiet = status(ago(12), None).stalled().expect("stalled");
        assert!(quiet.starts_with("no new pixels for 12 s"), "{quiet}");
        assert_eq!(status(ago(2), None).stalled(), None);
        let done = protocol::FrameDone {
            epoch: 1,
            pixels: 64,
            elapsed_ms: 5,
        };
        assert_eq!(status(ago(12), Some(&done)).stalled(), None);
    }

    /// Two ranks of 100 rays each: one done in the time the other did a
    /// quarter of its own. The job's rate (125 rays in 1 s) would say
    /// 75 rays left, 0.6 s; the slow rank needs 3 s more.
    #[test]
    fn the_time_left_is_the_slowest_ranks() {
        let slots = protocol::order::Slots::new(20, 10, 2, protocol::order::Selector::Linear);
        assert_eq!((slots.rays_of(0), slots.rays_of(1)), (100, 100));
        let progress = |rank_done: Vec<u64>, rays_per_second: f64| Progress {
            epoch: 1,
            done: rank_done.iter().sum(),
            total: 200,
            rank_done,
            rays_per_second,
        };
        let left = seconds_left(&progress(vec![100, 25], 125.0), &slots);
        assert!((left - 3.0).abs() < 1e-12, "{left}");
        // Balanced: the same as the job's rate says.
        let left = seconds_left(&progress(vec![50, 50], 100.0), &slots);
        assert!((left - 1.0).abs() < 1e-12, "{left}");
        // Done, and not started.
        assert_eq!(seconds_left(&progress(vec![100, 100], 200.0), &slots), 0.0);
        assert_eq!(
            seconds_left(&progress(vec![0, 0], 0.0), &slots),
            f64::INFINITY
        );
        // A rank with nothing yet goes at the mean rank's rate.
        let left = seconds_left(&progress(vec![50, 0], 50.0), &slots);
        assert!((left - 4.0).abs() < 1e-12, "{left}");
    }

    #[test]
    fn rates_have_three_significant_digits_and_a_prefix() {
        let cases = [
            (0.0, "0"),
            (7.4, "7"),
            (999.0, "999"),
            (999.6, "1.00 k"),
            (1234.0, "1.23 k"),
            (18_400.0, "18.4 k"),
            (20_000.0, "20.0 k"),
            (123_456.0, "123 k"),
            (999_400.0, "999 k"),
            (999_960.0, "1.00 M"),
            (1.25e6, "1.25 M"),
            (42.35e6, "42.4 M"),
            (3.2e9, "3.20 G"),
        ];
        for (per_second, text) in cases {
            assert_eq!(rate(per_second), text, "{per_second}");
        }
        for bad in [f64::NAN, f64::INFINITY, -1.0] {
            assert_eq!(rate(bad), "?", "{bad}");
        }
    }
}
