//! The window's states as image snapshots (egui_kittest, wgpu on lavapipe,
//! no display) and its interactions, fed by the network thread's events
//! made by hand: a real frame's messages of a test pattern.
//!
//! Snapshots: `viewer/tests/snapshots/*.png`; `UPDATE_SNAPSHOTS=1` writes
//! them anew. Timings are kept out of them (the frame's start time is
//! cleared before each snapshot).

use super::*;
use crate::navigation::{look_along, orbit, Axis, RADIANS_PER_POINT};
use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use glam::DVec3;
use protocol::order::{PixelOrder, Selector, Slots};
use protocol::rendering::Mode;
use protocol::{FrameDone, FrameStart, PixelBatch, PixelFormat, Progress};

const ADDRESS: &str = "127.0.0.1:4790";

/// How long [`Window::settle`] waits for the preview worker and the
/// texture before it fails the test (a pull-push of a 64 x 48 frame takes
/// milliseconds; the margin is for a loaded 2-core machine).
const SETTLE_LIMIT: Duration = Duration::from_secs(10);

struct Window {
    harness: Harness<'static, ViewerApp>,
    events: mpsc::Sender<NetEvent>,
    views: tokio::sync::mpsc::UnboundedReceiver<ViewChange>,
}

use crate::navigation::test_camera as camera;

fn frame_start() -> FrameStart {
    FrameStart {
        epoch: 1,
        view: View {
            camera: camera(),
            width: 64,
            height: 48,
            pixel_format: PixelFormat::Rgba8,
        },
        rendering: Rendering::default(),
        render_ranks: 2,
        selector: Selector::Shuffled,
    }
}

/// Every rank's first `share` of its rays of a test pattern (a colour
/// ramp with a dark disc), as the relay would send them.
fn batches(start: &FrameStart, share: f64) -> Vec<PixelBatch> {
    batches_of(start, share, |x, y| {
        let (dx, dy) = (x as f64 - 32.0, y as f64 - 24.0);
        let disc = if dx * dx + dy * dy < 100.0 { 0.3 } else { 1.0 };
        let shade = |v: f64| (v * disc) as u8;
        [shade(x as f64 * 4.0), shade(y as f64 * 5.0), 160, 255]
    })
}

/// Every rank's first `share` of its rays, pixel (x, y) being `pixel(x, y)`.
fn batches_of(
    start: &FrameStart,
    share: f64,
    pixel: impl Fn(u32, u32) -> [u8; 4],
) -> Vec<PixelBatch> {
    let view = start.view;
    let order = PixelOrder::new(view.width, view.height);
    let slots = Slots::with_order(&order, start.render_ranks, start.selector);
    (0..start.render_ranks)
        .map(|rank| {
            let rays = (slots.rays_of(rank) as f64 * share) as u64;
            let mut rgba = Vec::new();
            for slot in 0..rays {
                let position = order.pixel(slots.position(rank, slot).unwrap());
                rgba.extend_from_slice(&pixel(position % view.width, position / view.width));
            }
            PixelBatch {
                epoch: start.epoch,
                rank,
                first_slot: 0,
                format: PixelFormat::Rgba8,
                rgba,
            }
        })
        .collect()
}

fn progress(start: &FrameStart, batches: &[PixelBatch]) -> Progress {
    let rank_done: Vec<u64> = batches.iter().map(|b| b.count() as u64).collect();
    Progress {
        epoch: start.epoch,
        done: rank_done.iter().sum(),
        total: start.view.pixels(),
        rank_done,
        rays_per_second: 1.25e6,
    }
}

fn window() -> Window {
    let (events, event_rx) = mpsc::channel();
    let (view_tx, views) = tokio::sync::mpsc::unbounded_channel();
    let options = Options {
        address: ADDRESS.into(),
        token: "unused".into(),
        exit_when_done: false,
        screenshot_when_done: None,
    };
    let app = ViewerApp::new(event_rx, view_tx, &options);
    let harness = Harness::builder()
        .with_size([720.0, 560.0])
        .build_ui_state(|ui, app: &mut ViewerApp| app.show(ui), app);
    Window {
        harness,
        events,
        views,
    }
}

