//! The window's side of context and state: the box outline and axes over
//! the image ([`crate::overlay`]), "Save view" / "Open view" as scene files
//! and saved images under unique names ([`crate::view_file`]). Kept apart
//! from `app.rs`, which only calls in here.

use super::ViewerApp;
use crate::view_file;
use eframe::egui;

impl ViewerApp {
    /// The outline and triad over the image in `rect`, from the camera of
    /// the frame on screen.
    pub(super) fn paint_context(&self, ui: &egui::Ui, rect: egui::Rect) {
        let frame = self.reception.frame.as_ref();
        let world = self.dataset.as_ref().and_then(|d| d.world_box);
        if let (true, Some(frame), Some(world)) = (self.context_overlay, frame, world) {
            crate::overlay::paint(ui.painter(), rect, &frame.start.view, &world);
        }
    }

    /// Toolbar: the overlay's toggle, the view file's path, Save and Open.
    pub(super) fn view_tools(&mut self, ui: &mut egui::Ui) {
        ui.checkbox(&mut self.context_overlay, "box & axes")
            .on_hover_text("the world box's outline and the X, Y, Z axes over the image");
        ui.separator();
        ui.add(
            egui::TextEdit::singleline(&mut self.view_path)
                .desired_width(160.0)
                .hint_text("scene file: new name"),
        );
        if ui
            .button("Save view")
            .on_hover_text(
                "Ctrl+S: the frame on screen as a scene file for render-node render --scene",
            )
            .clicked()
        {
            self.save_view();
        }
        if ui
            .button("Open view")
            .on_hover_text("Ctrl+O: apply a scene file's camera, size and rendering")
            .clicked()
        {
            self.open_view();
        }
    }

    /// Ctrl+S saves the view, Ctrl+O opens one (also while typing a path).
    pub(super) fn view_shortcuts(&mut self, ctx: &egui::Context) {
        let command = egui::Modifiers::COMMAND;
        let (save, open) = ctx.input_mut(|i| {
            (
                i.consume_key(command, egui::Key::S),
                i.consume_key(command, egui::Key::O),
            )
        });
        if save {
            self.save_view();
        }
        if open {
            self.open_view();
        }
    }

    /// Writes the frame on screen (its view and rendering, the data as the
    /// job resolved them) to the path field's file, or to a new name in
    /// the current directory when the field is empty; says where.
    pub(super) fn save_view(&mut self) {
        self.status = match self.try_save_view() {
            Ok(path) => {
                self.view_path = path.display().to_string();
                let said = format!("saved view {}", path.display());
                crate::say!("{said}");
                said
            }
            Err(error) => format!("could not save the view: {error}"),
        };
    }

    fn try_save_view(&self) -> Result<std::path::PathBuf, String> {
        let frame = self.reception.frame.as_ref().ok_or("no frame yet")?;
        let facts = self.dataset.as_ref();
        let source = facts
            .and_then(|f| f.source.as_ref())
            .ok_or("the relay did not say which data it renders")?;
        let path = match self.view_path.trim() {
            "" => self.unique_path("toml")?,
            typed => typed.into(),
        };
        let (view, rendering) = (&frame.start.view, &frame.start.rendering);
        let world = facts.and_then(|f| f.world_box);
        view_file::save(&path, source, world, view, rendering).map_err(|e| e.to_string())?;
        Ok(path)
    }

    /// Reads the path field's scene file and asks for its view; any error
    /// (the file is hostile input) is said in the status line.
    pub(super) fn open_view(&mut self) {
        self.status = match self.try_open_view() {
            Ok(said) => said,
            Err(error) => format!("could not open the view: {error}"),
        };
    }

    fn try_open_view(&mut self) -> Result<String, String> {
        let path = std::path::PathBuf::from(self.view_path.trim());
        if path.as_os_str().is_empty() {
            return Err("type the scene file's path first".into());
        }
        let (Some(view), Some(rendering)) = (self.steered_view(), self.steered_rendering()) else {
            return Err("no frame yet".into());
        };
        let file = view_file::read(&path).map_err(|e| e.to_string())?;
        let folder = path.parent().unwrap_or(std::path::Path::new("."));
        let facts = self.dataset.as_ref();
        let job = (
            facts.and_then(|f| f.source.as_ref()),
            facts.and_then(|f| f.world_box),
        );
        let opened = view_file::apply(&file, folder, &view, &rendering, job)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        self.wanted = Some(opened.change);
        self.wanted_sent = false;
        Ok(match opened.other_data {
            None => format!("opened view {}", path.display()),
            Some(other) => format!(
                "opened view {}: applied the view only, the data were not changed ({other})",
                path.display()
            ),
        })
    }

    /// A new file name in the current directory, for this dataset, now.
    fn unique_path(&self, extension: &str) -> Result<std::path::PathBuf, String> {
        let source = self.dataset.as_ref().and_then(|f| f.source.as_ref());
        view_file::unique_path(
            std::path::Path::new("."),
            source,
            extension,
            std::time::SystemTime::now(),
        )
        .map_err(|e| format!("no new file name in the current directory: {e}"))
    }

    /// Writes the frame on screen (received pixels, no fill) under a new
    /// name; the EXR holds the float pixels when the frame has them.
    pub(super) fn save(&self, extension: &str) -> String {
        let Some(frame) = &self.reception.frame else {
            return "nothing to save yet".into();
        };
        let path = match self.unique_path(extension) {
            Ok(path) => path,
            Err(error) => return format!("could not save: {error}"),
        };
        match crate::headless::write_output(&path, frame) {
            Ok(()) => {
                let said = format!("saved {}", path.display());
                crate::say!("{said}");
                said
            }
            Err(error) => {
                // The name was reserved empty: leave no empty file behind.
                let _ = std::fs::remove_file(&path);
                format!("could not save: {error}")
            }
        }
    }
}
