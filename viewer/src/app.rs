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
    /// Start the slice player once the first frame is on screen, print
    /// each step as its frame is complete on screen, and close the window
    /// when the player stops (for scripted runs).
    pub play: bool,
    /// Once a frame is complete and on screen: save a screenshot of the
    /// window here, print where the image is in it, and close.
    pub screenshot_when_done: Option<std::path::PathBuf>,
    /// Once each frame is complete and on screen: save a screenshot of the
    /// window as `epoch-N.png` in this folder, print where the image is in
    /// it, and go on (for tests that steer the window meanwhile).
    pub screenshot_every_frame: Option<std::path::PathBuf>,
    /// Draw the world box's outline and the axes over the image at first.
    pub box_and_axes: bool,
    /// Render at the image area's size (from the first frame on, and after
    /// each resize); else keep the size the job's frames have.
    pub follow_the_window: bool,
    /// Switch to this mode at the first frame, as its button does (the
    /// data's fitted settings for it), if the job starts in another.
    pub mode: Option<protocol::rendering::Mode>,
    /// The job `--open` started: where its relay is after a restart.
    pub job: Option<crate::local_job::JobWatch>,
    /// Starts that job again once it ended for good.
    pub restart_job: Option<crate::local_job::JobRestarter>,
    /// The largest frame taken, in pixels (`--max-pixels`).
    pub max_pixels: u64,
    /// Replace screenshot files that exist (`--force`).
    pub force: bool,
    /// What `--open` opened, as the user named it (empty: a job of its
    /// own): what a saved view names and is saved beside, rather than the
    /// grid file the job converted it to.
    pub opened: Vec<std::path::PathBuf>,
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
    /// The job `--open` started is not running: it died and restarts,
    /// ended for good, or starts again as asked.
    JobDown(crate::local_job::JobState),
    /// The job's relay is at this address now (it started, or restarted).
    Relay(String),
}

/// The window's first size, in points: it fits a 1280 x 800 screen with
/// room for a title bar and a desktop's panel, and leaves the image the
/// largest part (about 1100 x 600 beside the closed settings).
pub const DEFAULT_WINDOW: [f32; 2] = [1200.0, 720.0];

/// The smallest window: the settings panel at its minimum width beside an
/// image area still worth looking at (`app/tests.rs` checks that every
/// settings widget fits at this size).
pub const MIN_WINDOW: [f32; 2] = [720.0, 480.0];

/// The settings panel's narrowest width, in points: every widget of every
/// mode tab fits in it (tested); the user may drag it wider.
pub const SETTINGS_MIN_WIDTH: f32 = 340.0;

pub fn run(options: Options) -> anyhow::Result<()> {
    let native = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("sparsecast")
            .with_inner_size(DEFAULT_WINDOW)
            .with_min_inner_size(MIN_WINDOW),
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
    /// The preview the texture holds (what the slice player steps on).
    on_screen: Option<slice_player::OnScreen>,
    /// The view (and, after a settings change, the rendering) the user is
    /// steering to; sent once per UI frame at most.
    wanted: Option<ViewChange>,
    wanted_sent: bool,
    exit_when_done: bool,
    /// See [`Options::play`]: `Some(started)` with `--play`.
    scripted_play: Option<bool>,
    screenshot_when_done: Option<std::path::PathBuf>,
    screenshot_every_frame: Option<std::path::PathBuf>,
    /// The epoch of the last screenshot `screenshot_every_frame` took.
    last_screenshot_epoch: Option<u64>,
    /// Where the image was drawn last, in points (see [`Self::image_rect`]).
    image_rect: Option<egui::Rect>,
    /// The central panel's room for the image, in points.
    image_area: Option<egui::Rect>,
    /// Where the settings panel was drawn last, in points (for tests).
    settings_rect: Option<egui::Rect>,
    /// The rendered image size follows the window (see `viewport`).
    follow: Follow,
    help: crate::help::Help,
    /// When the current frame's start arrived (for elapsed and remaining).
    frame_started: Option<std::time::Instant>,
    /// When the current frame's last new pixels arrived (the stall notice).
    last_pixels: Option<std::time::Instant>,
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
    /// Draw the world box's outline and the axes over the image.
    context_overlay: bool,
    /// The scene file "Save view" writes and "Open view" reads (empty: a
    /// new name beside the data opened, or in the current directory).
    view_path: String,
    /// The job `--open` started is not running (yet, or any more): what
    /// became of it. Its frame's progress is not shown meanwhile; once it
    /// ended for good, the window offers to start it again.
    job_down: Option<crate::local_job::JobState>,
    /// See [`Options::restart_job`].
    restart_job: Option<crate::local_job::JobRestarter>,
    /// The view and rendering to ask the restarted job's relay for.
    resume: Option<ViewChange>,
    /// A Save view that would replace a file, waiting for the user's yes.
    replace: Option<std::path::PathBuf>,
    /// See [`Options::opened`].
    opened: Vec<std::path::PathBuf>,
    /// See [`Options::force`].
    force: bool,
    /// The mapping of X-ray or MIP values this window shows, set by a
    /// settings change that only maps the values again (exposure, colour
    /// map) and so was not sent: each new frame of the same values is shown
    /// with it too, until a rendering is sent.
    mapping: Option<Rendering>,
    /// The window title last set ([`window_title`]).
    title: Option<String>,
    /// See [`Options::mode`]; taken at the first frame.
    start_mode: Option<protocol::rendering::Mode>,
}

