//! The desktop window. A network thread owns the connection and hands
//! messages to the UI over a channel, waking it with `request_repaint`; the
//! UI never blocks and repaints only when something arrived or the user
//! moved, so it costs no CPU when idle.

use crate::client::{self, Reception, Update};
use crate::preview_worker::PreviewWorker;
use crate::settings::SettingsPanel;
use eframe::egui;
use protocol::{Message, Rendering, View, ViewChange};
use std::sync::mpsc;
use std::time::Duration;

pub struct Options {
    pub address: String,
    pub token: String,
    /// Close the window once a frame is complete (for scripted runs).
    pub exit_when_done: bool,
    /// Once a frame is complete and on screen: save a screenshot of the
    /// window here, print where the image is in it, and close.
    pub screenshot_when_done: Option<std::path::PathBuf>,
}

/// What the network thread tells the UI (public so that tests and the UI
/// benchmark can drive the window without a relay).
pub enum NetEvent {
    Status(String),
    Connected {
        render_ranks: u32,
        dataset: Option<protocol::DatasetFacts>,
    },
    Message(Message),
}

pub fn run(options: Options) -> anyhow::Result<()> {
    let native = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("sparsecast")
            .with_inner_size([720.0, 640.0]),
        ..Default::default()
    };
    eframe::run_native(
        "sparsecast",
        native,
        Box::new(move |creation| {
            Ok(Box::new(ViewerApp::start(
                creation.egui_ctx.clone(),
                options,
            )))
        }),
    )
    .map_err(|e| anyhow::anyhow!("could not open the viewer window: {e}"))
}

pub struct ViewerApp {
    events: mpsc::Receiver<NetEvent>,
    views: tokio::sync::mpsc::UnboundedSender<ViewChange>,
    reception: Reception,
    status: String,
    render_ranks: u32,
    texture: Option<egui::TextureHandle>,
    texture_stale: bool,
    /// The view (and, after a settings change, the rendering) the user is
    /// steering to; sent once per UI frame at most.
    wanted: Option<ViewChange>,
    wanted_sent: bool,
    exit_when_done: bool,
    screenshot_when_done: Option<std::path::PathBuf>,
    /// Where the image was drawn last, in points.
    image_rect: Option<egui::Rect>,
    /// When the current frame's start arrived (for elapsed and remaining).
    frame_started: Option<std::time::Instant>,
    /// The first view seen: what Reset returns to.
    home: Option<View>,
    /// Show only the pixels received, no preview fill.
    received_only: bool,
    address: String,
    /// What the relay said about the dataset.
    dataset: Option<protocol::DatasetFacts>,
    /// Makes the previews; started with the first UI frame (it needs the
    /// context to wake the UI).
    previews: Option<PreviewWorker>,
    settings: SettingsPanel,
    legend: crate::legend::Legend,
    /// Why the last settings change was not sent (it should not happen: the
    /// panel's widgets keep values valid).
    settings_error: Option<String>,
    /// The relay sent a bad message: the connection is closed for good,
    /// the status says why, and nothing more is taken from it.
    closed: bool,
}

impl ViewerApp {
    fn start(ctx: egui::Context, options: Options) -> Self {
        let (event_tx, events) = mpsc::channel();
        let (views, view_rx) = tokio::sync::mpsc::unbounded_channel();
        let (address, token) = (options.address.clone(), options.token.clone());
        std::thread::Builder::new()
            .name("viewer-net".into())
            .spawn(move || network_thread(address, token, ctx, event_tx, view_rx))
            .expect("spawning the network thread");
        Self::new(events, views, &options)
    }

    /// The UI fed by `events` and sending view changes to `views`: the
    /// network thread's two ends, or a test's.
    pub fn new(
        events: mpsc::Receiver<NetEvent>,
        views: tokio::sync::mpsc::UnboundedSender<ViewChange>,
        options: &Options,
    ) -> Self {
        Self {
            events,
            views,
            reception: Reception::default(),
            status: format!("connecting to {}", options.address),
            render_ranks: 0,
            texture: None,
            texture_stale: false,
            wanted: None,
            wanted_sent: true,
            exit_when_done: options.exit_when_done,
            screenshot_when_done: options.screenshot_when_done.clone(),
            image_rect: None,
            frame_started: None,
            home: None,
            received_only: false,
            previews: None,
            address: options.address.clone(),
            dataset: None,
            settings: SettingsPanel::default(),
            legend: Default::default(),
            settings_error: None,
            closed: false,
        }
    }

