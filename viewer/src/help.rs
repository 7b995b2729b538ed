//! The help overlay: every mouse gesture and key the window answers to,
//! drawn over the image. F1, ? and h toggle it, Esc closes it. The lists
//! here name what `app` (`steer`, `shortcuts`) and `navigation` do; a new
//! gesture or key belongs in both places.

use eframe::egui;

/// The mouse on the image (`ViewerApp::steer`).
const MOUSE: [(&str, &str); 5] = [
    ("left drag", "orbit about the focal point"),
    ("shift + left drag", "pan"),
    ("middle drag", "pan"),
    ("right drag", "zoom (up: closer)"),
    ("wheel", "zoom"),
];

/// The keys (`ViewerApp::shortcuts`, `view_shortcuts` and this overlay's
/// own).
const KEYS: [(&str, &str); 9] = [
    ("R", "reset to the first view"),
    ("X, Y, Z", "look along +x, +y, +z"),
    ("shift + X, Y, Z", "look along -x, -y, -z"),
    ("+ or =", "zoom in"),
    ("-", "zoom out"),
    ("ctrl + S", "save the view as a scene file"),
    ("ctrl + O", "open a view from a scene file"),
    ("F1, ?, h", "show or hide this help"),
    ("Esc", "close this help"),
];

/// Whether the overlay is up; toggled by its keys.
#[derive(Debug, Default)]
pub struct Help {
    pub open: bool,
}

impl Help {
    /// Reads this frame's keys: F1, ? or h toggle, Esc closes. Keys typed
    /// into a text field are the field's, not ours.
    pub fn keys(&mut self, ctx: &egui::Context) {
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        let (toggle, close) = ctx.input(|i| {
            let toggle = [egui::Key::F1, egui::Key::Questionmark, egui::Key::H]
                .iter()
                .any(|&k| i.key_pressed(k))
                // On some keyboards "?" arrives only as text (shift + /).
                || i.events.iter().any(|e| matches!(e, egui::Event::Text(t) if t == "?"))
                    && !i.key_pressed(egui::Key::Questionmark);
            (toggle, i.key_pressed(egui::Key::Escape))
        });
        if toggle {
            self.open = !self.open;
        }
        if close {
            self.open = false;
        }
    }

    /// The overlay, centred on `over` (the image's area), if open.
    pub fn show(&mut self, ctx: &egui::Context, over: egui::Rect) {
        if !self.open {
            return;
        }
        egui::Area::new(egui::Id::unique("help overlay"))
            .order(egui::Order::Foreground)
            .pivot(egui::Align2::CENTER_CENTER)
            .fixed_pos(over.center())
            .show(ctx, |ui| {
                egui::Frame::popup(ui.style()).show(ui, |ui| {
                    ui.heading("Mouse and keys");
                    table(ui, "help mouse", "on the image", &MOUSE);
                    ui.add_space(6.0);
                    table(ui, "help keys", "keys", &KEYS);
                    ui.add_space(6.0);
                    if ui.button("Close").clicked() {
                        self.open = false;
                    }
                });
            });
    }
}

/// A titled two-column table: what to do, what it does.
fn table(ui: &mut egui::Ui, id: &str, title: &str, rows: &[(&str, &str)]) {
    ui.strong(title);
    egui::Grid::new(id)
        .num_columns(2)
        .spacing([16.0, 2.0])
        .show(ui, |ui| {
            for (input, action) in rows {
                ui.monospace(*input);
                ui.label(*action);
                ui.end_row();
            }
        });
}
