//! The transfer-function editor: the volume mode's control points drawn as
//! density over data value, on top of the relay's histogram of the data
//! (log counts, so that a thin feature is not lost next to empty space),
//! with the colour ramp beneath. Drag a point to move it, click empty space
//! to add one, right-click a point to remove it; the selected point's
//! colour and numbers are edited below the plot. A point whose value lies
//! outside the plotted range (the data's) is drawn at the edge it is beyond,
//! ringed, with an arrow pointing out, rather than lost: it can still be picked,
//! and dragged in.
//!
//! Every edit keeps the function valid (values strictly increasing,
//! densities finite and >= 0, colours in [0, 1]), so the window can send it
//! as it is.

use eframe::egui::{self, Color32, Pos2, Rect, Sense, Stroke};
use protocol::rendering::{transfer, ControlPoint, MAX_CONTROL_POINTS};

/// Pointer distance, in points, within which a press picks a point.
const PICK_RADIUS: f32 = 8.0;

/// The plot's mapping between (value, density) and screen points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plot {
    pub rect: Rect,
    /// The data values along x, low to high.
    pub range: [f64; 2],
    /// The density at the top edge.
    pub density_max: f64,
}

/// Which edge of the plot a value outside its range is beyond.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Beyond {
    Low,
    High,
}

impl Plot {
    /// Where (value, density) is drawn: clamped to the plot, so a point
    /// beyond the range sits on its edge (see [`Plot::beyond`]).
    pub fn screen_at(&self, value: f64, density: f64) -> Pos2 {
        let along = ((value - self.range[0]) / (self.range[1] - self.range[0])).clamp(0.0, 1.0);
        let up = (density / self.density_max).clamp(0.0, 1.0);
        Pos2::new(
            self.rect.left() + (along as f32) * self.rect.width(),
            self.rect.bottom() - (up as f32) * self.rect.height(),
        )
    }

    /// Whether `value` is outside the plotted range, and on which side.
    pub fn beyond(&self, value: f64) -> Option<Beyond> {
        if value < self.range[0] {
            Some(Beyond::Low)
        } else if value > self.range[1] {
            Some(Beyond::High)
        } else {
            None
        }
    }

    /// The (value, density) under `pos`, clamped to the plot.
    pub fn value_at(&self, pos: Pos2) -> (f64, f64) {
        let along = ((pos.x - self.rect.left()) / self.rect.width()).clamp(0.0, 1.0) as f64;
        let up = ((self.rect.bottom() - pos.y) / self.rect.height()).clamp(0.0, 1.0) as f64;
        (
            self.range[0] + along * (self.range[1] - self.range[0]),
            up * self.density_max,
        )
    }
}

/// What the editor remembers between frames.
#[derive(Debug, Default)]
pub struct TransferEditor {
    pub selected: Option<usize>,
    /// The density scale, kept while a point is dragged so that the plot
    /// does not move under the pointer.
    density_max: Option<f64>,
    /// Where the plot was drawn last (tests point at it).
    pub(crate) last_plot: Option<Plot>,
}

/// The smallest 1, 2 or 5 times a power of ten that is at least `x`.
pub fn nice_ceiling(x: f64) -> f64 {
    let power = 10f64.powf(x.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * power)
        .find(|&c| c >= x)
        .unwrap_or(10.0 * power)
}

/// Moves point `i` to (value, density), keeping the values strictly
/// increasing: a point never passes its neighbours.
pub fn move_point(points: &mut [ControlPoint], i: usize, value: f64, density: f64) {
    let gap = |a: f64| a.abs().max(1.0) * 1e-9;
    let low = i
        .checked_sub(1)
        .map(|j| points[j].value + gap(points[j].value));
    let high = points.get(i + 1).map(|p| p.value - gap(p.value));
    let mut value = value;
    if let Some(low) = low {
        value = value.max(low);
    }
    if let Some(high) = high {
        value = value.min(high);
    }
    points[i].value = value;
    points[i].density = density.max(0.0);
}

/// Inserts a point at `value` with the function's colour there, unless one
/// is already at that value or the function is full; returns its index.
pub fn insert_point(points: &mut Vec<ControlPoint>, value: f64, density: f64) -> Option<usize> {
    if points.len() >= MAX_CONTROL_POINTS || points.iter().any(|p| p.value == value) {
        return None;
    }
    let (color, _) = transfer::at(points, value);
    let at = points.partition_point(|p| p.value < value);
    points.insert(
        at,
        ControlPoint {
            value,
            color,
            density: density.max(0.0),
        },
    );
    Some(at)
}