impl ViewerApp {
    fn start(ctx: egui::Context, options: Options) -> Self {
        let (event_tx, events) = mpsc::channel();
        let (views, view_rx) = tokio::sync::mpsc::unbounded_channel();
        let relay = (options.address.clone(), options.token.clone());
        let job = options.job.clone();
        std::thread::Builder::new()
            .name("viewer-net".into())
            .spawn(move || network_thread_of(relay, job, ctx, event_tx, view_rx))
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
            reception: Reception::default().with_max_pixels(options.max_pixels),
            status: format!("connecting to {}", options.address),
            render_ranks: 0,
            texture: None,
            texture_stale: false,
            on_screen: None,
            wanted: None,
            wanted_sent: true,
            exit_when_done: options.exit_when_done,
            scripted_play: options.play.then_some(false),
            screenshot_when_done: options.screenshot_when_done.clone(),
            screenshot_every_frame: options.screenshot_every_frame.clone(),
            last_screenshot_epoch: None,
            image_rect: None,
            image_area: None,
            settings_rect: None,
            follow: Follow {
                on: options.follow_the_window,
                ..Follow::default()
            },
            help: crate::help::Help::default(),
            frame_started: None,
            last_pixels: None,
            home: None,
            received_only: false,
            previews: None,
            address: options.address.clone(),
            dataset: None,
            settings: SettingsPanel::default(),
            legend: Default::default(),
            settings_error: None,
            closed: false,
            context_overlay: options.box_and_axes,
            view_path: String::new(),
            job_down: None,
            restart_job: options.restart_job.clone(),
            resume: None,
            replace: None,
            opened: options.opened.clone(),
            force: options.force,
            mapping: None,
            title: None,
            start_mode: options.mode,
        }
    }

    /// Once the job ended for good: a button (and F5) that starts it again;
    /// the window then resumes the view and settings it showed.
    fn offer_to_restart_the_job(&mut self, ui: &mut egui::Ui) {
        let ended = matches!(
            self.job_down,
            Some(crate::local_job::JobState::Ended { .. })
        );
        let Some(restarter) = self.restart_job.as_ref().filter(|_| ended) else {
            return;
        };
        let button = ui
            .button("Start the job again")
            .on_hover_text("F5: start the job again, with the view shown before");
        if button.clicked() || ui.input(|i| i.key_pressed(egui::Key::F5)) {
            restarter.restart();
            crate::say!("window: asked to start the job again");
            self.status = "starting the job again".into();
            self.job_down = Some(crate::local_job::JobState::Starting);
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
                    self.job_down = None;
                    self.settings.dimensions.player.resend();
                }
                NetEvent::Relay(address) => self.address = address,
                NetEvent::JobDown(state) => {
                    let text = state.describe().unwrap_or_default();
                    // Said where the viewer was started too.
                    crate::say!("window: {text}");
                    self.status = text;
                    self.job_down = Some(state);
                    if self.resume.is_none() {
                        self.resume = self.steered_view().map(|view| ViewChange {
                            view,
                            rendering: self.steered_rendering(),
                        });
                    }
                }
                NetEvent::Message(message) => match self.reception.apply(message) {
                    Ok(Update::NewFrame) => {
                        self.texture_stale = true;
                        if self.home.is_none() {
                            self.home = self.reception.frame.as_ref().map(|f| f.start.view);
                            self.first_frame_arrived();
                        }
                        self.show_with_this_windows_mapping();
                        self.status = "rendering".into();
                        self.frame_started = Some(std::time::Instant::now());
                        self.last_pixels = self.frame_started;
                        self.resume_after_a_restart();
                        self.forget_wanted_if_shown();
                    }
                    Ok(Update::Pixels) => {
                        self.texture_stale = true;
                        self.last_pixels = Some(std::time::Instant::now());
                    }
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
                        let asked = self.wanted.is_none();
                        if self.exit_when_done && self.screenshot_when_done.is_none() && asked {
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
                    Err(error) => {
                        self.status = format!("error: {error:#}");
                        // The relay refused what we sent: a step it refused
                        // would be waited for forever.
                        if self.settings.dimensions.player.step().is_some() {
                            self.settings.dimensions.player.stop();
                            self.status += "; the player stopped";
                        }
                    }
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
                    self.legend.frame_shown(frame.shading_shown());
                }
                self.on_screen = Some(slice_player::OnScreen {
                    epoch: preview.epoch,
                    pixels: preview.pixels,
                });
                let size = preview.image.size;
                match &mut self.texture {
                    Some(texture) if texture.size() == size => {
                        texture.set(preview.image, IMAGE_FILTER)
                    }
                    _ => {
                        self.texture = Some(ctx.load_texture("frame", preview.image, IMAGE_FILTER))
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
        let title = window_title(&self.opened, self.dataset.as_ref());
        if self.title.as_ref() != Some(&title) {
            ctx.send_viewport_cmd(egui::ViewportCommand::Title(title.clone()));
            self.title = Some(title);
        }
        egui::Panel::top("status").show(ui, |ui| {
            ui.horizontal(|ui| {
                // The status may quote the relay: shown bounded and clean.
                let status = crate::printable(&self.status);
                ui.label(format!("relay {}: {status}", self.address));
                if self.render_ranks > 0 {
                    ui.label(format!("{} render ranks", self.render_ranks));
                }
                if let Some(clamped) = &self.follow.clamped {
                    ui.colored_label(ui.visuals().warn_fg_color, clamped);
                }
            });
            if let Some(facts) = &self.dataset {
                ui.label(dataset_line(facts, &self.opened));
            }
            if let Some(state) = &self.job_down {
                let said = match state {
                    crate::local_job::JobState::Preparing(_) => "no frame yet: the job is starting",
                    _ => "no frame: the job is not running",
                };
                ui.horizontal(|ui| {
                    ui.label(said);
                    self.offer_to_restart_the_job(ui);
                });
            } else if let Some(frame) = &self.reception.frame {
                crate::status::FrameStatus {
                    frame,
                    dimensions: self.dimensions(),
                    progress: self.reception.progress.as_ref(),
                    started: self.frame_started,
                    last_pixels: self.last_pixels,
                    done: self.reception.done.as_ref(),
                }
                .show(ui);
                if self.reception.done.is_none() {
                    // Elapsed time and a stall are news without any event.
                    ui.ctx().request_repaint_after(Duration::from_secs(1));
                }
            }
        });
        egui::Panel::top("tools").show(ui, |ui| self.toolbar(ui));
        self.settings_rect = None;
        if self.settings.open {
            // Resizable by the user only: its width does not follow the
            // rows, so the transfer function's plot does not move under
            // the pointer when a row below it changes. Every widget fits
            // at the minimum width (tested); content taller or wider than
            // the panel scrolls instead of being cut off.
            let panel = egui::Panel::right("settings")
                .resizable(true)
                .min_size(SETTINGS_MIN_WIDTH)
                .default_size(SETTINGS_MIN_WIDTH)
                .show(ui, |ui| {
                    egui::ScrollArea::both()
                        .scroll_bar_visibility(
                            egui::scroll_area::ScrollBarVisibility::VisibleWhenNeeded,
                        )
                        .show(ui, |ui| self.settings_panel(ui))
                });
            self.settings_rect = Some(panel.response.rect);
        }
        let central = egui::CentralPanel::default().show(ui, |ui| self.show_image(ui));
        self.help.keys(&ctx);
        self.help.show(&ctx, central.response.rect);
        self.replace_dialog(&ctx);
        self.shortcuts(&ctx);
        self.screenshot_if_done(&ctx);
        self.play(&ctx);
        // A pass egui discards (a layout settling) is run again at once:
        // only the pass that is shown sends, so that a dragged slider sends
        // one change per displayed frame.
        if !self.wanted_sent && !ctx.will_discard() {
            if let Some(change) = &self.wanted {
                let _ = self.views.send(change.clone());
            }
            self.wanted_sent = true;
        }
    }
}

/// How the frame's texture is sampled: linear both ways, so a magnified
/// frame is smooth rather than blocks of texels (at texel centres it is
/// still the streamed pixel); a shrunken one blends the four nearest
/// texels (there are no mipmaps: one much larger than its area aliases, as
/// with nearest sampling).
const IMAGE_FILTER: egui::TextureOptions = egui::TextureOptions::LINEAR;

/// Whether the rendered image size follows the window, and the window's
/// size waiting to settle.
struct Follow {
    on: bool,
    /// The window's size in physical pixels, debounced.
    window: crate::viewport::Debounce<[u32; 2]>,
    /// Send the image area's size with the next UI frame (following was
    /// just switched on).
    now: bool,
    /// Why the size asked for is smaller than the area, if it is.
    clamped: Option<String>,
}

impl Default for Follow {
    fn default() -> Self {
        Self {
            on: true,
            window: Default::default(),
            now: false,
            clamped: None,
        }
    }
}

impl ViewerApp {
    /// Where the image was drawn last, in points: the frame scaled to fit
    /// the central panel, centred. Overlays (legend, box outline, axes)
    /// draw over it.
    pub fn image_rect(&self) -> Option<egui::Rect> {
        self.image_rect
    }

    /// The central panel: the frame scaled to fit and centred (up or down,
    /// keeping its aspect), steered by the mouse.
    fn show_image(&mut self, ui: &mut egui::Ui) {
        let area = ui.available_rect_before_wrap();
        self.image_area = Some(area);
        self.follow_the_window(ui.ctx(), area);
        let Some(texture) = &self.texture else {
            ui.centered_and_justified(|ui| ui.label("waiting for the first frame"));
            return;
        };
        let rect = fit_centred(texture.size_vec2(), area, ui.ctx().pixels_per_point());
        let image = egui::Image::new(texture);
        let response = ui.allocate_rect(rect, egui::Sense::click_and_drag());
        image.paint_at(ui, rect);
        self.image_rect = Some(rect);
        self.paint_context(ui, rect);
        let range = crate::settings::value_range(self.dataset.as_ref());
        self.legend.paint(ui, rect, range);
        self.steer(ui, &response);
    }

    /// Follow mode: once the window has kept a new size for
    /// `viewport::SETTLE`, ask for an image the size of `area` in physical
    /// pixels (a view change, which restarts the frame).
    fn follow_the_window(&mut self, ctx: &egui::Context, area: egui::Rect) {
        use crate::viewport::{image_size, MAX_PIXELS};
        if !self.follow.on || self.steered_view().is_none() {
            return;
        }
        let ppp = ctx.pixels_per_point();
        let window = ctx.content_rect().size() * ppp;
        let window = [window.x.round() as u32, window.y.round() as u32];
        let now = ctx.input(|i| i.time);
        let resized = self.follow.window.observe(window, now).is_some();
        if let Some(wait) = self.follow.window.remaining(now) {
            ctx.request_repaint_after(Duration::from_secs_f64(wait));
        }
        if !(resized || std::mem::take(&mut self.follow.now)) {
            return;
        }
        let max_pixels = self.reception.max_pixels();
        let fitted = image_size(area.size().into(), ppp, max_pixels);
        self.follow.clamped = fitted.clamped.then(|| match max_pixels < MAX_PIXELS {
            true => format!(
                "image size clamped to {} x {}: this viewer takes at most {max_pixels} pixels (--max-pixels)",
                fitted.width, fitted.height
            ),
            false => format!(
                "image size clamped to {} x {}: the relay renders at most 4096² pixels",
                fitted.width, fitted.height
            ),
        });
        let same = self
            .steered_view()
            .is_some_and(|v| (v.width, v.height) == (fitted.width, fitted.height));
        if !same {
            self.set_view(|v| View {
                width: fitted.width,
                height: fitted.height,
                ..*v
            });
        }
    }
}

/// Where a texture of `size` (texels) goes in `area` (points): scaled to
/// fit, keeping its aspect, centred; its corners on whole physical pixels,
/// so the image's edges are sharp and a test can tell which screen pixel
/// shows which texel. A frame within a pixel of fitting (the size the
/// window asked for, after rounding) is shown 1:1, not resampled.
fn fit_centred(size: egui::Vec2, area: egui::Rect, pixels_per_point: f32) -> egui::Rect {
    let room = area.size() * pixels_per_point;
    let mut scale = (room.x / size.x).min(room.y / size.y);
    if ((1.0 - scale) * size.x).abs() <= 1.0 && ((1.0 - scale) * size.y).abs() <= 1.0 {
        scale = 1.0;
    }
    let pixels = (size * scale).round();
    let centre = area.center() * pixels_per_point;
    let min = (centre - pixels / 2.0).round();
    egui::Rect::from_min_size(min, pixels) / pixels_per_point
}

impl ViewerApp {
    /// The view to change: the one being steered to, else the one on screen;
    /// X-ray and MIP pixels travel as values, which this window maps to
    /// colour itself (so an exposure or colour-map change needs no frame).
    fn steered_view(&self) -> Option<View> {
        let frame = self.reception.frame.as_ref();
        let view = self
            .wanted
            .as_ref()
            .map(|w| w.view)
            .or_else(|| frame.map(|f| f.start.view));
        view.map(|view| View {
            pixel_format: protocol::PixelFormat::Value,
            ..view
        })
    }

    /// The job's first frame is the scene's size and format: ask at once
    /// for one of the window's image area, its pixels as values.
    fn first_frame_arrived(&mut self) {
        if self.follow.on {
            self.follow.now = true;
        }
        let format = self
            .reception
            .frame
            .as_ref()
            .map(|f| f.start.view.pixel_format);
        if format != Some(protocol::PixelFormat::Value) {
            self.set_view(|view| *view);
        }
        if let (Some(mode), Some(view), Some(mut rendering)) = (
            self.start_mode.take(),
            self.steered_view(),
            self.steered_rendering(),
        ) {
            let facts = self.dataset.as_ref();
            if self
                .settings
                .switch_mode(&mut rendering.shading, mode, facts)
            {
                self.want(view, rendering);
            }
        }
    }

    /// A new frame of the values this window last mapped differently is
    /// shown with its mapping too; one of other values ends the mapping.
    fn show_with_this_windows_mapping(&mut self) {
        let (Some(mapping), Some(frame)) = (&self.mapping, &mut self.reception.frame) else {
            return;
        };
        if frame.start.rendering == *mapping || frame.remap(mapping).is_err() {
            self.mapping = None;
        }
    }

    /// Shows the frame on screen as one of `rendering` by mapping its
    /// values again, if that is all `rendering` changes; whether a new
    /// frame must still be rendered: not if the frame keeps the display
    /// bound under the new mapping.
    fn remap_shown(&mut self, view: &View, rendering: &Rendering) -> Option<bool> {
        let frame = self.reception.frame.as_mut()?;
        if *view != frame.start.view || frame.remap(rendering).is_err() {
            return None;
        }
        self.texture_stale = true;
        self.mapping = Some(rendering.clone());
        Some(!frame.start.rendering.mapping_keeps_bound(rendering))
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
            .is_none_or(|r| *r == start.rendering || *r == frame.rendering_shown());
        if self.wanted_sent && wanted.view == start.view && same_rendering {
            self.wanted = None;
        }
    }

    /// The first frame of a restarted job's relay shows its data's first
    /// view: ask for the one shown before, with its settings.
    fn resume_after_a_restart(&mut self) {
        let (Some(resume), Some(frame)) = (&self.resume, &self.reception.frame) else {
            return;
        };
        let start = &frame.start;
        if resume.view != start.view || resume.rendering.as_ref() != Some(&start.rendering) {
            self.wanted = self.resume.take();
            self.wanted_sent = false;
        } else {
            self.resume = None;
        }
    }

    /// The rendering to change: the one asked for last, else the one on
    /// screen (the frame's, or this window's mapping of its values).
    fn steered_rendering(&self) -> Option<Rendering> {
        let frame = self.reception.frame.as_ref();
        let asked = self.wanted.as_ref().and_then(|w| w.rendering.clone());
        asked.or_else(|| frame.map(|f| f.rendering_shown()))
    }

    /// A camera change sends no rendering unless this window changed it, so
    /// that it never undoes another viewer's settings.
    fn set_camera(&mut self, change: impl FnOnce(&protocol::Camera) -> protocol::Camera) {
        self.set_view(|v| View {
            camera: change(&v.camera),
            ..*v
        });
    }

    /// A view change (camera or size) that keeps the rendering asked for,
    /// if any (see [`Self::set_camera`]).
    fn set_view(&mut self, change: impl FnOnce(&View) -> View) {
        if let Some(view) = self.steered_view() {
            let view = change(&view);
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
        let size = (view.width, view.height);
        let changed = self.settings.show(ui, &mut view, &mut rendering, facts);
        if (view.width, view.height) != size {
            // An explicit size: the window no longer decides it.
            self.follow.on = false;
        }
        if ui
            .checkbox(&mut self.follow.on, "image size follows the window")
            .on_hover_text("after a resize, render at the image area's size in pixels")
            .changed()
        {
            self.follow.now = self.follow.on;
        }
        if changed {
            self.want(view, rendering);
        }
        if let Some(error) = &self.settings_error {
            ui.colored_label(ui.visuals().error_fg_color, error);
        }
    }

    /// Steers to `view` with `rendering` if both are valid (the reduction
    /// for the data's axes); else the settings panel says why not.
    fn want(&mut self, view: View, rendering: Rendering) {
        let dimensions = self.dimensions();
        match view
            .validate()
            .and_then(|()| rendering.validate_for(dimensions))
        {
            Ok(()) if self.remap_shown(&view, &rendering) == Some(false) => {
                // Shown at once, and within the frame's display bound: no
                // frame to render. A change still waiting is moot now.
                self.wanted = None;
                self.wanted_sent = true;
                self.settings_error = None;
            }
            Ok(()) => {
                self.mapping = None;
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

    /// ParaView's mouse: left-drag orbits, shift- or middle-drag pans,
    /// right-drag and the wheel zoom.
    fn steer(&mut self, ui: &egui::Ui, response: &egui::Response) {
        use crate::navigation::{orbit, pan, wheel_zoom_factor, zoom, zoom_factor};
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
                self.set_camera(|c| zoom(c, wheel_zoom_factor(scroll)));
            }
        }
    }

    /// R resets, X/Y/Z look along the axis (with Shift, the opposite way),
    /// + and - zoom.
    fn shortcuts(&mut self, ctx: &egui::Context) {
        use crate::navigation::{look_along, zoom, Axis};
        use egui::Key;
        self.view_shortcuts(ctx);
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

    /// `--screenshot-when-done` and `--screenshot-every-frame`: once the
    /// complete frame's preview is the texture on screen, ask for a
    /// screenshot; its callback writes it, says where the image is, and
    /// (the first only) closes the window.
    fn screenshot_if_done(&mut self, ctx: &egui::Context) {
        // A frame of what this window asked for: not the job's first one
        // while the window's own size is on its way, say.
        let asked = self.wanted.is_none();
        let complete = self
            .reception
            .frame
            .as_ref()
            .filter(|f| asked && f.is_complete());
        let shown = !self.texture_stale && self.previews.as_ref().is_some_and(|w| !w.is_busy());
        let (Some(rect), Some(frame), true) = (self.image_rect, complete, shown) else {
            return;
        };
        let epoch = frame.epoch();
        let (path, close) = if let Some(path) = self.screenshot_when_done.take() {
            (path, true)
        } else if let Some(folder) = &self.screenshot_every_frame {
            if self.last_screenshot_epoch == Some(epoch) {
                return;
            }
            self.last_screenshot_epoch = Some(epoch);
            (folder.join(format!("epoch-{epoch}.png")), false)
        } else {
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
        let force = self.force;
        ctx.request_screenshot(move |image| {
            let [width, height] = image.size;
            let rgba: Vec<u8> = image.pixels.iter().flat_map(|c| c.to_array()).collect();
            // `viewer` refused existing files at its start; one that
            // appeared since is not replaced either.
            let written = match !force && path.symlink_metadata().is_ok() {
                true => Err(format!(
                    "{}: the file exists; not replaced without --force",
                    path.display()
                )),
                false => protocol::image_file::write_png(&path, width as u32, height as u32, &rgba)
                    .map_err(|e| e.to_string()),
            };
            match written {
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
            if close {
                closer.send_viewport_cmd(egui::ViewportCommand::Close);
            }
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
        // Wrapped: at the narrowest window a longer toolbar takes a second
        // row instead of running off the right edge.
        ui.horizontal_wrapped(|ui| {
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
            ui.toggle_value(&mut self.help.open, "Help")
                .on_hover_text("F1, ? or h: the mouse and keys");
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
        ui.horizontal(|ui| self.view_tools(ui));
    }
}

/// `grid file x.sgrid (linear basis, regular, level 6, 2561 points,
/// values 0 to 1.25)`; what the description says already (a built-in
/// function's: "blobs on a regular level-6 sparse grid (linear basis)") is
/// not said twice.
///
/// Under `viewer --open` (`opened`: the data as the user named them) a grid
/// file the job made of them is named as those data. Data of more than
/// three axes say so ("5-D"); their level, points and values are of the
/// 3D volume the job started with (the relay sends no facts of the
/// original grid).
fn dataset_line(facts: &protocol::DatasetFacts, opened: &[std::path::PathBuf]) -> String {
    let number = |v: f64| match v.abs() {
        0.0 => "0".to_string(),
        a if (1e-3..1e5).contains(&a) => format!("{v:.4}"),
        _ => format!("{v:.3e}"),
    };
    let [low, high] = facts.value_range.map(number);
    let description = match (opened, facts.description.starts_with("grid file ")) {
        ([_, ..], true) => opened_names(opened, |p| p.display().to_string()),
        _ => facts.description.clone(),
    };
    if facts.storage == "voxels" {
        // A volume rendered as its voxels: no basis, level or points.
        return format!(
            "{description}: {} voxels, values {low} to {high}",
            facts.points
        );
    }
    let axes = facts.dimensions;
    let mut parts = Vec::new();
    if axes > 3 && !description.contains(&format!("{axes}-dimensional")) {
        parts.push(format!("{axes}-D"));
    }
    if !description.contains(&format!("{} basis", facts.basis)) {
        parts.push(format!("{} basis", facts.basis));
    }
    if axes > 3 {
        // The facts are of the 3D volume, not of the grid of `axes` axes.
        if !description.contains(&format!("{} {axes}-dimensional", facts.storage)) {
            parts.push(facts.storage.clone());
        }
        if let Some(points) = facts.grid_points {
            parts.push(format!("{points} points"));
        }
        let volume = format!(
            "its first 3D volume: level {}, {} points, values {low} to {high}",
            facts.level, facts.points
        );
        return match parts.is_empty() {
            true => format!("{description} ({volume})"),
            false => format!("{description} ({}; {volume})", parts.join(", ")),
        };
    }
    if !description.contains(&format!("{} level-{}", facts.storage, facts.level)) {
        parts.push(format!("{}, level {}", facts.storage, facts.level));
    }
    parts.push(format!("{} points, values {low} to {high}", facts.points));
    format!("{description} ({})", parts.join(", "))
}

/// The paths `opened` as `name` gives each, an SG++ pair joined by " + ".
fn opened_names(
    opened: &[std::path::PathBuf],
    name: impl Fn(&std::path::Path) -> String,
) -> String {
    let names: Vec<String> = opened.iter().map(|p| name(p)).collect();
    names.join(" + ")
}

/// The window's title: "sparsecast \u{2014} " and the data's file name as
/// the user opened them (`viewer --open`, not the grid file the job made of
/// them), else the file or function the relay names, with "5-D" for data
/// of more than three axes; just "sparsecast" before anything is known.
/// It starts with the program's name, which scripts find the window by
/// (`xdotool search --name '^sparsecast( |$)'`).
fn window_title(opened: &[std::path::PathBuf], facts: Option<&protocol::DatasetFacts>) -> String {
    let file_name = |p: &std::path::Path| {
        p.file_name().map_or_else(
            || p.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
    };
    let source = facts.and_then(|f| f.source.as_ref());
    let name = match opened {
        [_, ..] => Some(opened_names(opened, file_name)),
        [] => source.and_then(|s| match (&s.dataset, &s.function) {
            (Some(path), _) => Some(file_name(path)),
            (None, Some(function)) => Some(function.clone()),
            (None, None) => None,
        }),
    };
    let axes = match facts.map_or(3, |f| f.dimensions) {
        3 => String::new(),
        d => format!(" ({d}-D)"),
    };
    match name {
        Some(name) => format!(
            "sparsecast \u{2014} {}",
            crate::relay_text(&format!("{name}{axes}"))
        ),
        None => "sparsecast".into(),
    }
}

/// Connects, forwards messages to the UI, sends view changes; reconnects
/// with backoff when the relay is gone.
#[cfg(test)]
fn network_thread(
    address: String,
    token: String,
    ctx: egui::Context,
    events: mpsc::Sender<NetEvent>,
    views: tokio::sync::mpsc::UnboundedReceiver<ViewChange>,
) {
    network_thread_of((address, token), None, ctx, events, views)
}

/// [`network_thread`] for a relay, or for the relay of `job` wherever
/// that job runs now.
fn network_thread_of(
    (address, token): (String, String),
    mut job: Option<crate::local_job::JobWatch>,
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
            let relay = match &mut job {
                None => crate::local_job::Endpoint {
                    address: address.clone(),
                    token: token.clone(),
                },
                Some(job) => {
                    let note = |state: &crate::local_job::JobState| {
                        let _ = send(NetEvent::JobDown(state.clone()));
                    };
                    let at_the_end = crate::local_job::AtTheEnd::WaitForARestart;
                    match crate::local_job::current_relay(job, at_the_end, note).await {
                        Some(relay) => {
                            let _ = send(NetEvent::Relay(relay.address.clone()));
                            relay
                        }
                        None => return,
                    }
                }
            };
            match client::connect(&relay.address, &relay.token, Duration::from_secs(5)).await {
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
                    // A job that restarts has a new relay: no need to wait.
                    match &mut job {
                        Some(job) => {
                            let _ = tokio::time::timeout(backoff, job.changed()).await;
                        }
                        None => tokio::time::sleep(backoff).await,
                    }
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

mod slice_player;
#[cfg(test)]
mod tests;
mod view_tools;