impl Window {
    fn send(&self, event: NetEvent) {
        self.events.send(event).unwrap();
    }

    fn connect_and_start(&self) {
        self.connect();
        self.send(NetEvent::Message(Message::FrameStart(frame_start())));
    }

    /// Connected to a relay whose dataset has values 0 to 1.25, mostly 0.
    fn connect(&self) {
        let histogram = (0..protocol::HISTOGRAM_BINS as u64)
            .map(|bin| 20_000 / (1 + bin * bin))
            .collect();
        self.send(NetEvent::Connected {
            render_ranks: 2,
            dataset: Some(protocol::DatasetFacts {
                description: "test pattern".into(),
                basis: "linear".into(),
                storage: "regular".into(),
                level: 6,
                points: 2561,
                value_range: [0.0, 1.25],
                histogram,
            }),
        });
    }

    fn deliver(&self, share: f64) {
        self.deliver_of(&frame_start(), share);
    }

    /// The first `share` of each rank's rays of the frame `start`.
    fn deliver_of(&self, start: &FrameStart, share: f64) {
        let batches = batches(start, share);
        let progress = progress(start, &batches);
        for batch in batches {
            self.send(NetEvent::Message(Message::Pixels(batch)));
        }
        self.send(NetEvent::Message(Message::Progress(progress)));
    }

    fn complete(&self) {
        self.complete_of(&frame_start());
    }

    fn complete_of(&self, start: &FrameStart) {
        self.deliver_of(start, 1.0);
        self.send(NetEvent::Message(Message::FrameDone(FrameDone {
            epoch: start.epoch,
            pixels: start.view.pixels(),
            elapsed_ms: 1234,
        })));
    }

