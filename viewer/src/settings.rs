//! The render settings panel: for data of more than three axes which
//! volume is shown (`dimensions`), mode, the colour map and exposure of
//! X-ray and MIP, the transfer function over the data's histogram (with
//! presets and "fit to data"), iso-surfaces, tolerances, image size. It
//! edits a copy of the view and rendering being steered to; the window
//! sends a change as a view change, which restarts the frame on every rank.
//! Widgets keep every value in its valid range, and the window checks the
//! result with `Rendering::validate_for` (the reduction against the data's
//! axes) before sending, so the relay never has to refuse what this panel
//! makes.

use crate::dimensions::DimensionsSection;
use crate::transfer_editor::TransferEditor;
use eframe::egui;
use protocol::rendering::transfer::{self, Preset};
use protocol::rendering::{
    Colormap, ControlPoint, IsoSurface, Method, Mode, MAX_ISOSURFACES, MIN_STEP,
};
use protocol::{DatasetFacts, Rendering, View};

/// What the panel remembers between frames.
#[derive(Debug, Default)]
pub struct SettingsPanel {
    pub open: bool,
    pub(crate) transfer: TransferEditor,
    /// Shown only for data of more than three axes.
    pub(crate) dimensions: DimensionsSection,
    /// The exposure X-ray and MIP were left with: what switching back to
    /// either restores (their scales differ by a chord's length).
    left_exposure: LeftExposure,
}

/// See [`SettingsPanel::left_exposure`].
#[derive(Debug, Default)]
struct LeftExposure {
    xray: Option<f64>,
    mip: Option<f64>,
}

impl LeftExposure {
    fn of(&mut self, mode: Mode) -> Option<&mut Option<f64>> {
        match mode {
            Mode::Xray => Some(&mut self.xray),
            Mode::Mip => Some(&mut self.mip),
            Mode::Volume | Mode::Iso => None,
        }
    }
}

/// The exposure the data's defaults give `mode` (a grey one), if the
/// relay said.
fn fitted_exposure(facts: Option<&DatasetFacts>, mode: Mode) -> Option<f64> {
    let fitted = facts?.fitted.as_ref()?;
    match mode {
        Mode::Xray => Some(fitted.xray_exposure),
        Mode::Mip => Some(fitted.mip_exposure),
        Mode::Volume | Mode::Iso => None,
    }
}

/// The data values the editors span: the dataset's range, widened if it is
/// a single value, [0, 1] if it is unknown or not finite (a relay sends
/// finite values, but the window must not trust that): see
/// [`transfer::usable_range`].
pub fn value_range(facts: Option<&DatasetFacts>) -> [f64; 2] {
    facts.map_or([0.0, 1.0], |f| transfer::usable_range(f.value_range))
}

/// The density a preset peaks at when the function it replaces is clear
/// everywhere (per world unit: about 3 optical depths across a unit box).
const PRESET_PEAK_DENSITY: f64 = 20.0;

/// A first transfer function for data in `range`: transparent at the low
/// end, denser and warmer towards the high end.
pub fn default_transfer([low, high]: [f64; 2]) -> Vec<ControlPoint> {
    let at = |t: f64| low + t * (high - low);
    let point = |t: f64, color: [f64; 3], density: f64| ControlPoint {
        value: at(t),
        color,
        density,
    };
    vec![
        point(0.1, [0.1, 0.2, 0.9], 0.0),
        point(0.3, [0.2, 0.5, 1.0], 3.0),
        point(0.6, [0.2, 1.0, 0.4], 12.0),
        point(0.9, [1.0, 0.8, 0.2], 60.0),
    ]
}

/// A first iso-surface: half-way through `range`, half opaque.
pub fn default_surface(range: [f64; 2]) -> IsoSurface {
    next_surface(&[], range)
}

/// The surface "Add surface" proposes beside `surfaces`: half opaque, in
/// the middle of the widest gap between their values and the ends of
/// `range`, so that it never repeats one of them.
pub fn next_surface(surfaces: &[IsoSurface], [low, high]: [f64; 2]) -> IsoSurface {
    let mut edges: Vec<f64> = surfaces
        .iter()
        .map(|s| s.value.clamp(low, high))
        .chain([low, high])
        .collect();
    edges.sort_by(f64::total_cmp);
    // The widest gap; of equally wide ones, the lowest.
    let gaps = edges.windows(2).map(|pair| (pair[0], pair[1]));
    let widest = |best: (f64, f64), gap: (f64, f64)| match gap.1 - gap.0 > best.1 - best.0 {
        true => gap,
        false => best,
    };
    let (a, b) = gaps.reduce(widest).unwrap_or((low, high));
    IsoSurface {
        value: 0.5 * (a + b),
        color: [0.9, 0.9, 0.9],
        opacity: 0.5,
    }
}