    fn drain_events(&mut self, ctx: &egui::Context) {
        while let Ok(event) = self.events.try_recv() {
            if self.closed {
                continue;
            }
            match event {
                NetEvent::Status(status) => self.status = status,
                NetEvent::Connected {
                    render_ranks,
                    dataset,
                } => {
                    self.render_ranks = render_ranks;
                    self.reception.connected(render_ranks);
                    self.dataset = dataset;
                    self.status = "connected".into();
                }
                NetEvent::Message(message) => match self.reception.apply(message) {
                    Ok(Update::NewFrame) => {
                        self.texture_stale = true;
                        if self.home.is_none() {
                            self.home = self.reception.frame.as_ref().map(|f| f.start.view);
                        }
                        self.status = "rendering".into();
                        self.frame_started = Some(std::time::Instant::now());
                        self.forget_wanted_if_shown();
                    }
                    Ok(Update::Pixels) => self.texture_stale = true,
                    Ok(Update::Done(done)) => {
                        self.texture_stale = true;
                        self.status = format!("frame complete in {} ms", done.elapsed_ms);
                        if self.exit_when_done || self.screenshot_when_done.is_some() {
                            crate::say!(
                                "frame complete: {} pixels in {} ms (epoch {})",
                                done.pixels,
                                done.elapsed_ms,
                                done.epoch
                            );
                        }
                        if self.exit_when_done && self.screenshot_when_done.is_none() {
                            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                        }
                    }
                    Ok(Update::Nothing | Update::Progress) => {}
                    Err(error) if error.is::<client::BadMessage>() => {
                        self.status = format!("error: {error:#}; disconnected");
                        // Dropping our end of the view channel ends the
                        // network thread, which closes the connection.
                        self.views = tokio::sync::mpsc::unbounded_channel().0;
                        self.closed = true;
                    }
                    Err(error) => self.status = format!("error: {error:#}"),
                },
            }
        }
    }

    /// Shows a preview that came back from the worker, and asks for the
    /// next one when pixels arrived since; never waits.
    fn refresh_texture(&mut self, ctx: &egui::Context) {
        let worker = self
            .previews
            .get_or_insert_with(|| PreviewWorker::start(ctx.clone()));
        if let Some(preview) = worker.take() {
            // A preview of an older epoch is stale: never shown.
            let epoch = self.reception.frame.as_ref().map(|f| f.epoch());
            if Some(preview.epoch) == epoch {
                if let Some(frame) = &self.reception.frame {
                    self.legend.frame_shown(&frame.start.rendering.shading);
                }
                let size = preview.image.size;
                match &mut self.texture {
                    Some(texture) if texture.size() == size => {
                        texture.set(preview.image, egui::TextureOptions::NEAREST)
                    }
                    _ => {
                        self.texture = Some(ctx.load_texture(
                            "frame",
                            preview.image,
                            egui::TextureOptions::NEAREST,
                        ))
                    }
                }
            }
        }
        let Some(frame) = &self.reception.frame else {
            return;
        };
        let fill = match self.received_only {
            true => protocol::preview::Fill::None,
            false => protocol::preview::Fill::PullPush,
        };
        if self.texture_stale && worker.request(frame, fill) {
            self.texture_stale = false;
        }
    }
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.show(ui);
    }
}

impl ViewerApp {
    /// The whole window's contents, one UI frame.
    pub fn show(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        self.drain_events(&ctx);
        self.refresh_texture(&ctx);
        egui::Panel::top("status").show(ui, |ui| {
            ui.horizontal(|ui| {
                ui.label(format!("relay {}: {}", self.address, self.status));
                if self.render_ranks > 0 {
                    ui.label(format!("{} render ranks", self.render_ranks));
                }
            });
            if let Some(facts) = &self.dataset {
                ui.label(dataset_line(facts));
            }
            if let Some(frame) = &self.reception.frame {
                crate::status::FrameStatus {
                    frame,
                    progress: self.reception.progress.as_ref(),
                    started: self.frame_started,
                    done: self.reception.done.as_ref(),
                }
                .show(ui);
            }
        });
        egui::Panel::top("tools").show(ui, |ui| self.toolbar(ui));
        if self.settings.open {
            // A fixed width: the transfer function's plot must not move
            // under the pointer when a row below it changes.
            egui::Panel::right("settings")
                .resizable(false)
                .exact_size(320.0)
                .show(ui, |ui| {
                    egui::ScrollArea::vertical()
                        .scroll_bar_visibility(
                            egui::scroll_area::ScrollBarVisibility::AlwaysVisible,
                        )
                        .show(ui, |ui| self.settings_panel(ui))
                });
        }
        egui::CentralPanel::default().show(ui, |ui| {
            let Some(texture) = &self.texture else {
                ui.centered_and_justified(|ui| ui.label("waiting for the first frame"));
                return;
            };
            let image = egui::Image::new(texture)
                .fit_to_exact_size(ui.available_size())
                .maintain_aspect_ratio(true);
            let response = ui.add(image.sense(egui::Sense::click_and_drag()));
            self.image_rect = Some(response.rect);
            let range = crate::settings::value_range(self.dataset.as_ref());
            self.legend.paint(ui, response.rect, range);
            self.steer(ui, &response);
        });
        self.shortcuts(&ctx);
        self.screenshot_if_done(&ctx);
        if !self.wanted_sent {
            if let Some(change) = &self.wanted {
                let _ = self.views.send(change.clone());
            }
            self.wanted_sent = true;
        }
    }
}

