//! The settings panel's Dimensions section, shown for data of more than
//! three axes: per axis of the data, what it is in the volume shown (the
//! volume's x, y or z, a slice at a value in `[0, 1]`, or a marginal over
//! `[0, 1]`), and the slice player (`player`). It edits the rendering's
//! [`Reduction`]; the window sends it like any rendering change, so a
//! dragged slider sends at most one change per UI frame.
//!
//! x, y and z stay exactly once each: picking one for an axis swaps it with
//! the axis that had it, and a volume axis cannot become a slice or a
//! marginal directly (the volume would lose an axis).

use crate::player::{Player, MAX_STEPS};
use eframe::egui;
use protocol::rendering::reduction::MAX_AXES;
use protocol::rendering::{AxisName, AxisUse, Reduction};
use protocol::Rendering;

/// Where an axis the rendering does not fix is fixed: protocol's default
/// when a rendering has no reduction.
pub const DEFAULT_SLICE: f64 = 0.5;

/// The reduction a frame of `rendering` shows of data of `dimensions` axes:
/// its own, or for data of more than three axes the default; `None` for
/// three-axis data with none (nothing to say).
pub fn frame_reduction(rendering: &Rendering, dimensions: usize) -> Option<Reduction> {
    let default = || (dimensions > 3).then(|| Reduction::first_three(dimensions, DEFAULT_SLICE));
    rendering.reduction.clone().or_else(default)
}

/// The reduction to edit: the rendering's if it fits data of `dimensions`
/// axes, else the default.
pub fn editable_reduction(rendering: &Rendering, dimensions: usize) -> Reduction {
    frame_reduction(rendering, dimensions)
        .filter(|r| r.validate(dimensions).is_ok())
        .unwrap_or_else(|| Reduction::first_three(dimensions, DEFAULT_SLICE))
}

/// The volume's axis an axis is, if it is one.
pub fn volume_name(axis_use: AxisUse) -> Option<AxisName> {
    match axis_use {
        AxisUse::Named(name) if name != AxisName::Marginal => Some(name),
        _ => None,
    }
}

/// Makes `axis` of `reduction` `new`; true if anything changed. A volume
/// name swaps with the axis that had it; a volume axis stays one (the
/// volume would lose an axis): picking a slice or marginal for it does
/// nothing.
pub fn assign(reduction: &mut Reduction, axis: usize, new: AxisUse) -> bool {
    let old = reduction.axes[axis];
    if old == new || (volume_name(old).is_some() && volume_name(new).is_none()) {
        return false;
    }
    let holder = (reduction.axes.iter()).position(|&a| a == new);
    if let Some(other) = holder.filter(|_| volume_name(new).is_some()) {
        reduction.axes[other] = old;
    }
    reduction.axes[axis] = new;
    true
}

/// What the picker offers, in its order.
const PICKS: [(Pick, &str); 5] = [
    (Pick::Named(AxisName::X), "volume x"),
    (Pick::Named(AxisName::Y), "volume y"),
    (Pick::Named(AxisName::Z), "volume z"),
    (Pick::Slice, "slice"),
    (Pick::Named(AxisName::Marginal), "marginal"),
];

/// A picker entry: a volume name or marginal, or a slice (whose value is
/// the axis's own, not the picker's).
#[derive(Clone, Copy, PartialEq)]
enum Pick {
    Named(AxisName),
    Slice,
}

fn pick_of(axis_use: AxisUse) -> Pick {
    match axis_use {
        AxisUse::Slice(_) => Pick::Slice,
        AxisUse::Named(name) => Pick::Named(name),
    }
}

/// "axis 3": how the section and the player name an axis of the data.
pub fn axis_label(axis: usize) -> String {
    format!("axis {axis}")
}