/// Most bars drawn: a relay sends 64 bins, but a longer histogram must not
/// cost the window a shape per bin and frame.
pub const MAX_BARS: usize = 256;

/// `histogram` as at most [`MAX_BARS`] bars, adjacent bins summed.
pub fn bars(histogram: &[u64]) -> Vec<u64> {
    let per_bar = histogram.len().div_ceil(MAX_BARS).max(1);
    histogram
        .chunks(per_bar)
        .map(|bins| bins.iter().fold(0u64, |sum, &c| sum.saturating_add(c)))
        .collect()
}

fn color32(rgb: [f64; 3]) -> Color32 {
    let [r, g, b] = rgb.map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8);
    Color32::from_rgb(r, g, b)
}

/// The colour of what lies outside the plotted range.
const BEYOND_COLOR: Color32 = Color32::from_rgb(255, 150, 40);

/// A ring round a point drawn at the edge and an arrow beside it pointing
/// out of the plot: the point's value is further that way.
fn beyond_marker(painter: &egui::Painter, at: Pos2, side: Beyond) {
    let out = match side {
        Beyond::Low => -1.0,
        Beyond::High => 1.0,
    };
    // Inside the plot (outside it would be clipped), pointing at the edge.
    let tip = Pos2::new(at.x - out * 8.5, at.y);
    let base = at.x - out * 16.0;
    let arrow = vec![
        tip,
        Pos2::new(base, at.y - 4.5),
        Pos2::new(base, at.y + 4.5),
    ];
    painter.add(egui::Shape::convex_polygon(
        arrow,
        BEYOND_COLOR,
        Stroke::NONE,
    ));
    painter.circle_stroke(at, 7.0, Stroke::new(1.5, BEYOND_COLOR));
}

impl TransferEditor {
    /// Shows the editor for `points` over the data values `range`, with
    /// `histogram` (equal bins over `range`) behind; true if they changed.
    pub fn show(
        &mut self,
        ui: &mut egui::Ui,
        points: &mut Vec<ControlPoint>,
        range: [f64; 2],
        histogram: &[u64],
    ) -> bool {
        let width = ui.available_width();
        let (rect, _) = ui.allocate_exact_size(egui::vec2(width, 120.0), Sense::hover());
        // Points sit on the edges too (density 0 is the bottom edge): the
        // pointer may pick them from just outside.
        let response = ui.interact(
            rect.expand(PICK_RADIUS),
            ui.scope_id().with("transfer function plot"),
            Sense::click_and_drag(),
        );
        let highest = points.iter().map(|p| p.density).fold(0.0, f64::max);
        let density_max = match (response.dragged(), self.density_max) {
            (true, Some(kept)) => kept,
            _ => nice_ceiling((highest * 1.25).max(1.0)),
        };
        self.density_max = Some(density_max);
        let plot = Plot {
            rect,
            range,
            density_max,
        };
        self.last_plot = Some(plot);
        if self.selected.is_some_and(|i| i >= points.len()) {
            self.selected = None;
        }
        let changed = self.interact(&response, &plot, points);
        self.paint(ui, &plot, points, histogram);
        changed | self.selected_point(ui, points)
    }

    fn nearest(plot: &Plot, points: &[ControlPoint], pos: Pos2) -> Option<usize> {
        let distance = |p: &ControlPoint| plot.screen_at(p.value, p.density).distance(pos);
        (0..points.len())
            .min_by(|&a, &b| distance(&points[a]).total_cmp(&distance(&points[b])))
            .filter(|&i| distance(&points[i]) <= PICK_RADIUS)
    }

    fn interact(
        &mut self,
        response: &egui::Response,
        plot: &Plot,
        points: &mut Vec<ControlPoint>,
    ) -> bool {
        let Some(pos) = response.interact_pointer_pos() else {
            return false;
        };
        if response.drag_started() {
            self.selected = Self::nearest(plot, points, pos);
        }
        if response.dragged() {
            if let Some(i) = self.selected {
                let (value, density) = plot.value_at(pos);
                let before = points[i];
                move_point(points, i, value, density);
                return points[i] != before;
            }
            return false;
        }
        if response.secondary_clicked() {
            if let Some(i) = Self::nearest(plot, points, pos) {
                if points.len() > 1 {
                    points.remove(i);
                    self.selected = None;
                    return true;
                }
            }
            return false;
        }
        if response.clicked() {
            if let Some(i) = Self::nearest(plot, points, pos) {
                self.selected = Some(i);
                return false;
            }
            let (value, density) = plot.value_at(pos);
            self.selected = insert_point(points, value, density);
            return self.selected.is_some();
        }
        false
    }