impl ViewerApp {
    /// The view to change: the one being steered to, else the one on screen.
    fn steered_view(&self) -> Option<View> {
        let frame = self.reception.frame.as_ref();
        self.wanted
            .as_ref()
            .map(|w| w.view)
            .or_else(|| frame.map(|f| f.start.view))
    }

    /// Once the relay's frame is what this window asked for, steer from the
    /// frame again: a later change by another viewer then shows here (in
    /// the settings panel too) instead of this window's older request.
    fn forget_wanted_if_shown(&mut self) {
        let (Some(wanted), Some(frame)) = (&self.wanted, &self.reception.frame) else {
            return;
        };
        let start = &frame.start;
        let same_rendering = wanted
            .rendering
            .as_ref()
            .is_none_or(|r| *r == start.rendering);
        if self.wanted_sent && wanted.view == start.view && same_rendering {
            self.wanted = None;
        }
    }

    /// The rendering to change: the one asked for last, else the frame's.
    fn steered_rendering(&self) -> Option<Rendering> {
        let frame = self.reception.frame.as_ref();
        let asked = self.wanted.as_ref().and_then(|w| w.rendering.clone());
        asked.or_else(|| frame.map(|f| f.start.rendering.clone()))
    }

    /// A camera change sends no rendering unless this window changed it, so
    /// that it never undoes another viewer's settings.
    fn set_camera(&mut self, change: impl FnOnce(&protocol::Camera) -> protocol::Camera) {
        if let Some(mut view) = self.steered_view() {
            view.camera = change(&view.camera);
            let rendering = self.wanted.take().and_then(|w| w.rendering);
            self.wanted = Some(ViewChange { view, rendering });
            self.wanted_sent = false;
        }
    }

    /// The settings panel, on the view and rendering being steered to.
    fn settings_panel(&mut self, ui: &mut egui::Ui) {
        let (Some(mut view), Some(mut rendering)) = (self.steered_view(), self.steered_rendering())
        else {
            ui.label("settings appear with the first frame");
            return;
        };
        let facts = self.dataset.as_ref();
        if self.settings.show(ui, &mut view, &mut rendering, facts) {
            match view.validate().and_then(|()| rendering.validate()) {
                Ok(()) => {
                    self.wanted = Some(ViewChange {
                        view,
                        rendering: Some(rendering),
                    });
                    self.wanted_sent = false;
                    self.settings_error = None;
                }
                Err(error) => self.settings_error = Some(format!("not sent: {error}")),
            }
        }
        if let Some(error) = &self.settings_error {
            ui.colored_label(ui.visuals().error_fg_color, error);
        }
    }