/// What the section remembers between frames.
#[derive(Debug, Default)]
pub struct DimensionsSection {
    /// Per axis, its last slice value: what "slice" returns it to after it
    /// was a marginal or a volume axis.
    slices: [Option<f64>; MAX_AXES],
    pub player: Player,
}

impl DimensionsSection {
    /// The section for data of `dimensions` axes; true if the user changed
    /// the reduction (then `rendering.reduction` is set).
    pub fn show(
        &mut self,
        ui: &mut egui::Ui,
        rendering: &mut Rendering,
        dimensions: usize,
    ) -> bool {
        let mut reduction = editable_reduction(rendering, dimensions);
        let mut changed = false;
        egui::CollapsingHeader::new("Dimensions")
            .default_open(true)
            .show(ui, |ui| {
                egui::Grid::new("dimensions").num_columns(3).show(ui, |ui| {
                    for axis in 0..dimensions {
                        changed |= self.axis_row(ui, &mut reduction, axis);
                        ui.end_row();
                    }
                });
                ui.separator();
                self.player_rows(ui, &reduction);
            });
        if changed {
            rendering.reduction = Some(reduction);
        }
        changed
    }

    /// One axis: its name, the picker, and a slice's slider (its value box
    /// takes an exact value).
    fn axis_row(&mut self, ui: &mut egui::Ui, reduction: &mut Reduction, axis: usize) -> bool {
        let current = reduction.axes[axis];
        if let AxisUse::Slice(value) = current {
            self.slices[axis] = Some(value);
        }
        let label = ui.label(axis_label(axis));
        let is_volume = volume_name(current).is_some();
        let mut picked = None;
        let selected = PICKS.iter().find(|(p, _)| *p == pick_of(current));
        let combo = egui::ComboBox::from_id_salt(("axis use", axis))
            .width(84.0)
            .selected_text(selected.map_or("", |(_, name)| *name))
            .show_ui(ui, |ui| {
                for &(pick, name) in &PICKS {
                    let allowed =
                        !is_volume || matches!(pick, Pick::Named(n) if n != AxisName::Marginal);
                    let entry = ui.add_enabled(
                        allowed,
                        egui::Button::selectable(pick == pick_of(current), name),
                    );
                    let entry = entry.on_disabled_hover_text(
                        "a volume axis stays one: pick its name for another axis to swap them",
                    );
                    if entry.clicked() {
                        picked = Some(pick);
                    }
                }
            });
        combo.response.labelled_by(label.id);
        let mut changed = match picked {
            Some(Pick::Named(name)) => assign(reduction, axis, AxisUse::Named(name)),
            Some(Pick::Slice) => {
                let value = self.slices[axis].unwrap_or(DEFAULT_SLICE);
                assign(reduction, axis, AxisUse::Slice(value))
            }
            None => false,
        };
        match &mut reduction.axes[axis] {
            AxisUse::Slice(value) => {
                // Clamped and rounded only where the user edits: a value
                // set from outside (the player's 1/15) is shown as it is,
                // not rounded to 6 decimals into a change of its own.
                let slider = egui::Slider::new(value, 0.0..=1.0)
                    .max_decimals(6)
                    .clamping(egui::SliderClamping::Edits);
                changed |= ui
                    .add(slider)
                    .labelled_by(label.id)
                    .on_hover_text("where this axis is fixed; type a value in the box")
                    .changed();
            }
            AxisUse::Named(AxisName::Marginal) => {
                ui.label("∫ over [0, 1]");
            }
            AxisUse::Named(_) => {
                ui.label("");
            }
        }
        changed
    }