fn mode_label(mode: Mode) -> &'static str {
    match mode {
        Mode::Xray => "X-ray",
        Mode::Mip => "MIP",
        Mode::Volume => "Volume",
        Mode::Iso => "Iso-surfaces",
    }
}

/// A colour button for an RGB colour in [0, 1]; true if it changed.
pub(crate) fn rgb_button(ui: &mut egui::Ui, color: &mut [f64; 3]) -> bool {
    let mut rgb = color.map(|c| c as f32);
    let changed = ui.color_edit_button_rgb(&mut rgb).changed();
    if changed {
        *color = rgb.map(|c| (c as f64).clamp(0.0, 1.0));
    }
    changed
}

impl SettingsPanel {
    /// Shows the settings of `view` and `rendering`; true if the user
    /// changed any.
    pub fn show(
        &mut self,
        ui: &mut egui::Ui,
        view: &mut View,
        rendering: &mut Rendering,
        facts: Option<&DatasetFacts>,
    ) -> bool {
        let range = value_range(facts);
        let mut changed = false;
        let dimensions = facts.map_or(3, |f| f.dimensions as usize);
        if dimensions > 3 {
            changed |= self.dimensions.show(ui, rendering, dimensions);
            ui.separator();
        }
        changed |= self.mode(ui, rendering, facts);
        let shading = &mut rendering.shading;
        ui.separator();
        match shading.mode {
            Mode::Xray | Mode::Mip => {
                changed |= colormap(ui, &mut shading.colormap);
                changed |= ui
                    .checkbox(&mut shading.signed, "both signs")
                    .on_hover_text(
                        "0 in the middle of the colour map, negative values below it (MIP: the value of largest magnitude)",
                    )
                    .changed();
                changed |= ui
                    .add(
                        egui::Slider::new(&mut shading.exposure, 0.01..=1000.0)
                            .logarithmic(true)
                            .text("exposure"),
                    )
                    .on_hover_text("k in the grey level 1 - exp(-k v)")
                    .changed();
            }
            Mode::Volume => {
                ui.label("transfer function (density over value; histogram of the data)");
                changed |= self.presets(ui, &mut shading.transfer, range);
                let histogram = facts.map_or(&[][..], |f| &f.histogram[..]);
                changed |= self
                    .transfer
                    .show(ui, &mut shading.transfer, range, histogram);
            }
            Mode::Iso => changed |= surfaces(ui, &mut shading.isosurfaces, range),
        }
        ui.separator();
        changed |= quality(ui, rendering, range);
        ui.separator();
        changed |= image_size(ui, view);
        changed
    }

    /// The mode buttons; a mode that needs a transfer function or surfaces
    /// gets the data's fitted ones if it has none (else a first one over
    /// the value range), and X-ray and MIP the exposure they were left
    /// with, else the data's fitted one.
    fn mode(
        &mut self,
        ui: &mut egui::Ui,
        rendering: &mut Rendering,
        facts: Option<&DatasetFacts>,
    ) -> bool {
        let shading = &mut rendering.shading;
        let before = shading.mode;
        ui.horizontal_wrapped(|ui| {
            for mode in Mode::ALL {
                ui.selectable_value(&mut shading.mode, mode, mode_label(mode));
            }
        });
        self.switched_mode(shading, before, facts);
        shading.mode != before
    }

    /// Switches `shading` to `mode` as its button does (see
    /// [`Self::switched_mode`]); whether it was another mode.
    pub fn switch_mode(
        &mut self,
        shading: &mut protocol::rendering::Shading,
        mode: Mode,
        facts: Option<&DatasetFacts>,
    ) -> bool {
        let before = std::mem::replace(&mut shading.mode, mode);
        self.switched_mode(shading, before, facts);
        mode != before
    }

    /// After `shading`'s mode was `before`: the new mode's settings.
    fn switched_mode(
        &mut self,
        shading: &mut protocol::rendering::Shading,
        before: Mode,
        facts: Option<&DatasetFacts>,
    ) {
        let range = value_range(facts);
        if shading.mode != before {
            if let Some(left) = self.left_exposure.of(before) {
                *left = Some(shading.exposure);
            }
            if let Some(left) = self.left_exposure.of(shading.mode) {
                let fitted = fitted_exposure(facts, shading.mode);
                shading.exposure = left.or(fitted).unwrap_or(shading.exposure);
            }
        }
        let fitted = facts.and_then(|f| f.fitted.as_ref());
        if shading.mode == Mode::Volume && shading.transfer.is_empty() {
            shading.transfer = match fitted {
                Some(fitted) if !fitted.transfer.is_empty() => fitted.transfer.clone(),
                _ => default_transfer(range),
            };
            self.transfer.selected = None;
        }
        if shading.mode == Mode::Iso && shading.isosurfaces.is_empty() {
            shading.isosurfaces = match fitted {
                Some(fitted) if !fitted.isosurfaces.is_empty() => fitted.isosurfaces.clone(),
                _ => vec![default_surface(range)],
            };
        }
    }