    /// ParaView's mouse: left-drag orbits, shift- or middle-drag pans,
    /// right-drag and the wheel zoom.
    fn steer(&mut self, ui: &egui::Ui, response: &egui::Response) {
        use crate::navigation::{orbit, pan, zoom, zoom_factor};
        if response.drag_started() {
            // Steer from what is on screen, which another viewer may have
            // changed since our last drag.
            self.wanted = None;
        }
        let delta = response.drag_delta();
        let (dx, dy) = (delta.x as f64, delta.y as f64);
        let shift = ui.input(|i| i.modifiers.shift);
        let height = response.rect.height() as f64;
        if delta != egui::Vec2::ZERO {
            if response.dragged_by(egui::PointerButton::Middle)
                || (shift && response.dragged_by(egui::PointerButton::Primary))
            {
                self.set_camera(|c| pan(c, dx, dy, height));
            } else if response.dragged_by(egui::PointerButton::Primary) {
                self.set_camera(|c| orbit(c, dx, dy));
            } else if response.dragged_by(egui::PointerButton::Secondary) {
                self.set_camera(|c| zoom(c, zoom_factor(-dy)));
            }
        }
        if response.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y) as f64;
            if scroll != 0.0 {
                self.set_camera(|c| zoom(c, zoom_factor(scroll)));
            }
        }
    }

    /// R resets, X/Y/Z look along the axis (with Shift, the opposite way),
    /// + and - zoom.
    fn shortcuts(&mut self, ctx: &egui::Context) {
        use crate::navigation::{look_along, zoom, Axis};
        use egui::Key;
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        let (pressed, shift) = ctx.input(|i| {
            let keys = [
                Key::R,
                Key::X,
                Key::Y,
                Key::Z,
                Key::Plus,
                Key::Equals,
                Key::Minus,
            ];
            (keys.map(|k| i.key_pressed(k)), i.modifiers.shift)
        });
        let [reset, x, y, z, plus, equals, minus] = pressed;
        if reset {
            self.reset();
        }
        for (hit, plus_axis, minus_axis) in [
            (x, Axis::PlusX, Axis::MinusX),
            (y, Axis::PlusY, Axis::MinusY),
            (z, Axis::PlusZ, Axis::MinusZ),
        ] {
            if hit {
                let axis = if shift { minus_axis } else { plus_axis };
                self.set_camera(|c| look_along(c, axis));
            }
        }
        if plus || equals {
            self.set_camera(|c| zoom(c, 0.8));
        }
        if minus {
            self.set_camera(|c| zoom(c, 1.25));
        }
    }

    /// `--screenshot-when-done`: once the complete frame's preview is the
    /// texture on screen, ask for a screenshot; its callback writes it,
    /// says where the image is, and closes the window.
    fn screenshot_if_done(&mut self, ctx: &egui::Context) {
        let complete = self
            .reception
            .frame
            .as_ref()
            .is_some_and(|f| f.is_complete());
        let shown = !self.texture_stale && self.previews.as_ref().is_some_and(|w| !w.is_busy());
        let (Some(rect), true, true) = (self.image_rect, complete, shown) else {
            return;
        };
        let Some(path) = self.screenshot_when_done.take() else {
            return;
        };
        let pixels_per_point = ctx.pixels_per_point();
        // What the transfer-function editor plots, for tests that check a
        // first look at data: the control points and the plotted range.
        let values: Vec<f64> = self
            .steered_rendering()
            .map(|r| r.shading.transfer.iter().map(|p| p.value).collect())
            .unwrap_or_default();
        let range = crate::settings::value_range(self.dataset.as_ref());
        let transfer_line =
            format!("transfer function: control points at {values:?}, plotted over {range:?}");
        let legend_line = self.legend.screenshot_line();
        let closer = ctx.clone();
        ctx.request_screenshot(move |image| {
            let [width, height] = image.size;
            let rgba: Vec<u8> = image.pixels.iter().flat_map(|c| c.to_array()).collect();
            match protocol::image_file::write_png(&path, width as u32, height as u32, &rgba) {
                Ok(()) => crate::say!(
                    "screenshot {}: image at {} {} size {} {} points, {pixels_per_point} pixels per point\n{transfer_line}\n{legend_line}",
                    path.display(),
                    rect.min.x,
                    rect.min.y,
                    rect.width(),
                    rect.height()
                ),
                Err(error) => eprintln!("viewer: {error}"),
            }
            closer.send_viewport_cmd(egui::ViewportCommand::Close);
        });
        ctx.request_repaint();
    }

    fn reset(&mut self) {
        if let Some(home) = self.home {
            self.set_camera(|_| home.camera);
        }
    }

    fn toolbar(&mut self, ui: &mut egui::Ui) {
        use crate::navigation::{look_along, Axis};
        ui.horizontal(|ui| {
            if ui
                .button("Reset")
                .on_hover_text("R: the first view")
                .clicked()
            {
                self.reset();
            }
            for axis in Axis::ALL {
                let hover = format!("look along {} (X, Y, Z; Shift: minus)", axis.label());
                if ui.button(axis.label()).on_hover_text(hover).clicked() {
                    self.set_camera(|c| look_along(c, axis));
                }
            }
            ui.separator();
            if ui
                .checkbox(&mut self.received_only, "received only")
                .on_hover_text("show only the pixels received, no preview fill")
                .changed()
            {
                self.texture_stale = true;
            }
            self.legend.toggle(ui);
            ui.separator();
            ui.toggle_value(&mut self.settings.open, "Settings")
                .on_hover_text("mode, transfer function, iso-surfaces, tolerance, image size");
            ui.separator();
            for extension in ["png", "exr"] {
                if ui
                    .button(format!("Save {}", extension.to_uppercase()))
                    .clicked()
                {
                    self.status = self.save(extension);
                }
            }
        });
    }

    /// Writes the frame on screen (received pixels, no fill) to the current
    /// directory; the EXR holds the float pixels when the frame has them.
    fn save(&self, extension: &str) -> String {
        let Some(frame) = &self.reception.frame else {
            return "nothing to save yet".into();
        };
        let path =
            std::path::PathBuf::from(format!("sparsecast-epoch{}.{extension}", frame.epoch()));
        match crate::headless::write_output(&path, frame) {
            Ok(()) => format!("saved {}", path.display()),
            Err(error) => format!("could not save: {error}"),
        }
    }
}