    /// The player: which axis, how many steps, when to step, play or stop.
    fn player_rows(&mut self, ui: &mut egui::Ui, reduction: &Reduction) {
        let free: Vec<usize> = (0..reduction.axes.len())
            .filter(|&a| volume_name(reduction.axes[a]).is_none())
            .collect();
        let player = &mut self.player;
        if !free.contains(&player.axis) {
            player.stop();
            player.axis = free.first().copied().unwrap_or(0);
        }
        let playing = player.step().is_some();
        ui.horizontal_wrapped(|ui| {
            let label = ui.label("play");
            ui.add_enabled_ui(!playing, |ui| {
                egui::ComboBox::from_id_salt("played axis")
                    .selected_text(axis_label(player.axis))
                    .show_ui(ui, |ui| {
                        for &axis in &free {
                            ui.selectable_value(&mut player.axis, axis, axis_label(axis));
                        }
                    })
                    .response
                    .labelled_by(label.id)
                    .on_hover_text("the axis whose slice value steps from where it is to 1");
                ui.add(
                    egui::DragValue::new(&mut player.steps)
                        .range(2..=MAX_STEPS)
                        .suffix(" steps"),
                );
            });
        });
        ui.horizontal_wrapped(|ui| {
            let label = ui.label("next step at");
            ui.add(
                egui::DragValue::new(&mut player.advance_at)
                    .range(1.0..=100.0)
                    .max_decimals(1)
                    .suffix(" %"),
            )
            .labelled_by(label.id)
            .on_hover_text("the share of a step's frame on screen before the next step");
            ui.checkbox(&mut player.looping, "loop")
                .on_hover_text("after 1, start again at 0 (else stop at 1)");
            match playing {
                false if ui.button("Play").clicked() => player.play_on(reduction),
                true if ui.button("Stop").clicked() => player.stop(),
                _ => {}
            }
        });
        if let Some(step) = player.step() {
            ui.label(format!(
                "step {} of {}: {} at {:.3}",
                step + 1,
                player.steps,
                axis_label(player.axis),
                player.value(step)
            ));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reduction(text: &str) -> Reduction {
        serde_json::from_str(text).unwrap()
    }

    #[test]
    fn picking_a_volume_name_swaps_it_with_the_axis_that_had_it() {
        let mut r = reduction(r#"["x","y","z",0.25,"marginal"]"#);
        assert!(assign(&mut r, 0, AxisUse::Named(AxisName::Z)));
        assert_eq!(r, reduction(r#"["z","y","x",0.25,"marginal"]"#));
        assert!(assign(&mut r, 3, AxisUse::Named(AxisName::Y)));
        assert_eq!(r, reduction(r#"["z",0.25,"x","y","marginal"]"#));
        assert!(assign(&mut r, 4, AxisUse::Named(AxisName::X)));
        assert_eq!(r, reduction(r#"["z",0.25,"marginal","y","x"]"#));
        assert_eq!(r.validate(5), Ok(()));
    }

    #[test]
    fn a_volume_axis_stays_one_and_others_toggle() {
        let mut r = reduction(r#"["x","y","z",0.25]"#);
        assert!(!assign(&mut r, 1, AxisUse::Slice(0.5)));
        assert!(!assign(&mut r, 1, AxisUse::Named(AxisName::Marginal)));
        assert!(!assign(&mut r, 1, AxisUse::Named(AxisName::Y)));
        assert!(assign(&mut r, 3, AxisUse::Named(AxisName::Marginal)));
        assert!(assign(&mut r, 3, AxisUse::Slice(0.75)));
        assert_eq!(r, reduction(r#"["x","y","z",0.75]"#));
    }

    #[test]
    fn a_frame_without_a_reduction_shows_the_default_of_its_data() {
        let plain = Rendering::default();
        assert_eq!(frame_reduction(&plain, 3), None);
        assert_eq!(
            frame_reduction(&plain, 5),
            Some(reduction(r#"["x","y","z",0.5,0.5]"#))
        );
        let odd = Rendering {
            reduction: Some(reduction(r#"["x","y","z",0.5]"#)),
            ..Rendering::default()
        };
        assert_eq!(
            editable_reduction(&odd, 5),
            Reduction::first_three(5, DEFAULT_SLICE),
            "one of another length is not edited"
        );
    }
}