    /// Runs the UI until it settles (events drained, the preview worker
    /// idle), with no wall-clock time shown. Fails the test if it has not
    /// settled within [`SETTLE_LIMIT`]: a snapshot of an unsettled window
    /// would show whatever state it was caught in.
    fn settle(&mut self) {
        self.harness.run_steps(2);
        self.harness.state_mut().frame_started = None;
        let deadline = std::time::Instant::now() + SETTLE_LIMIT;
        loop {
            self.harness.step();
            let app = self.harness.state();
            let working = app.previews.as_ref().is_some_and(|w| w.is_busy());
            if !working && !app.texture_stale {
                break;
            }
            assert!(
                std::time::Instant::now() < deadline,
                "the window did not settle within {SETTLE_LIMIT:?}: waited for the preview \
                 worker to go idle (busy: {working}) and the image texture to be current \
                 (stale: {})",
                app.texture_stale
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        self.harness.run_steps(2);
    }

    /// The newest view change the window sent, if any.
    fn last_change_sent(&mut self) -> Option<ViewChange> {
        let mut last = None;
        while let Ok(change) = self.views.try_recv() {
            last = Some(change);
        }
        last
    }

    /// The transfer function of the newest view change, which must carry a
    /// rendering.
    fn last_transfer_sent(&mut self) -> Vec<protocol::rendering::ControlPoint> {
        let change = self.last_change_sent().expect("a view change");
        change.rendering.expect("a rendering").shading.transfer
    }

    fn last_view_sent(&mut self) -> Option<View> {
        self.last_change_sent().map(|change| change.view)
    }

    /// A click of `button` at `pos`: move there, press, release.
    fn click_at(&mut self, pos: egui::Pos2, button: egui::PointerButton) {
        self.harness.hover_at(pos);
        self.harness.step();
        for pressed in [true, false] {
            self.harness.event(egui::Event::PointerButton {
                pos,
                button,
                pressed,
                modifiers: egui::Modifiers::NONE,
            });
            self.harness.step();
        }
        self.harness.remove_cursor();
    }

    fn image_centre(&self) -> egui::Pos2 {
        // The image fills the central panel below the status and tools.
        egui::pos2(360.0, 360.0)
    }
}

#[test]
fn connecting() {
    let mut window = window();
    window.settle();
    window
        .harness
        .get_by_label_contains(&format!("connecting to {ADDRESS}"));
    window.harness.snapshot("connecting");
}

#[test]
fn refining_with_preview() {
    let mut window = window();
    window.connect_and_start();
    window.deliver(1.0 / 16.0);
    window.settle();
    window.harness.get_by_label_contains("6.2% complete");
    window.harness.snapshot("refining_with_preview");
    // The received-only toggle shows the same frame without the fill.
    window.harness.get_by_label("received only").click();
    window.settle();
    window.harness.snapshot("refining_received_only");
}

#[test]
fn complete() {
    let mut window = window();
    window.connect_and_start();
    window.complete();
    window.settle();
    window.harness.get_by_label_contains("frame time 1234 ms");
    window.harness.get_by_label_contains("100.0% complete");
    window.harness.snapshot("complete");
}

#[test]
fn relay_gone() {
    let mut window = window();
    window.connect_and_start();
    window.deliver(0.5);
    window.send(NetEvent::Status(
        "the relay closed the connection; reconnecting".into(),
    ));
    window.settle();
    window.harness.get_by_label_contains("reconnecting");
    window.harness.snapshot("relay_gone");
}

#[test]
fn a_left_drag_orbits_the_camera_and_sends_one_view_change() {
    let mut window = window();
    window.connect_and_start();
    window.complete();
    window.settle();
    assert_eq!(window.last_view_sent(), None);
    let centre = window.image_centre();
    window.harness.drag_at(centre);
    window.harness.step();
    for step in 1..=10 {
        window
            .harness
            .hover_at(centre + egui::vec2(10.0 * step as f32, 0.0));
        window.harness.step();
    }
    window.harness.drop_at(centre + egui::vec2(100.0, 0.0));
    window.settle();
    let sent = window.last_view_sent().expect("a view change");
    // A horizontal drag turns about the up vector only; egui starts a drag
    // after a few points, so the angle is that of 90 to 100 points.
    let offset = DVec3::from_array(sent.camera.eye) - DVec3::splat(0.5);
    let angle = offset.x.atan2(offset.z).abs();
    let points = angle / RADIANS_PER_POINT;
    assert!((90.0..=100.0 + 1e-9).contains(&points), "{points} points");
    let expected = orbit(&camera(), points, 0.0);
    for (a, b) in sent.camera.eye.iter().zip(expected.eye) {
        assert!(
            (a - b).abs() < 1e-9,
            "{:?} against {:?}",
            sent.camera,
            expected
        );
    }
    assert_eq!(sent.camera.up, camera().up);
    assert_eq!((sent.width, sent.height), (64, 48));
}

#[test]
fn a_preset_and_its_shortcut_send_a_view_change_that_restarts_the_frame() {
    let mut window = window();
    window.connect_and_start();
    window.complete();
    window.settle();
    window.harness.get_by_label("+X").click();
    window.settle();
    let sent = window.last_view_sent().expect("a view change");
    assert_eq!(sent.camera, look_along(&camera(), Axis::PlusX));
    window
        .harness
        .key_press_modifiers(egui::Modifiers::SHIFT, egui::Key::Z);
    window.settle();
    let sent = window.last_view_sent().expect("a view change");
    assert_eq!(sent.camera, look_along(&camera(), Axis::MinusZ));
    // R returns to the first view.
    window.harness.key_press(egui::Key::R);
    window.settle();
    assert_eq!(window.last_view_sent().unwrap().camera, camera());
}

/// A complete frame rendered in volume mode with the window's first
/// transfer function, and the settings panel open on it.
fn volume_window() -> (Window, FrameStart) {
    let mut window = window();
    window.connect();
    let mut start = frame_start();
    start.rendering.shading.mode = Mode::Volume;
    start.rendering.shading.transfer = crate::settings::default_transfer([0.0, 1.25]);
    window.send(NetEvent::Message(Message::FrameStart(start.clone())));
    window.complete_of(&start);
    window.settle();
    window.harness.get_by_label("Settings").click();
    window.settle();
    (window, start)
}

#[test]
fn settings_open() {
    let (mut window, _) = volume_window();
    window.harness.get_by_label_contains("transfer function");
    assert!(window
        .harness
        .query_all_by_label_contains("tolerance")
        .next()
        .is_some());
    window.harness.snapshot("settings_open");
    assert_eq!(
        window.last_change_sent(),
        None,
        "opening the panel sends nothing"
    );
}

/// The status names the frame's tolerances; the settings panel shows the
/// display tolerance and leaves a value beyond its slider alone until the
/// user changes it.
#[test]
fn the_status_shows_the_frames_tolerances_and_the_panel_keeps_them() {
    let mut window = window();
    window.connect_and_start();
    window.complete();
    window.settle();
    window.harness.get_by_label_contains("±0.5 step");
    // Another viewer asks for an exact frame: the status follows it.
    let mut exact = frame_start();
    exact.epoch = 2;
    exact.rendering.display_tolerance = 0.0;
    window.send(NetEvent::Message(Message::FrameStart(exact.clone())));
    window.complete_of(&exact);
    window.settle();
    window.harness.get_by_label_contains("·  exact");
    assert!(window
        .harness
        .query_all_by_label_contains("±0.5 step")
        .next()
        .is_none());
    // A scene's 20 steps, beyond the slider's 8: opening the panel sends
    // nothing and the frame's value stays.
    let mut coarse = frame_start();
    coarse.epoch = 3;
    coarse.rendering.display_tolerance = 20.0;
    window.send(NetEvent::Message(Message::FrameStart(coarse.clone())));
    window.complete_of(&coarse);
    window.settle();
    window.harness.get_by_label_contains("±20 steps");
    window.harness.get_by_label("Settings").click();
    window.settle();
    // The label, and the slider it names.
    let named = window
        .harness
        .query_all_by_label_contains("display tolerance (8-bit steps)")
        .count();
    assert_eq!(named, 2);
    assert_eq!(window.last_change_sent(), None);
    // Another setting changed: the change carries the frame's 20 steps,
    // not the slider's end.
    window.harness.get_by_label("sampled").click();
    window.settle();
    let rendering = window
        .last_change_sent()
        .and_then(|change| change.rendering)
        .expect("a rendering");
    assert_eq!(
        rendering.shading.method,
        protocol::rendering::Method::Sampled
    );
    assert_eq!(rendering.display_tolerance, 20.0);
    assert_eq!(rendering.tolerance, 0.0);
}

#[test]
fn a_settings_change_sends_the_rendering_and_its_frame_restarts() {
    let mut window = window();
    window.connect_and_start();
    window.complete();
    window.settle();
    window.harness.get_by_label("Settings").click();
    window.settle();
    // Iso mode gets a first surface, half-way through the values.
    window.harness.get_by_label("Iso-surfaces").click();
    window.settle();
    let change = window.last_change_sent().expect("a view change");
    assert_eq!(change.view, frame_start().view);
    let rendering = change.rendering.expect("the new rendering");
    assert_eq!(rendering.shading.mode, Mode::Iso);
    assert_eq!(rendering.shading.isosurfaces.len(), 1);
    assert_eq!(rendering.shading.isosurfaces[0].value, 0.625);
    assert!(rendering.validate().is_ok());
    // The relay restarts the frame with it: the window follows, from 0 %.
    let restarted = FrameStart {
        epoch: 2,
        rendering,
        ..frame_start()
    };
    window.send(NetEvent::Message(Message::FrameStart(restarted.clone())));
    window.settle();
    window.harness.get_by_label_contains("0.0% complete");
    window.harness.get_by_label_contains("epoch 2");
    window.deliver_of(&restarted, 0.5);
    window.settle();
    window.harness.get_by_label_contains("50.0% complete");
    // An image size preset is a view change with the rendering kept.
    window.harness.get_by_label("512²").click();
    window.settle();
    let change = window.last_change_sent().expect("a view change");
    assert_eq!((change.view.width, change.view.height), (512, 512));
    assert_eq!(change.rendering, Some(restarted.rendering.clone()));
    // The relay shows it; then another viewer switches to MIP: the panel
    // follows the frame, not this window's older request.
    let resized = FrameStart {
        epoch: 3,
        view: change.view,
        ..restarted.clone()
    };
    window.send(NetEvent::Message(Message::FrameStart(resized.clone())));
    window.settle();
    let mut other = resized.clone();
    other.epoch = 4;
    other.rendering.shading.mode = Mode::Mip;
    window.send(NetEvent::Message(Message::FrameStart(other.clone())));
    window.settle();
    assert_eq!(
        window.harness.state().steered_rendering(),
        Some(other.rendering)
    );
    assert_eq!(window.last_change_sent(), None);
}

#[test]
fn the_transfer_function_editor_moves_adds_and_removes_points() {
    let (mut window, start) = volume_window();
    let points = &start.rendering.shading.transfer;
    let plot = window
        .harness
        .state()
        .settings
        .transfer
        .last_plot
        .expect("the plot");
    // Drag the second point up by a quarter of the plot's height.
    let from = plot.screen_at(points[1].value, points[1].density);
    let to = from - egui::vec2(0.0, plot.rect.height() / 4.0);
    window.harness.drag_at(from);
    window.harness.step();
    for step in 1..=8 {
        window
            .harness
            .hover_at(from + (to - from) * step as f32 / 8.0);
        window.harness.step();
    }
    window.harness.drop_at(to);
    window.settle();
    let moved = window.last_transfer_sent();
    assert_eq!(
        window.harness.state().settings.transfer.last_plot,
        Some(plot)
    );
    assert_eq!(moved.len(), 4);
    let expected = points[1].density + plot.density_max / 4.0;
    assert!(
        (moved[1].density - expected).abs() < 0.02 * plot.density_max,
        "{moved:?}"
    );
    assert!((moved[1].value - points[1].value).abs() < 0.01, "{moved:?}");
    assert_eq!(moved[0], points[0]);
    // The frame on screen is still the old one until the relay restarts it;
    // let it restart with the moved points, then click empty space.
    let restarted = FrameStart {
        epoch: 2,
        rendering: protocol::Rendering {
            shading: protocol::rendering::Shading {
                transfer: moved.clone(),
                ..start.rendering.shading.clone()
            },
            ..start.rendering.clone()
        },
        ..start.clone()
    };
    window.send(NetEvent::Message(Message::FrameStart(restarted)));
    window.settle();
    let plot = window.harness.state().settings.transfer.last_plot.unwrap();
    let empty = plot.screen_at(1.2, plot.density_max * 0.9);
    window.click_at(empty, egui::PointerButton::Primary);
    window.settle();
    let added = window.last_transfer_sent();
    assert_eq!(added.len(), 5, "{added:?}");
    assert!((added[4].value - 1.2).abs() < 0.01 && added[3].value < added[4].value);
    assert!(protocol::rendering::transfer::validate(&added).is_ok());
    // A right-click on a point removes it (here the first one).
    // (The panel's content changed below the plot, so it may have moved.)
    let plot = window.harness.state().settings.transfer.last_plot.unwrap();
    let first = plot.screen_at(added[0].value, added[0].density);
    window.click_at(first, egui::PointerButton::Secondary);
    window.settle();
    let removed = window.last_transfer_sent();
    assert_eq!(removed, added[1..], "{removed:?}");
}

/// A relay's answer to one hello, written by hand: a length-prefixed frame
/// of kind `kind` with a JSON payload.
fn answer_hello(stream: &mut std::net::TcpStream, kind: u8, payload: serde_json::Value) {
    use std::io::{Read, Write};
    let mut magic_and_length = [0u8; 12];
    stream.read_exact(&mut magic_and_length).unwrap();
    let length = u32::from_be_bytes(magic_and_length[8..12].try_into().unwrap());
    let mut hello = vec![0u8; length as usize];
    stream.read_exact(&mut hello).unwrap();
    let mut body = vec![kind];
    body.extend(serde_json::to_vec(&payload).unwrap());
    stream
        .write_all(&(body.len() as u32).to_be_bytes())
        .unwrap();
    stream.write_all(&body).unwrap();
}

/// The window's network thread against a loopback server that first never
/// answers (a stalled network), then refuses the token, then welcomes it:
/// the status names each problem, and the window connects once the relay
/// is back. (The relay here is a stand-in; the real one's refusals are
/// tested in `tests/tests/relay_clients.rs`.)
#[test]
fn the_network_thread_names_each_problem_and_connects_when_the_relay_is_back() {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let address = listener.local_addr().unwrap().to_string();
    std::thread::spawn(move || {
        let (stalled, _) = listener.accept().unwrap();
        let (mut refused, _) = listener.accept().unwrap();
        drop(stalled);
        let refusal = protocol::ErrorMessage {
            code: protocol::ErrorCode::Busy,
            message: "the relay serves its limit of viewers".into(),
        };
        answer_hello(&mut refused, 8, serde_json::to_value(refusal).unwrap());
        let (mut welcomed, _) = listener.accept().unwrap();
        let welcome = protocol::Welcome {
            protocol_version: protocol::PROTOCOL_VERSION,
            relay_version: "test".into(),
            render_ranks: 3,
            dataset: None,
        };
        answer_hello(&mut welcomed, 2, serde_json::to_value(welcome).unwrap());
        std::thread::sleep(Duration::from_secs(5));
    });
    let (events, event_rx) = mpsc::channel();
    let (_views, view_rx) = tokio::sync::mpsc::unbounded_channel();
    let ctx = egui::Context::default();
    std::thread::spawn(move || network_thread(address, "token".into(), ctx, events, view_rx));
    let mut statuses = Vec::new();
    let deadline = std::time::Instant::now() + Duration::from_secs(30);
    loop {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        match event_rx
            .recv_timeout(left)
            .expect("no connection within 30 s")
        {
            NetEvent::Status(status) => statuses.push(status),
            NetEvent::Connected { render_ranks, .. } => {
                assert_eq!(render_ranks, 3);
                break;
            }
            NetEvent::Message(_) => {}
        }
    }
    let said = |needle: &str| statuses.iter().any(|s| s.contains(needle));
    assert!(said("no answer from"), "{statuses:?}");
    assert!(
        said("the relay refused the connection: the relay serves its limit"),
        "{statuses:?}"
    );
    assert!(said("retrying in"), "{statuses:?}");
}

// Colour maps and the legend. The frames are made as a render rank would
// make them: each pixel the frame's colour of a value field (a bright blob
// on a faint ramp), so the image and the legend beside it must agree.

/// A frame of `rendering` whose pixel (x, y) shows the value
/// `1.6 exp(-r²/200) + 0.2 x/64` (`r` from the image's centre) in X-ray or
/// MIP through the rendering's colour map.
fn colour_frame(window: &Window, rendering: Rendering) -> FrameStart {
    let start = FrameStart {
        epoch: 1,
        rendering,
        ..frame_start()
    };
    colour_frame_of(window, &start);
    start
}

/// The frame `start` (X-ray or MIP), started and delivered as
/// [`colour_frame`] makes it.
fn colour_frame_of(window: &Window, start: &FrameStart) {
    let shading = start.rendering.shading.clone();
    window.send(NetEvent::Message(Message::FrameStart(start.clone())));
    let batches = batches_of(start, 1.0, |x, y| {
        let (dx, dy) = (x as f64 - 32.0, y as f64 - 24.0);
        let value = 1.6 * (-(dx * dx + dy * dy) / 200.0).exp() + 0.2 * x as f64 / 64.0;
        let [r, g, b] = shading.display_color(value);
        [r, g, b, 1.0].map(|c| (c * 255.0).round() as u8)
    });
    let progress = progress(start, &batches);
    for batch in batches {
        window.send(NetEvent::Message(Message::Pixels(batch)));
    }
    window.send(NetEvent::Message(Message::Progress(progress)));
    window.send(NetEvent::Message(Message::FrameDone(FrameDone {
        epoch: start.epoch,
        pixels: start.view.pixels(),
        elapsed_ms: 1234,
    })));
}

fn rendering_of(mode: Mode, colormap: protocol::rendering::Colormap) -> Rendering {
    let mut rendering = Rendering::default();
    rendering.shading.mode = mode;
    rendering.shading.colormap = colormap;
    rendering.shading.exposure = 2.0;
    rendering
}

/// What the legend drew in the last UI frame.
fn legend_drawn(window: &Window) -> Option<crate::legend::Scale> {
    window.harness.state().legend.last_drawn.clone()
}

/// The window showing an X-ray through `colormap`, its legend snapshotted.
fn xray_legend_snapshot(colormap: protocol::rendering::Colormap) {
    let mut window = window();
    window.connect();
    let start = colour_frame(&window, rendering_of(Mode::Xray, colormap));
    window.settle();
    let drawn = legend_drawn(&window).expect("the legend is on by default");
    assert_eq!(
        drawn,
        crate::legend::scale(&start.rendering.shading, [0.0, 1.25])
    );
    assert_eq!(drawn.title, "line integral");
    window
        .harness
        .snapshot(format!("legend_xray_{}", colormap.name()));
}

#[test]
fn xray_in_grey_with_its_legend() {
    xray_legend_snapshot(protocol::rendering::Colormap::Grey);
}

#[test]
fn xray_in_viridis_with_its_legend() {
    xray_legend_snapshot(protocol::rendering::Colormap::Viridis);
}

#[test]
fn xray_in_inferno_with_its_legend() {
    xray_legend_snapshot(protocol::rendering::Colormap::Inferno);
}

#[test]
fn xray_in_cool_to_warm_with_its_legend() {
    xray_legend_snapshot(protocol::rendering::Colormap::CoolToWarm);
}

#[test]
fn mip_with_its_legend() {
    let mut window = window();
    window.connect();
    colour_frame(
        &window,
        rendering_of(Mode::Mip, protocol::rendering::Colormap::Inferno),
    );
    window.settle();
    assert_eq!(legend_drawn(&window).unwrap().title, "maximum");
    window.harness.snapshot("legend_mip_inferno");
}

/// Volume rendering from the viridis preset, with the settings panel open:
/// the legend shows the transfer function's colours and opacity; one point
/// lies beyond the data's range (values 0 to 1.25) and is drawn at the
/// plot's right edge, marked.
#[test]
fn volume_with_its_legend_and_a_point_beyond_the_range() {
    use protocol::rendering::transfer::Preset;
    use protocol::rendering::Colormap;
    let mut window = window();
    window.connect();
    let mut start = frame_start();
    start.rendering.shading.mode = Mode::Volume;
    let mut transfer = Preset::Ramp(Colormap::Viridis).build([0.0, 1.25], 20.0);
    transfer.last_mut().unwrap().value = 2.0;
    start.rendering.shading.transfer = transfer;
    window.send(NetEvent::Message(Message::FrameStart(start.clone())));
    window.complete_of(&start);
    window.settle();
    window.harness.get_by_label("Settings").click();
    window.settle();
    let drawn = legend_drawn(&window).unwrap();
    assert!(drawn.translucent && drawn.title.starts_with("value"));
    let plot = window.harness.state().settings.transfer.last_plot.unwrap();
    assert_eq!(plot.beyond(2.0), Some(crate::transfer_editor::Beyond::High));
    window.harness.snapshot("legend_volume_settings_open");
}

#[test]
fn iso_surfaces_with_their_legend() {
    use protocol::rendering::IsoSurface;
    let mut window = window();
    window.connect();
    let mut start = frame_start();
    start.rendering.shading.mode = Mode::Iso;
    start.rendering.shading.isosurfaces = vec![
        IsoSurface {
            value: 0.3,
            color: [0.3, 0.5, 1.0],
            opacity: 0.3,
        },
        IsoSurface {
            value: 0.9,
            color: [1.0, 0.7, 0.3],
            opacity: 1.0,
        },
    ];
    window.send(NetEvent::Message(Message::FrameStart(start.clone())));
    window.complete_of(&start);
    window.settle();
    let ticks: Vec<f64> = legend_drawn(&window)
        .unwrap()
        .ticks
        .iter()
        .map(|t| t.value)
        .collect();
    assert_eq!(ticks, [0.3, 0.9]);
    window.harness.snapshot("legend_iso");
}

/// A colour map picked in the panel is sent at once, but the legend keeps
/// describing the frame on screen until the relay's frame of the new map
/// starts; the toolbar toggle hides it.
#[test]
fn the_legend_follows_the_frame_shown_not_the_setting_just_picked() {
    use protocol::rendering::Colormap;
    let mut window = window();
    window.connect();
    let start = colour_frame(&window, rendering_of(Mode::Xray, Colormap::Grey));
    window.settle();
    window.harness.get_by_label("Settings").click();
    window.settle();
    window.harness.get_by_label("colour map").click();
    window.settle();
    window.harness.get_by_label("viridis").click();
    window.settle();
    let sent = window.last_change_sent().expect("a view change");
    let asked = sent.rendering.expect("with the rendering").shading;
    assert_eq!(asked.colormap, Colormap::Viridis);
    let grey_legend = crate::legend::scale(&start.rendering.shading, [0.0, 1.25]);
    assert_eq!(legend_drawn(&window), Some(grey_legend.clone()));
    // The relay restarts the frame with the new map. In the UI frame that
    // takes the start the old picture is still on screen (the new one's
    // first preview is only asked for then): so is the old legend.
    let restarted = FrameStart {
        epoch: 2,
        rendering: Rendering {
            shading: asked.clone(),
            ..start.rendering.clone()
        },
        ..start.clone()
    };
    colour_frame_of(&window, &restarted);
    window.harness.step();
    assert_eq!(legend_drawn(&window), Some(grey_legend));
    // Once its picture is up, the legend is the new frame's.
    window.settle();
    let viridis_legend = crate::legend::scale(&asked, [0.0, 1.25]);
    assert_eq!(legend_drawn(&window), Some(viridis_legend));
    window.harness.snapshot("settings_xray_viridis");
    window.harness.get_by_label("legend").click();
    window.settle();
    assert_eq!(legend_drawn(&window), None);
}

/// A preset replaces the transfer function with one over the data's
/// values; "Fit to data" moves a function spanning other values onto them.
#[test]
fn a_preset_and_fit_to_data_send_transfer_functions_over_the_data() {
    let mut window = window();
    window.connect();
    let mut start = frame_start();
    start.rendering.shading.mode = Mode::Volume;
    start.rendering.shading.transfer = crate::settings::default_transfer([-4.0, 9.0]);
    window.send(NetEvent::Message(Message::FrameStart(start.clone())));
    window.complete_of(&start);
    window.settle();
    window.harness.get_by_label("Settings").click();
    window.settle();
    window.harness.get_by_label("Fit to data").click();
    window.settle();
    let fitted = window.last_transfer_sent();
    let ends = (fitted[0].value, fitted.last().unwrap().value);
    assert_eq!(ends, (0.0, 1.25), "{fitted:?}");
    window.harness.get_by_label("preset").click();
    window.settle();
    window.harness.get_by_label("upper values").click();
    window.settle();
    let upper = window.last_transfer_sent();
    let peak = start
        .rendering
        .shading
        .transfer
        .iter()
        .map(|p| p.density)
        .fold(0.0, f64::max);
    let expected = protocol::rendering::transfer::Preset::Upper.build([0.0, 1.25], peak);
    assert_eq!(upper, expected);
}