    fn paint(&self, ui: &mut egui::Ui, plot: &Plot, points: &[ControlPoint], histogram: &[u64]) {
        let painter = ui.painter_at(plot.rect.expand(PICK_RADIUS));
        let rect = plot.rect;
        painter.rect_filled(rect, 2.0, ui.visuals().extreme_bg_color);
        let histogram = bars(histogram);
        let tallest = histogram.iter().copied().max().unwrap_or(0);
        if tallest > 0 {
            let bar_width = rect.width() / histogram.len() as f32;
            let log_tallest = (1.0 + tallest as f32).ln();
            for (bin, &count) in histogram.iter().enumerate() {
                let height = (1.0 + count as f32).ln() / log_tallest * rect.height();
                let left = rect.left() + bin as f32 * bar_width;
                let bar = Rect::from_min_max(
                    Pos2::new(left, rect.bottom() - height),
                    Pos2::new(left + bar_width, rect.bottom()),
                );
                painter.rect_filled(bar, 0.0, Color32::from_gray(70));
            }
        }
        // The density curve, constant beyond the first and last points.
        if let (Some(first), Some(last)) = (points.first(), points.last()) {
            let mut line = vec![Pos2::new(
                rect.left(),
                plot.screen_at(first.value, first.density).y,
            )];
            line.extend(points.iter().map(|p| plot.screen_at(p.value, p.density)));
            line.push(Pos2::new(
                rect.right(),
                plot.screen_at(last.value, last.density).y,
            ));
            painter.line(line, Stroke::new(1.5, Color32::WHITE));
        }
        for (i, p) in points.iter().enumerate() {
            let outline = match self.selected == Some(i) {
                true => Stroke::new(2.5, Color32::YELLOW),
                false => Stroke::new(1.0, Color32::WHITE),
            };
            let at = plot.screen_at(p.value, p.density);
            painter.circle(at, 5.0, color32(p.color), outline);
            if let Some(side) = plot.beyond(p.value) {
                beyond_marker(&painter, at, side);
            }
        }
        // The colour ramp, along the bottom edge.
        let (ramp, _) = ui.allocate_exact_size(egui::vec2(rect.width(), 10.0), Sense::hover());
        let steps = 96;
        for k in 0..steps {
            let along = (k as f64 + 0.5) / steps as f64;
            let value = plot.range[0] + along * (plot.range[1] - plot.range[0]);
            let (color, _) = transfer::at(points, value);
            let left = ramp.left() + k as f32 * ramp.width() / steps as f32;
            let cell = Rect::from_min_max(
                Pos2::new(left, ramp.top()),
                Pos2::new(left + ramp.width() / steps as f32 + 0.5, ramp.bottom()),
            );
            ui.painter().rect_filled(cell, 0.0, color32(color));
        }
    }

