//! The colour legend: a colour bar with its value scale, drawn by the
//! window over the image's top-right corner with egui's painter (never into
//! the texture or a saved image). It describes the frame on screen, from
//! the rendering of the frame whose pixels the texture holds (the window
//! tells it with [`Legend::frame_shown`]), not a setting just changed and
//! not yet rendered, nor a frame started whose first picture is not up:
//! - X-ray and MIP: the colour map along the grey level `g`, ticks at nice
//!   values `v` of the line integral (X-ray) or the maximum (MIP), each
//!   placed at `g = 1 - exp(-k v)`, so they crowd towards the top, where
//!   `v = -ln(1 - g) / k` grows without bound;
//! - volume: the transfer function's colours along the data value, their
//!   opacity (in proportion to the density) over a chequerboard;
//! - iso-surfaces: each surface's colour at its value along the data range.
//!
//! [`scale`] works out what to draw (tested); [`Legend::paint`] draws it.

use crate::transfer_editor::nice_ceiling;
use eframe::egui::{self, Color32, FontId, Pos2, Rect, Stroke};
use protocol::rendering::{transfer, Mode, Shading};

/// Whether the legend is shown (the toolbar's toggle; on by default).
#[derive(Debug)]
pub struct Legend {
    pub shown: bool,
    /// The shading of the frame whose picture is on screen.
    on_screen: Option<Shading>,
    /// What was drawn last, None if nothing (tests read it).
    pub(crate) last_drawn: Option<Scale>,
    /// Where it was drawn, in points.
    pub(crate) last_rect: Option<Rect>,
}

impl Default for Legend {
    fn default() -> Self {
        Self {
            shown: true,
            on_screen: None,
            last_drawn: None,
            last_rect: None,
        }
    }
}

/// A labelled value on the bar: `at` is where, 0 at the bottom, 1 at the
/// top.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tick {
    pub value: f64,
    pub at: f64,
}

/// A coloured band across the bar (an iso-surface), at `at`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Band {
    pub at: f64,
    pub color: Color32,
}

/// What the legend shows for one rendering.
#[derive(Clone, Debug, PartialEq)]
pub struct Scale {
    pub title: String,
    /// The bar's colours from bottom to top, equally spaced (alpha is the
    /// opacity where the mode has one).
    pub colors: Vec<Color32>,
    pub ticks: Vec<Tick>,
    pub bands: Vec<Band>,
    /// Whether the colours are see-through (drawn over a chequerboard).
    pub translucent: bool,
}

/// Colours sampled along the bar: enough that neighbours differ by at most
/// about one 8-bit step for the 256-entry maps at the bar's usual height.
const BAR_SAMPLES: usize = 96;

/// Closest two X-ray/MIP ticks may be, as a share of the bar: a label's
/// height at the bar's usual height.
const MIN_TICK_GAP: f64 = 0.12;

/// Highest grey level a tick is put at: above it the values run off to
/// infinity and labels would pile up.
const TOP_TICK_GREY: f64 = 0.985;

/// The value whose grey level is `g` under exposure `k`: the inverse of
/// `Shading::grey`, `-ln(1 - g) / k` (`ln_1p`, so that small levels keep
/// their digits).
pub fn value_at_grey(exposure: f64, g: f64) -> f64 {
    -(-g).ln_1p() / exposure
}

/// Ticks of the X-ray/MIP bar under `shading`'s exposure: 0 at the bottom,
/// then 1, 2 and 5 times powers of ten at their grey levels, at least
/// [`MIN_TICK_GAP`] apart. An exposure that is not a number > 0 maps every
/// value to grey 0: only the 0 tick. Signed, 0 is in the middle and each
/// tick above it has its negative mirrored below.
pub fn grey_ticks(shading: &Shading) -> Vec<Tick> {
    if !shading.signed {
        return unsigned_ticks(shading, MIN_TICK_GAP);
    }
    // Each half of the bar spans the unsigned levels at half the scale.
    let unsigned = Shading {
        signed: false,
        ..shading.clone()
    };
    let half = unsigned_ticks(&unsigned, 2.0 * MIN_TICK_GAP);
    let below = half.iter().rev().filter(|t| t.value != 0.0).map(|t| Tick {
        value: -t.value,
        at: shading.grey(-t.value),
    });
    let above = half.iter().map(|t| Tick {
        value: t.value,
        at: shading.grey(t.value),
    });
    below.chain(above).collect()
}