    /// A preset menu and "fit to data"; true if either replaced `points`.
    fn presets(
        &mut self,
        ui: &mut egui::Ui,
        points: &mut Vec<ControlPoint>,
        range: [f64; 2],
    ) -> bool {
        let mut changed = false;
        ui.horizontal(|ui| {
            egui::ComboBox::from_label("preset")
                .selected_text("choose")
                .show_ui(ui, |ui| {
                    for preset in Preset::ALL {
                        if ui.selectable_label(false, preset.name()).clicked() {
                            let peak = points.iter().map(|p| p.density).fold(0.0, f64::max);
                            let peak = if peak > 0.0 {
                                peak
                            } else {
                                PRESET_PEAK_DENSITY
                            };
                            *points = preset.build(range, peak);
                            changed = true;
                        }
                    }
                })
                .response
                .on_hover_text("replace the transfer function by a preset over the data's values");
            let fit = ui
                .add_enabled(!points.is_empty(), egui::Button::new("Fit to data"))
                .on_hover_text(
                    "move the first point to the lowest data value, the last to the highest",
                );
            if fit.clicked() {
                let fitted = transfer::fit(points, range);
                changed |= fitted != *points;
                *points = fitted;
            }
        });
        if changed {
            self.transfer.selected = None;
        }
        changed
    }
}

/// The colour map menu of X-ray and MIP; true if it changed.
fn colormap(ui: &mut egui::Ui, colormap: &mut Colormap) -> bool {
    let before = *colormap;
    egui::ComboBox::from_label("colour map")
        .selected_text(colormap.name())
        .show_ui(ui, |ui| {
            for map in Colormap::ALL {
                ui.selectable_value(colormap, map, map.name());
            }
        })
        .response
        .on_hover_text("the colour of a grey level 1 - exp(-k v)");
    *colormap != before
}

/// The iso-surfaces: value, colour, opacity each; add and remove.
fn surfaces(ui: &mut egui::Ui, surfaces: &mut Vec<IsoSurface>, range: [f64; 2]) -> bool {
    let mut changed = false;
    let mut remove = None;
    // Iso mode needs a surface: the last one cannot be removed.
    let removable = surfaces.len() > 1;
    for (i, surface) in surfaces.iter_mut().enumerate() {
        ui.horizontal(|ui| {
            changed |= rgb_button(ui, &mut surface.color);
            changed |= ui
                .add(egui::Slider::new(&mut surface.value, range[0]..=range[1]).text("value"))
                .changed();
            if ui
                .add_enabled(removable, egui::Button::new("Remove"))
                .on_hover_text("remove this surface")
                .clicked()
            {
                remove = Some(i);
            }
        });
        changed |= ui
            .add(egui::Slider::new(&mut surface.opacity, 0.01..=1.0).text("opacity"))
            .changed();
    }
    if let Some(i) = remove {
        surfaces.remove(i);
        changed = true;
    }
    let room = surfaces.len() < MAX_ISOSURFACES;
    if ui
        .add_enabled(room, egui::Button::new("Add surface"))
        .clicked()
    {
        surfaces.push(next_surface(surfaces, range));
        changed = true;
    }
    changed
}

/// Method, sample step, early termination, background, tolerances.
fn quality(ui: &mut egui::Ui, rendering: &mut Rendering, range: [f64; 2]) -> bool {
    let shading = &mut rendering.shading;
    let mut changed = false;
    ui.horizontal(|ui| {
        ui.label("method");
        changed |= ui
            .selectable_value(&mut shading.method, Method::Exact, "exact")
            .on_hover_text("closed form on the interpolant's cubic segments")
            .changed();
        changed |= ui
            .selectable_value(&mut shading.method, Method::Sampled, "sampled")
            .on_hover_text("pointwise samples at most one step apart")
            .changed();
    });
    let stepped = shading.method == Method::Sampled || shading.mode == Mode::Volume;
    if stepped {
        changed |= ui
            .add(
                egui::Slider::new(&mut shading.step, MIN_STEP..=0.1)
                    .logarithmic(true)
                    .text("step (world units)"),
            )
            .changed();
    }
    if shading.is_composite() {
        changed |= ui
            .add(egui::Slider::new(&mut shading.saturation, 0.5..=1.0).text("stop at opacity"))
            .changed();
        ui.horizontal(|ui| {
            ui.label("background");
            changed |= rgb_button(ui, &mut shading.background);
        });
    }
    let largest = (range[1].abs().max(range[0].abs())).max(1e-12);
    changed |= ui
        .add(
            egui::Slider::new(&mut rendering.tolerance, 0.0..=largest)
                .logarithmic(true)
                .smallest_positive(largest * 1e-9)
                .text("tolerance"),
        )
        .on_hover_text(
            "data units the exact walk may deviate by: subspaces that matter less are left out",
        )
        .changed();
    changed |= display_tolerance(ui, &mut rendering.display_tolerance);
    changed
}

