//! The window's side of context and state: the box outline and axes over
//! the image ([`crate::overlay`]), "Save view" / "Open view" as scene files
//! and saved images under unique names ([`crate::view_file`]). Kept apart
//! from `app.rs`, which only calls in here.
//!
//! Nothing is replaced silently: a new name never replaces a file (it is
//! created only if absent), and Save view to a typed path that exists asks
//! first. Saved files go beside the data the user opened (`viewer
//! --open`), else into the current directory, or where the user typed;
//! never into a cache folder, and a saved view names the data as the user
//! opened them, not the grid file the job converted them to.

use super::ViewerApp;
use crate::view_file;
use eframe::egui;
use protocol::scene_file::DataSource;
use std::path::{Path, PathBuf};

impl ViewerApp {
    /// The outline and triad over the image in `rect`, from the camera of
    /// the frame on screen.
    pub(super) fn paint_context(&self, ui: &egui::Ui, rect: egui::Rect) {
        let frame = self.reception.frame.as_ref();
        let world = self.dataset.as_ref().and_then(|d| d.world_box);
        let anatomical = self.dataset.as_ref().and_then(|d| d.axes.as_deref());
        let dimensions = self.dataset.as_ref().map_or(3, |d| d.dimensions);
        let reduction = frame.and_then(|f| f.start.rendering.reduction.as_ref());
        let labels = crate::overlay::axis_labels(anatomical, dimensions, reduction);
        if let (true, Some(frame), Some(world)) = (self.context_overlay, frame, world) {
            // An iso-surface is opaque where it is drawn: a pixel that
            // shows more than the background hides the back edges.
            let shading = frame.shading_shown();
            let background = protocol::rendering::to_rgba8([
                shading.background[0],
                shading.background[1],
                shading.background[2],
                1.0,
            ]);
            let width = frame.start.view.width as usize;
            let pixels = frame.received().len();
            let covered = |p: glam::DVec2| {
                let (x, y) = (p.x.max(0.0) as usize, p.y.max(0.0) as usize);
                let at = (y * width + x.min(width - 1)).min(pixels - 1);
                frame.received()[at] && frame.rgba[4 * at..4 * at + 4] != background
            };
            let iso = shading.mode == protocol::rendering::Mode::Iso;
            let covered: Option<&dyn Fn(glam::DVec2) -> bool> = iso.then_some(&covered);
            let view = &frame.start.view;
            crate::overlay::paint(ui.painter(), rect, view, &world, &labels, covered);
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
    /// user opened them) to the path field's file, or to a new name when
    /// the field is empty; says where. A typed file that exists is not
    /// replaced until the user says so ([`Self::replace_dialog`]).
    pub(super) fn save_view(&mut self) {
        let typed = PathBuf::from(self.view_path.trim());
        let existing = !typed.as_os_str().is_empty() && typed.symlink_metadata().is_ok();
        if existing {
            self.status = format!(
                "{} exists: replace it (what it holds now is lost), or type a new name",
                typed.display()
            );
            self.replace = Some(typed);
            return;
        }
        self.finish_save_view(None);
    }

    /// Saves the view, replacing `replace` (the user said yes to it) or
    /// creating the file.
    fn finish_save_view(&mut self, replace: Option<PathBuf>) {
        self.status = match self.try_save_view(replace) {
            Ok(path) => {
                self.view_path = path.display().to_string();
                let said = format!("saved view {}", path.display());
                crate::say!("{said}");
                said
            }
            Err(error) => format!("could not save the view: {error}"),
        };
    }

    fn try_save_view(&self, replace: Option<PathBuf>) -> Result<PathBuf, String> {
        let frame = self.reception.frame.as_ref().ok_or("no frame yet")?;
        let facts = self.dataset.as_ref();
        let source = self
            .saved_source()
            .ok_or("the relay did not say which data it renders")?;
        let (path, replacing) = match (replace, self.view_path.trim()) {
            (Some(path), _) => (path, true),
            (None, "") => (self.unique_path("toml")?, true),
            (None, typed) => (typed.into(), false),
        };
        refuse_cache(&path)?;
        // How the pixels travel is this window's business, not the view's.
        let view = &protocol::View {
            pixel_format: protocol::PixelFormat::default(),
            ..frame.start.view
        };
        let rendering = &frame.rendering_shown();
        let world = facts.and_then(|f| f.world_box);
        let mut text = view_file::scene_text(&source, world, view, rendering)?;
        if let Some(note) = self.converted_note() {
            text = format!("{note}{text}");
        }
        // A new name was reserved empty by `unique_path`: filled in place.
        view_file::write(&path, &text, replacing).map_err(|e| e.to_string())?;
        Ok(path)
    }

    /// The yes-or-no of a Save view that would replace a file.
    pub(super) fn replace_dialog(&mut self, ctx: &egui::Context) {
        let Some(path) = self.replace.clone() else {
            return;
        };
        let mut answer = None;
        egui::Modal::new(egui::Id::unique("replace the view file")).show(ctx, |ui| {
            ui.label(format!(
                "{} exists. Replace it with this view? What it holds now (its comments too) is lost.",
                path.display()
            ));
            ui.horizontal(|ui| {
                if ui.button("Replace").clicked() {
                    answer = Some(true);
                }
                if ui.button("Cancel").clicked() || ui.input(|i| i.key_pressed(egui::Key::Escape)) {
                    answer = Some(false);
                }
            });
        });
        match answer {
            Some(true) => {
                self.replace = None;
                self.finish_save_view(Some(path));
            }
            Some(false) => {
                self.replace = None;
                self.status = format!(
                    "not saved: {} kept as it was (type a new name, or clear the field for one)",
                    path.display()
                );
            }
            None => {}
        }
    }

    /// What a saved view or image names as its data: what the user opened
    /// (`viewer --open`), else what the relay says it renders.
    fn saved_source(&self) -> Option<DataSource> {
        match self.opened.first() {
            Some(opened) => Some(DataSource {
                dataset: Some(std::path::absolute(opened).unwrap_or(opened.clone())),
                ..DataSource::default()
            }),
            None => self.dataset.as_ref()?.source.clone(),
        }
    }

    /// For data the job converted (`viewer --open` of a volume, an SG++
    /// pair, ...): the comment that says how to render the saved view.
    fn converted_note(&self) -> Option<String> {
        let opened = self.saved_source()?.dataset?;
        let rendered = self.dataset.as_ref()?.source.as_ref()?.dataset.clone();
        if rendered.as_deref() == Some(opened.as_path()) {
            return None;
        }
        let pair = match self.opened.get(1) {
            Some(second) => format!(" {}", second.display()),
            None => String::new(),
        };
        Some(format!(
            "# The data were opened with `viewer --open {}{pair}`, which renders the grid\n\
             # file `sgrid prepare` makes of them: before `render-node render --scene`,\n\
             # set `dataset` to the path that `sgrid prepare` prints for them.\n",
            opened.display()
        ))
    }

    /// Where new names go: beside the data the user opened, else the
    /// current directory; never a cache folder.
    fn save_folder(&self) -> Result<PathBuf, String> {
        let beside = self
            .opened
            .first()
            .and_then(|p| p.parent())
            .map(|p| match p {
                p if p.as_os_str().is_empty() => Path::new("."),
                p => p,
            });
        let folder = beside.unwrap_or(Path::new(".")).to_path_buf();
        refuse_cache(&folder.join("_"))?;
        Ok(folder)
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
        let source = self.saved_source();
        let job = (source.as_ref(), facts.and_then(|f| f.world_box));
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

    /// A new file name in [`Self::save_folder`], for this dataset, now
    /// (created empty, so nobody else takes it).
    fn unique_path(&self, extension: &str) -> Result<PathBuf, String> {
        let folder = self.save_folder()?;
        let source = self.saved_source();
        view_file::unique_path(
            &folder,
            source.as_ref(),
            extension,
            std::time::SystemTime::now(),
        )
        .map_err(|e| format!("no new file name in {}: {e}", folder.display()))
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

/// Refuses a file in a cache folder (`$XDG_CACHE_HOME`, `~/.cache`):
/// what lives there may be removed or replaced by the programs that keep
/// it, and `sgrid prepare`'s converted grids are there.
fn refuse_cache(path: &Path) -> Result<(), String> {
    let folder = path.parent().filter(|p| !p.as_os_str().is_empty());
    let real = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let folder = real(folder.unwrap_or(Path::new(".")));
    let home_cache = std::env::var_os("HOME").map(|home| PathBuf::from(home).join(".cache"));
    let xdg = std::env::var_os("XDG_CACHE_HOME").filter(|d| !d.is_empty());
    for cache in home_cache.into_iter().chain(xdg.map(PathBuf::from)) {
        if folder.starts_with(real(&cache)) {
            return Err(format!(
                "{} is in the cache folder {}: a saved file does not belong there (type a path elsewhere)",
                path.display(),
                cache.display()
            ));
        }
    }
    Ok(())
}