/// [`grey_ticks`] of an unsigned shading, `gap` apart at least.
fn unsigned_ticks(shading: &Shading, gap: f64) -> Vec<Tick> {
    let k = shading.exposure;
    let mut ticks = vec![Tick {
        value: 0.0,
        at: 0.0,
    }];
    if !(k > 0.0 && k.is_finite()) {
        return ticks;
    }
    let first = value_at_grey(k, gap).log10().floor() as i32 - 1;
    let last = value_at_grey(k, TOP_TICK_GREY).log10().ceil() as i32;
    for power in first..=last {
        for mantissa in [1.0, 2.0, 5.0] {
            let value = mantissa * 10f64.powi(power);
            let at = shading.grey(value);
            let room = at - ticks.last().map_or(0.0, |t| t.at) >= gap;
            if room && at <= TOP_TICK_GREY && value.is_finite() {
                ticks.push(Tick { value, at });
            }
        }
    }
    ticks
}

/// Where `value` sits along `[low, high]`, 0 to 1 (halves, so that a range
/// of nearly all finite numbers does not overflow).
fn along([low, high]: [f64; 2], value: f64) -> f64 {
    let span = high / 2.0 - low / 2.0;
    let t = (value / 2.0 - low / 2.0) / span;
    // A range too narrow to halve (two adjacent subnormals) puts all at 0.
    if t.is_nan() {
        0.0
    } else {
        t.clamp(0.0, 1.0)
    }
}

/// Evenly spaced round values inside `range` (about four).
pub fn linear_ticks(range: [f64; 2]) -> Vec<Tick> {
    let [low, high] = range;
    let step = nice_ceiling((high / 4.0 - low / 4.0).max(f64::MIN_POSITIVE));
    let first = (low / step).ceil();
    let count = ((high / step).floor() - first + 1.0).clamp(0.0, 12.0) as usize;
    (0..count)
        .map(|i| (first + i as f64) * step)
        .filter(|v| v.is_finite())
        .map(|value| Tick {
            value,
            at: along(range, value),
        })
        .collect()
}

fn color32([r, g, b]: [f64; 3], alpha: f64) -> Color32 {
    let byte = |c: f64| (c.clamp(0.0, 1.0) * 255.0).round() as u8;
    Color32::from_rgba_unmultiplied(byte(r), byte(g), byte(b), byte(alpha))
}

/// The legend of `shading` over the data values `data_range` (the
/// viewer's usable range of the dataset: finite, low < high).
pub fn scale(shading: &Shading, data_range: [f64; 2]) -> Scale {
    let sample = |i: usize| i as f64 / (BAR_SAMPLES - 1) as f64;
    let value_at = |t: f64| data_range[0] * (1.0 - t) + data_range[1] * t;
    match shading.mode {
        Mode::Xray | Mode::Mip => Scale {
            title: match shading.mode {
                Mode::Xray => "line integral",
                _ => "maximum",
            }
            .to_string(),
            colors: (0..BAR_SAMPLES)
                .map(|i| color32(shading.colormap.at(sample(i)), 1.0))
                .collect(),
            ticks: grey_ticks(shading),
            bands: Vec::new(),
            translucent: false,
        },
        Mode::Volume => {
            let points = &shading.transfer;
            let peak = transfer::max_density(points, data_range[0], data_range[1]);
            let colors = (0..BAR_SAMPLES)
                .map(|i| {
                    let (color, density) = transfer::at(points, value_at(sample(i)));
                    let opacity = if peak > 0.0 { density / peak } else { 0.0 };
                    color32(color, opacity)
                })
                .collect();
            Scale {
                title: "value (opacity: density)".into(),
                colors,
                ticks: linear_ticks(data_range),
                bands: Vec::new(),
                translucent: true,
            }
        }
        Mode::Iso => Scale {
            title: "iso-surface values".into(),
            colors: vec![color32(shading.background, 1.0); 2],
            ticks: shading
                .isosurfaces
                .iter()
                .map(|s| Tick {
                    value: s.value,
                    at: along(data_range, s.value),
                })
                .collect(),
            bands: shading
                .isosurfaces
                .iter()
                .map(|s| Band {
                    at: along(data_range, s.value),
                    color: color32(s.color, 1.0),
                })
                .collect(),
            translucent: false,
        },
    }
}

