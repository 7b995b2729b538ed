//! The desktop window. A network thread owns the connection and hands
//! messages to the UI over a channel, waking it with `request_repaint`; the
//! UI never blocks and repaints only when something arrived or the user
//! moved, so it costs no CPU when idle.

use crate::client::{self, Reception, Update};
use eframe::egui;
use protocol::{Message, View};
use std::sync::mpsc;
use std::time::Duration;

pub struct Options {
    pub address: String,
    pub token: String,
    /// Close the window once a frame is complete (for scripted runs).
    pub exit_when_done: bool,
}

enum NetEvent {
    Status(String),
    Connected { render_ranks: u32 },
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

struct ViewerApp {
    events: mpsc::Receiver<NetEvent>,
    views: tokio::sync::mpsc::UnboundedSender<View>,
    reception: Reception,
    status: String,
    render_ranks: u32,
    texture: Option<egui::TextureHandle>,
    texture_stale: bool,
    /// The view the user is steering to; sent once per UI frame at most.
    wanted: Option<View>,
    wanted_sent: bool,
    exit_when_done: bool,
    /// When the current frame's start arrived (for elapsed and remaining).
    frame_started: Option<std::time::Instant>,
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
            frame_started: None,
        }
    }

    fn drain_events(&mut self, ctx: &egui::Context) {
        while let Ok(event) = self.events.try_recv() {
            match event {
                NetEvent::Status(status) => self.status = status,
                NetEvent::Connected { render_ranks } => {
                    self.render_ranks = render_ranks;
                    self.status = "connected".into();
                }
                NetEvent::Message(message) => match self.reception.apply(message) {
                    Ok(Update::NewFrame) => {
                        self.texture_stale = true;
                        self.status = "rendering".into();
                        self.frame_started = Some(std::time::Instant::now());
                    }
                    Ok(Update::Pixels) => self.texture_stale = true,
                    Ok(Update::Done(done)) => {
                        self.texture_stale = true;
                        self.status = format!("frame complete in {} ms", done.elapsed_ms);
                        if self.exit_when_done {
                            println!(
                                "frame complete: {} pixels in {} ms (epoch {})",
                                done.pixels, done.elapsed_ms, done.epoch
                            );
                            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                        }
                    }
                    Ok(Update::Nothing | Update::Progress) => {}
                    Err(error) => self.status = format!("error: {error:#}"),
                },
            }
        }
    }

    fn refresh_texture(&mut self, ctx: &egui::Context) {
        let Some(frame) = &self.reception.frame else {
            return;
        };
        if !self.texture_stale {
            return;
        }
        self.texture_stale = false;
        let view = frame.start.view;
        let size = [view.width as usize, view.height as usize];
        let image = egui::ColorImage::from_rgba_unmultiplied(
            size,
            &frame.preview_rgba(protocol::preview::Fill::PullPush),
        );
        match &mut self.texture {
            Some(texture) if texture.size() == size => {
                texture.set(image, egui::TextureOptions::NEAREST)
            }
            _ => {
                self.texture = Some(ctx.load_texture("frame", image, egui::TextureOptions::NEAREST))
            }
        }
    }
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let ctx = ui.ctx().clone();
        self.drain_events(&ctx);
        self.refresh_texture(&ctx);
        egui::Panel::top("status").show(ui, |ui| {
            ui.horizontal(|ui| {
                ui.label(format!("relay: {}", self.status));
                if self.render_ranks > 0 {
                    ui.label(format!("{} render ranks", self.render_ranks));
                }
            });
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
        egui::CentralPanel::default().show(ui, |ui| {
            let Some(texture) = &self.texture else {
                ui.centered_and_justified(|ui| ui.label("waiting for the first frame"));
                return;
            };
            let image = egui::Image::new(texture)
                .fit_to_exact_size(ui.available_size())
                .maintain_aspect_ratio(true);
            let response = ui.add(image.sense(egui::Sense::drag()));
            if response.drag_started() {
                // Steer from what is on screen, which another viewer may
                // have changed since our last drag.
                self.wanted = None;
            }
            if response.dragged_by(egui::PointerButton::Primary) {
                let delta = response.drag_delta();
                if delta != egui::Vec2::ZERO {
                    if let Some(frame) = &self.reception.frame {
                        let mut view = self.wanted.unwrap_or(frame.start.view);
                        view.camera =
                            crate::orbit::orbit(&view.camera, delta.x as f64, delta.y as f64);
                        self.wanted = Some(view);
                        self.wanted_sent = false;
                    }
                }
            }
        });
        if !self.wanted_sent {
            if let Some(view) = self.wanted {
                let _ = self.views.send(view);
            }
            self.wanted_sent = true;
        }
    }
}

/// Connects, forwards messages to the UI, sends view changes; reconnects
/// with backoff when the relay is gone.
fn network_thread(
    address: String,
    token: String,
    ctx: egui::Context,
    events: mpsc::Sender<NetEvent>,
    mut views: tokio::sync::mpsc::UnboundedReceiver<View>,
) {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("tokio runtime");
    runtime.block_on(async move {
        let send = |event: NetEvent| {
            // Pixels and progress repaint at most ~30 times a second: on a
            // shared machine the window must not eat the render ranks' CPU.
            let soon = matches!(event, NetEvent::Message(Message::Pixels(_) | Message::Progress(_)));
            let open = events.send(event).is_ok();
            match soon {
                true => ctx.request_repaint_after(Duration::from_millis(33)),
                false => ctx.request_repaint(),
            }
            open
        };
        let mut backoff = Duration::from_millis(250);
        loop {
            match client::connect(&address, &token, Duration::from_secs(5)).await {
                Err(error) => {
                    if !send(NetEvent::Status(format!("{error:#}; retrying in {backoff:?}"))) {
                        return;
                    }
                    tokio::time::sleep(backoff).await;
                    backoff = (backoff * 2).min(Duration::from_secs(5));
                    continue;
                }
                Ok(mut connection) => {
                    backoff = Duration::from_millis(250);
                    if !send(NetEvent::Connected { render_ranks: connection.welcome.render_ranks }) {
                        return;
                    }
                    let lost = loop {
                        tokio::select! {
                            message = connection.reader.read_message() => match message {
                                Ok(Some(message)) => if !send(NetEvent::Message(message)) { return },
                                Ok(None) => break "the relay closed the connection".to_string(),
                                Err(error) => break format!("connection lost: {error}"),
                            },
                            view = views.recv() => match view {
                                Some(view) => if let Err(error) = connection.send_view(view).await {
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