    /// The selected point's colour, value and density (a point outside the
    /// plotted range says so).
    fn selected_point(&mut self, ui: &mut egui::Ui, points: &mut [ControlPoint]) -> bool {
        let Some(i) = self.selected else {
            ui.label("click to add a point, drag to move, right-click to remove");
            return false;
        };
        let mut changed = false;
        ui.horizontal_wrapped(|ui| {
            ui.label(format!("point {}", i + 1));
            if self
                .last_plot
                .and_then(|plot| plot.beyond(points[i].value))
                .is_some()
            {
                ui.colored_label(BEYOND_COLOR, "outside the data's range");
            }
            changed |= crate::settings::rgb_button(ui, &mut points[i].color);
            let (mut value, mut density) = (points[i].value, points[i].density);
            let value_changed = ui
                .add(
                    egui::DragValue::new(&mut value)
                        .speed(0.01)
                        .prefix("value "),
                )
                .changed();
            let density_changed = ui
                .add(
                    egui::DragValue::new(&mut density)
                        .speed(0.1)
                        .range(0.0..=1e6)
                        .prefix("density "),
                )
                .changed();
            if value_changed || density_changed {
                move_point(points, i, value, density);
                changed = true;
            }
        });
        changed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(value: f64, density: f64) -> ControlPoint {
        ControlPoint {
            value,
            color: [value.clamp(0.0, 1.0); 3],
            density,
        }
    }

    #[test]
    fn the_plot_maps_values_and_densities_both_ways() {
        let plot = Plot {
            rect: Rect::from_min_max(Pos2::new(10.0, 20.0), Pos2::new(110.0, 70.0)),
            range: [-1.0, 3.0],
            density_max: 50.0,
        };
        assert_eq!(plot.screen_at(-1.0, 0.0), Pos2::new(10.0, 70.0));
        assert_eq!(plot.screen_at(3.0, 50.0), Pos2::new(110.0, 20.0));
        let (value, density) = plot.value_at(Pos2::new(35.0, 45.0));
        assert!((value - 0.0).abs() < 1e-6 && (density - 25.0).abs() < 1e-6);
        // Beyond the plot is clamped to its edges.
        assert_eq!(plot.value_at(Pos2::new(500.0, -500.0)), (3.0, 50.0));
    }

    #[test]
    fn a_moved_point_never_passes_its_neighbours_nor_goes_below_zero() {
        let mut points = vec![point(0.0, 1.0), point(0.5, 2.0), point(1.0, 3.0)];
        move_point(&mut points, 1, 7.0, -4.0);
        assert!(points[1].value < 1.0 && points[1].value > 0.99);
        assert_eq!(points[1].density, 0.0);
        move_point(&mut points, 1, -7.0, 5.0);
        assert!(points[1].value > 0.0 && points[1].value < 0.01);
        // The ends move freely outwards.
        move_point(&mut points, 0, -3.0, 1.0);
        move_point(&mut points, 2, 9.0, 1.0);
        assert_eq!((points[0].value, points[2].value), (-3.0, 9.0));
        let sorted = points.windows(2).all(|w| w[0].value < w[1].value);
        assert!(sorted);
        assert!(transfer::validate(&points).is_ok());
    }

    #[test]
    fn an_inserted_point_takes_the_colour_there_and_keeps_the_order() {
        let mut points = vec![point(0.0, 1.0), point(1.0, 3.0)];
        assert_eq!(insert_point(&mut points, 0.25, 9.0), Some(1));
        assert_eq!(points[1].color, [0.25; 3]);
        assert_eq!(points[1].density, 9.0);
        assert_eq!(insert_point(&mut points, 0.25, 1.0), None);
        assert_eq!(insert_point(&mut points, -1.0, 1.0), Some(0));
        assert!(transfer::validate(&points).is_ok());
        let mut full = (0..MAX_CONTROL_POINTS)
            .map(|i| point(i as f64, 0.0))
            .collect();
        assert_eq!(insert_point(&mut full, 0.5, 1.0), None);
    }

    #[test]
    fn a_long_histogram_is_drawn_as_at_most_max_bars_with_every_count() {
        assert_eq!(bars(&[1, 2, 3]), [1, 2, 3]);
        let long = vec![1u64; 100_000];
        let drawn = bars(&long);
        assert!(drawn.len() <= MAX_BARS);
        assert_eq!(drawn.iter().sum::<u64>(), 100_000);
        assert_eq!(bars(&[u64::MAX, u64::MAX]), [u64::MAX, u64::MAX]);
        assert_eq!(bars(&vec![u64::MAX; 1000]).iter().max(), Some(&u64::MAX));
    }

    #[test]
    fn density_scales_are_round_numbers_at_or_above() {
        for (x, ceiling) in [
            (1.0, 1.0),
            (1.2, 2.0),
            (3.0, 5.0),
            (75.0, 100.0),
            (0.03, 0.05),
        ] {
            assert!((nice_ceiling(x) - ceiling).abs() < 1e-12, "{x}");
        }
    }

    #[test]
    fn points_beyond_the_range_are_drawn_at_its_edge_and_known_to_be_beyond() {
        let plot = Plot {
            rect: Rect::from_min_max(Pos2::new(10.0, 20.0), Pos2::new(110.0, 70.0)),
            range: [0.0, 1.0],
            density_max: 10.0,
        };
        assert_eq!(plot.screen_at(-5.0, 5.0), Pos2::new(10.0, 45.0));
        assert_eq!(plot.screen_at(1e300, 5.0), Pos2::new(110.0, 45.0));
        assert_eq!(plot.screen_at(0.5, 1e9), Pos2::new(60.0, 20.0));
        assert_eq!(plot.beyond(-5.0), Some(Beyond::Low));
        assert_eq!(plot.beyond(1.5), Some(Beyond::High));
        assert_eq!(plot.beyond(0.0), None);
        assert_eq!(plot.beyond(1.0), None);
    }
}