/// A tick's label: plain digits for ordinary magnitudes, else scientific,
/// with no more digits than the value needs (up to four significant).
pub fn label(value: f64) -> String {
    let magnitude = value.abs();
    if magnitude == 0.0 {
        return "0".into();
    }
    let text = if (1e-3..1e5).contains(&magnitude) {
        let decimals = (3 - magnitude.log10().floor() as i32).max(0) as usize;
        format!("{value:.decimals$}")
    } else {
        format!("{value:.3e}")
    };
    trim_zeros(&text)
}

/// "0.2500" to "0.25", "1.000e-6" to "1e-6", "200" stays.
fn trim_zeros(text: &str) -> String {
    let (digits, exponent) = match text.find('e') {
        Some(e) => text.split_at(e),
        None => (text, ""),
    };
    let digits = match digits.contains('.') {
        true => digits.trim_end_matches('0').trim_end_matches('.'),
        false => digits,
    };
    format!("{digits}{exponent}")
}

/// The bar's size in points, at most: the bar shrinks in a small image.
const BAR_WIDTH: f32 = 14.0;
const BAR_HEIGHT: f32 = 170.0;
const PADDING: f32 = 8.0;

impl Legend {
    /// The toolbar's toggle.
    pub fn toggle(&mut self, ui: &mut egui::Ui) {
        ui.checkbox(&mut self.shown, "legend")
            .on_hover_text("the colour legend over the image: what a colour means");
    }

    /// For `--screenshot-when-done`: where the legend covers the image
    /// ("legend at X Y size W H points", or "legend: none"), so that a test
    /// comparing the image with the streamed frame can leave it out.
    pub fn screenshot_line(&self) -> String {
        match self.last_rect {
            Some(r) => format!(
                "legend at {} {} size {} {} points",
                r.min.x,
                r.min.y,
                r.width(),
                r.height()
            ),
            None => "legend: none".into(),
        }
    }

    /// A picture of the frame rendered with `shading` is now the texture.
    pub fn frame_shown(&mut self, shading: &Shading) {
        if self.on_screen.as_ref() != Some(shading) {
            self.on_screen = Some(shading.clone());
        }
    }

    /// Draws the legend of the frame on screen over the image at `image`
    /// (clipped to it), if shown; `data_range` is the dataset's values.
    /// The box is sized to what it holds: the title, the bar and every
    /// label, which [`spread_labels`] keeps apart from each other and from
    /// the title (a label moved off its tick is joined to it by a line).
    pub fn paint(&mut self, ui: &egui::Ui, image: Rect, data_range: [f64; 2]) {
        self.last_drawn = None;
        self.last_rect = None;
        let (true, Some(shading)) = (self.shown, &self.on_screen) else {
            return;
        };
        let scale = scale(shading, data_range);
        self.last_drawn = Some(scale.clone());
        let painter = ui.painter_at(image);
        let font = FontId::proportional(12.0);
        let text_color = Color32::from_gray(235);
        let title = painter.layout_no_wrap(scale.title.clone(), font.clone(), text_color);
        let labels: Vec<_> = scale
            .ticks
            .iter()
            .map(|t| painter.layout_no_wrap(label(t.value), font.clone(), text_color))
            .collect();
        // Laid out from the content's top left at the origin, then moved
        // into the image's top-right corner.
        let bar_height = (image.height() * 0.45).clamp(40.0, BAR_HEIGHT);
        let title_rect = Rect::from_min_size(Pos2::ZERO, title.size());
        let bar = Rect::from_min_size(
            Pos2::new(0.0, title.size().y + 6.0),
            egui::vec2(BAR_WIDTH, bar_height),
        );
        let y_of = |at: f64| bar.bottom() - at as f32 * bar.height();
        let centres: Vec<f32> = scale.ticks.iter().map(|t| y_of(t.at)).collect();
        let heights: Vec<f32> = labels.iter().map(|g| g.size().y).collect();
        let tops = spread_labels(&centres, &heights, title_rect.bottom() + 1.0);
        let label_rects: Vec<Rect> = labels
            .iter()
            .zip(&tops)
            .map(|(g, &top)| Rect::from_min_size(Pos2::new(bar.right() + 6.0, top), g.size()))
            .collect();
        let content = title_rect.union(bar).expand(PADDING);
        let content = label_rects
            .iter()
            .fold(content, |r, l| r.union(l.expand(LABEL_MARGIN)));
        let shift = Pos2::new(
            image.right() - PADDING - content.right(),
            image.top() + PADDING - content.top(),
        )
        .to_vec2();
        let outer = content.translate(shift);
        painter.rect_filled(outer, 4.0, Color32::from_black_alpha(170));
        self.last_rect = Some(outer.intersect(image));
        painter.galley(title_rect.min + shift, title, text_color);
        let bar = bar.translate(shift);
        if scale.translucent {
            chequerboard(&painter, bar);
        }
        let cells = scale.colors.len().max(1);
        let cell_height = bar.height() / cells as f32;
        for (i, &color) in scale.colors.iter().enumerate() {
            let bottom = bar.bottom() - i as f32 * cell_height;
            let cell = Rect::from_min_max(
                Pos2::new(bar.left(), bottom - cell_height - 0.5),
                Pos2::new(bar.right(), bottom),
            );
            painter.rect_filled(cell, 0.0, color);
        }
        let y_of = |at: f64| bar.bottom() - at as f32 * bar.height();
        for band in &scale.bands {
            let y = y_of(band.at);
            let line = [Pos2::new(bar.left(), y), Pos2::new(bar.right(), y)];
            painter.line_segment(line, Stroke::new(4.0, band.color));
        }
        painter.rect_stroke(
            bar,
            0.0,
            Stroke::new(1.0, Color32::from_gray(200)),
            egui::StrokeKind::Outside,
        );
        for ((tick, galley), rect) in scale.ticks.iter().zip(labels).zip(label_rects) {
            let y = y_of(tick.at);
            let rect = rect.translate(shift);
            let mark = [Pos2::new(bar.right(), y), Pos2::new(bar.right() + 4.0, y)];
            painter.line_segment(mark, Stroke::new(1.0, text_color));
            if (rect.center().y - y).abs() > 1.5 {
                // Moved off its tick: a line from the tick to the label.
                let leader = [mark[1], Pos2::new(rect.left() - 1.0, rect.center().y)];
                painter.line_segment(leader, Stroke::new(1.0, text_color));
            }
            painter.galley(rect.min, galley, text_color);
        }
    }
}