/// `blobs (linear basis, regular, level 6, 2561 points, values 0 to 1.25)`.
fn dataset_line(facts: &protocol::DatasetFacts) -> String {
    let number = |v: f64| match v.abs() {
        0.0 => "0".to_string(),
        a if (1e-3..1e5).contains(&a) => format!("{v:.4}"),
        _ => format!("{v:.3e}"),
    };
    let [low, high] = facts.value_range.map(number);
    format!(
        "{} ({} basis, {}, level {}, {} points, values {low} to {high})",
        facts.description, facts.basis, facts.storage, facts.level, facts.points
    )
}

/// Connects, forwards messages to the UI, sends view changes; reconnects
/// with backoff when the relay is gone.
fn network_thread(
    address: String,
    token: String,
    ctx: egui::Context,
    events: mpsc::Sender<NetEvent>,
    mut views: tokio::sync::mpsc::UnboundedReceiver<ViewChange>,
) {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("tokio runtime");
    runtime.block_on(async move {
        let send = |event: NetEvent| {
            // Pixels and progress repaint at most 10 times a second: the
            // image itself changes when a preview is ready (the worker wakes
            // the UI then), so these repaints only move the status; on a
            // shared machine the window must not eat the render ranks' CPU.
            let soon = matches!(event, NetEvent::Message(Message::Pixels(_) | Message::Progress(_)));
            let open = events.send(event).is_ok();
            match soon {
                true => ctx.request_repaint_after(Duration::from_millis(100)),
                false => ctx.request_repaint(),
            }
            open
        };
        let mut backoff = Duration::from_millis(250);
        loop {
            match client::connect(&address, &token, Duration::from_secs(5)).await {
                Err(error) if error.is::<client::BadMessage>() => {
                    send(NetEvent::Status(format!("error: {error:#}; disconnected")));
                    return;
                }
                Err(error) => match error.downcast_ref::<client::Refused>() {
                    // A wrong token stays wrong: say what to do, stop.
                    Some(refused) if !refused.may_pass_later() => {
                        send(NetEvent::Status(format!("{refused}: {}", refused.advice())));
                        return;
                    }
                    _ => {
                    if !send(NetEvent::Status(format!("{error:#}; retrying in {backoff:?}"))) {
                        return;
                    }
                    tokio::time::sleep(backoff).await;
                    backoff = (backoff * 2).min(Duration::from_secs(5));
                    continue;
                    }
                },
                Ok(mut connection) => {
                    backoff = Duration::from_millis(250);
                    let welcome = &connection.welcome;
                    let connected = NetEvent::Connected {
                        render_ranks: welcome.render_ranks,
                        dataset: welcome.dataset.clone(),
                    };
                    if !send(connected) {
                        return;
                    }
                    let lost = loop {
                        tokio::select! {
                            message = connection.reader.read_message() => match message {
                                Ok(Some(message)) => if !send(NetEvent::Message(message)) { return },
                                Ok(None) => break "the relay closed the connection".to_string(),
                                Err(error) => break format!("connection lost: {error}"),
                            },
                            change = views.recv() => match change {
                                Some(change) => if let Err(error) = connection.send_change(change).await {
                                    break format!("connection lost: {error:#}");
                                },
                                None => return,
                            },
                        }
                    };
                    if !send(NetEvent::Status(format!("{lost}; reconnecting"))) {
                        return;
                    }
                }
            }
        }
    });
}

#[cfg(test)]
mod tests;