/// Most 8-bit steps the display tolerance slider offers (a frame may carry
/// more, up to `MAX_DISPLAY_TOLERANCE`, from a scene: the slider shows it
/// and leaves it alone until dragged).
pub const DISPLAY_TOLERANCE_SLIDER_MAX: f64 = 8.0;

/// The display tolerance in 8-bit steps; true if it changed. The label
/// has a line of its own: beside the slider it would not fit the panel.
fn display_tolerance(ui: &mut egui::Ui, steps: &mut f64) -> bool {
    let hover = "how far each displayed 8-bit channel may be from the exact render: \
                 0.5 keeps every pixel within 1 of it; 0 = exact (only the data \
                 tolerance above applies)";
    let label = ui
        .label("display tolerance (8-bit steps)")
        .on_hover_text(hover);
    ui.add(
        egui::Slider::new(steps, 0.0..=DISPLAY_TOLERANCE_SLIDER_MAX)
            .clamping(egui::SliderClamping::Edits)
            .step_by(0.05),
    )
    .labelled_by(label.id)
    .on_hover_text(hover)
    .changed()
}

/// Width and height, and square presets.
fn image_size(ui: &mut egui::Ui, view: &mut View) -> bool {
    let mut changed = false;
    ui.horizontal(|ui| {
        for (name, side) in [("width", &mut view.width), ("height", &mut view.height)] {
            let label = ui.label(name);
            changed |= ui
                .add(egui::DragValue::new(side).range(1..=View::MAX_SIDE))
                .labelled_by(label.id)
                .changed();
        }
    });
    ui.horizontal(|ui| {
        for side in [256, 512, 1024, 2048] {
            if ui.button(format!("{side}²")).clicked() {
                (view.width, view.height) = (side, side);
                changed = true;
            }
        }
    });
    changed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_settings_are_valid_for_any_range() {
        for range in [[0.0, 1.0], [-3e5, 2e-3], [7.0, 7.0 + 1e-9]] {
            let mut rendering = Rendering::default();
            rendering.shading.mode = Mode::Volume;
            rendering.shading.transfer = default_transfer(range);
            assert!(rendering.validate().is_ok(), "{range:?}");
            rendering.shading.mode = Mode::Iso;
            rendering.shading.isosurfaces = vec![default_surface(range)];
            assert!(rendering.validate().is_ok(), "{range:?}");
        }
    }

    #[test]
    fn an_added_surface_takes_the_widest_gap_and_repeats_none() {
        let range = [0.0, 200.0];
        let at = |values: &[f64]| {
            let surfaces: Vec<IsoSurface> = values
                .iter()
                .map(|&value| IsoSurface {
                    value,
                    ..default_surface(range)
                })
                .collect();
            next_surface(&surfaces, range).value
        };
        assert_eq!(at(&[]), 100.0);
        // The data's default at 40: between it and the top.
        assert_eq!(at(&[40.0]), 120.0);
        assert_eq!(at(&[40.0, 120.0]), 80.0);
        assert_eq!(at(&[40.0, 120.0, 80.0]), 160.0);
        // At the middle: either half, never the middle again.
        assert_eq!(at(&[100.0]), 50.0);
        // Outside the range (a scene's): as if at its edge.
        assert_eq!(at(&[-50.0]), 100.0);
    }

    #[test]
    fn a_single_valued_or_unknown_range_is_widened() {
        assert_eq!(value_range(None), [0.0, 1.0]);
        let flat = DatasetFacts {
            value_range: [2.0, 2.0],
            ..Default::default()
        };
        assert_eq!(value_range(Some(&flat)), [1.0, 3.0]);
        for bad in [
            [f64::NAN, 1.0],
            [0.0, f64::INFINITY],
            [f64::NEG_INFINITY, 0.0],
        ] {
            let facts = DatasetFacts {
                value_range: bad,
                ..Default::default()
            };
            assert_eq!(value_range(Some(&facts)), [0.0, 1.0], "{bad:?}");
        }
    }
}