/// Room kept around a label inside the legend's box, in points.
const LABEL_MARGIN: f32 = 1.0;

/// The tops of labels of `heights` wanted centred at `centres` (points,
/// down), moved as little as they must so that none overlaps another or
/// starts above `top`: going down the bar, a label that would overlap the
/// group of labels above it joins that group, and each group of labels
/// stacked edge to edge sits where its labels are on average where they
/// want to be (or at `top`).
pub fn spread_labels(centres: &[f32], heights: &[f32], top: f32) -> Vec<f32> {
    struct Group {
        /// The sum over the members of (wanted top - offset in the group).
        sum: f32,
        height: f32,
        members: Vec<usize>,
    }
    impl Group {
        fn top(&self, limit: f32) -> f32 {
            (self.sum / self.members.len() as f32).max(limit)
        }
    }
    let mut order: Vec<usize> = (0..centres.len()).collect();
    order.sort_by(|&a, &b| centres[a].total_cmp(&centres[b]));
    let mut groups: Vec<Group> = Vec::new();
    for i in order {
        groups.push(Group {
            sum: centres[i] - heights[i] / 2.0,
            height: heights[i],
            members: vec![i],
        });
        while let [.., above, below] = &groups[..] {
            if above.top(top) + above.height <= below.top(top) {
                break;
            }
            let below = groups.pop().expect("two groups");
            let above = groups.last_mut().expect("two groups");
            above.sum += below.sum - above.height * below.members.len() as f32;
            above.height += below.height;
            above.members.extend(below.members);
        }
    }
    let mut tops = vec![0.0; centres.len()];
    for group in groups {
        let mut at = group.top(top);
        for i in group.members {
            tops[i] = at;
            at += heights[i];
        }
    }
    tops
}

/// Grey squares behind a translucent bar, so that its opacity shows.
fn chequerboard(painter: &egui::Painter, bar: Rect) {
    let side = bar.width() / 2.0;
    let rows = (bar.height() / side).ceil() as usize;
    for row in 0..rows {
        for column in 0..2 {
            let min = Pos2::new(
                bar.left() + column as f32 * side,
                bar.top() + row as f32 * side,
            );
            let cell = Rect::from_min_size(min, egui::vec2(side, side)).intersect(bar);
            let grey = if (row + column) % 2 == 0 { 90 } else { 40 };
            painter.rect_filled(cell, 0.0, Color32::from_gray(grey));
        }
    }
}

#[cfg(test)]
mod tests;
