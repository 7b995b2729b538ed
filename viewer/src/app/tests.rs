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

mod job_state;

const ADDRESS: &str = "127.0.0.1:4790";

/// How long [`Window::settle`] waits for the preview worker and the
/// texture before it fails the test (a pull-push of a 64 x 48 frame takes
/// milliseconds; the margin is for a loaded 2-core machine).
const SETTLE_LIMIT: Duration = Duration::from_secs(10);

struct Window {
    harness: Harness<'static, ViewerApp>,
    events: mpsc::Sender<NetEvent>,
    views: tokio::sync::mpsc::UnboundedReceiver<ViewChange>,
    /// What the window's "Start the job again" asks.
    restarter: crate::local_job::JobRestarter,
    /// What the window asked for at its first frame (see [`Window::send`]).
    first_request: Option<ViewChange>,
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
    window_of_size([720.0, 560.0])
}

/// A window of `size` points, not yet connected.
fn window_of_size(size: [f32; 2]) -> Window {
    window_at(size, 1.0)
}

/// A window of `size` points at `pixels_per_point`, not yet connected.
fn window_at(size: [f32; 2], pixels_per_point: f32) -> Window {
    window_with(size, pixels_per_point, |_| {})
}

/// [`window_at`], its options changed by `edit` first.
fn window_with(size: [f32; 2], pixels_per_point: f32, edit: impl FnOnce(&mut Options)) -> Window {
    let (events, event_rx) = mpsc::channel();
    let (view_tx, views) = tokio::sync::mpsc::unbounded_channel();
    let restarter = crate::local_job::JobRestarter::default();
    let options = Options {
        address: ADDRESS.into(),
        token: "unused".into(),
        exit_when_done: false,
        play: false,
        screenshot_when_done: None,
        screenshot_every_frame: None,
        box_and_axes: true,
        follow_the_window: true,
        mode: None,
        job: None,
        restart_job: Some(restarter.clone()),
        max_pixels: crate::viewport::MAX_PIXELS,
        force: false,
        opened: Vec::new(),
    };
    let mut options = options;
    edit(&mut options);
    let app = ViewerApp::new(event_rx, view_tx, &options);
    let harness = Harness::builder()
        .with_size(size)
        .with_pixels_per_point(pixels_per_point)
        .build_ui_state(|ui, app: &mut ViewerApp| app.show(ui), app);
    Window {
        harness,
        events,
        views,
        restarter,
        first_request: None,
    }
}

impl Window {
    /// Hands the window `event`; after the first frame start it takes the
    /// window's own first request (see [`Window::first_request`]).
    fn send(&mut self, event: NetEvent) {
        let first_start = matches!(event, NetEvent::Message(Message::FrameStart(_)))
            && self.harness.state().home.is_none();
        self.events.send(event).unwrap();
        if first_start {
            self.first_request = self.take_first_request();
        }
    }

    /// The relay's frame of the window's first request (epoch 2), which
    /// the window then steers from.
    fn answer_first_request(&mut self) -> FrameStart {
        let answer = FrameStart {
            epoch: 2,
            view: self.first_request.as_ref().expect("a first frame").view,
            ..frame_start()
        };
        self.send(NetEvent::Message(Message::FrameStart(answer.clone())));
        self.settle();
        assert!(self.harness.state().wanted.is_none(), "shown: steered from");
        answer
    }

    /// The window's answer to its first frame: the same camera and
    /// rendering at the image area's size, the pixels as values.
    fn take_first_request(&mut self) -> Option<ViewChange> {
        self.harness.run_steps(2);
        let app = self.harness.state();
        let shown = app.reception.frame.as_ref().unwrap().start.view;
        let Some(change) = self.last_change_sent() else {
            // Nothing to ask: its own format, and a size kept.
            let app = self.harness.state();
            assert!(shown.pixel_format == PixelFormat::Value && !app.follow.on);
            return None;
        };
        assert_eq!(change.view.pixel_format, PixelFormat::Value);
        assert_eq!(change.view.camera, shown.camera);
        assert_eq!(change.rendering, None, "no rendering of its own");
        if !self.harness.state().follow.on {
            assert_eq!(
                (change.view.width, change.view.height),
                (shown.width, shown.height)
            );
            return Some(change);
        }
        let area = self.harness.state().image_area.expect("laid out");
        let fitted = crate::viewport::image_size(
            area.size().into(),
            self.harness.ctx.pixels_per_point(),
            crate::viewport::MAX_PIXELS,
        );
        assert_eq!(
            (change.view.width, change.view.height),
            (fitted.width, fitted.height),
            "the image area's size"
        );
        Some(change)
    }

    fn connect_and_start(&mut self) {
        self.connect();
        self.send(NetEvent::Message(Message::FrameStart(frame_start())));
    }

    /// Connected to a relay whose dataset has values 0 to 1.25, mostly 0.
    fn connect(&mut self) {
        self.connect_of(3);
    }

    /// [`Window::connect`] to data of `dimensions` axes.
    fn connect_of(&mut self, dimensions: u32) {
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
                dimensions,
                fitted: Some(protocol::Fitted {
                    xray_exposure: 2.5,
                    mip_exposure: 0.75,
                    ..Default::default()
                }),
                ..Default::default()
            }),
        });
    }

    fn deliver(&mut self, share: f64) {
        self.deliver_of(&frame_start(), share);
    }

    /// The first `share` of each rank's rays of the frame `start`.
    fn deliver_of(&mut self, start: &FrameStart, share: f64) {
        let batches = batches(start, share);
        let progress = progress(start, &batches);
        for batch in batches {
            self.send(NetEvent::Message(Message::Pixels(batch)));
        }
        self.send(NetEvent::Message(Message::Progress(progress)));
    }

    /// `batches`, all of the frame `start`, then its end.
    fn deliver_whole(&mut self, start: &FrameStart, batches: Vec<PixelBatch>) {
        for batch in batches {
            self.send(NetEvent::Message(Message::Pixels(batch)));
        }
        self.send(NetEvent::Message(Message::FrameDone(FrameDone {
            epoch: start.epoch,
            pixels: start.view.pixels(),
            elapsed_ms: 1234,
        })));
    }

    fn complete(&mut self) {
        self.complete_of(&frame_start());
    }

    fn complete_of(&mut self, start: &FrameStart) {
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

/// Three notches of a mouse wheel, as winit reports them (a line each)
/// and egui smooths them over frames, dolly 12 % each: the eye keeps
/// 0.88^3 of its distance, it does not dive into the box.
#[test]
fn three_wheel_notches_zoom_in_three_moderate_steps() {
    let mut window = window();
    window.connect_and_start();
    window.complete();
    window.settle();
    let centre = window.image_centre();
    window.harness.hover_at(centre);
    window.harness.step();
    for _notch in 0..3 {
        window.harness.event(egui::Event::MouseWheel {
            unit: egui::MouseWheelUnit::Line,
            delta: egui::vec2(0.0, 1.0),
            phase: egui::TouchPhase::Move,
            source: egui::MouseWheelSource::Unknown,
            modifiers: egui::Modifiers::NONE,
        });
        window.harness.step();
    }
    // Until egui's smoothing has handed out all of the scroll.
    window.harness.run_steps(300);
    let sent = window.last_view_sent().expect("a view change");
    let distance =
        |c: &protocol::Camera| (DVec3::from_array(c.eye) - DVec3::from_array(c.target)).length();
    let kept = distance(&sent.camera) / distance(&camera());
    assert!(
        (kept - 0.88f64.powi(3)).abs() < 1e-3,
        "three notches kept {kept} of the distance"
    );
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

/// Issue 33: MIP after X-ray kept X-ray's exposure (nearly black). A mode
/// switch takes the data's fitted exposure for the new mode, and switching
/// back restores what the user left the old one with.
#[test]
fn a_mode_switch_takes_that_modes_exposure_unless_the_user_left_one() {
    let mut window = window();
    window.connect_and_start();
    window.complete();
    window.settle();
    window.harness.get_by_label("Settings").click();
    window.settle();
    let exposure_after = |window: &mut Window, mode: &str| {
        window.harness.get_by_label(mode).click();
        window.settle();
        let change = window.last_change_sent().expect("a change");
        change.rendering.expect("a rendering").shading.exposure
    };
    // The scene's X-ray exposure (6) is left; MIP gets the data's.
    assert_eq!(exposure_after(&mut window, "MIP"), 0.75);
    assert_eq!(exposure_after(&mut window, "X-ray"), 6.0);
    assert_eq!(exposure_after(&mut window, "MIP"), 0.75);
    // Through another mode and back: each grey mode keeps its own.
    window.harness.get_by_label("Volume").click();
    window.settle();
    assert_eq!(exposure_after(&mut window, "X-ray"), 6.0);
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
    // The view the window steers to: its first request's, not yet shown.
    assert_eq!(change.view, window.first_request.as_ref().unwrap().view);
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
            NetEvent::Message(_) | NetEvent::JobDown(_) | NetEvent::Relay(_) => {}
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

// ---- The layout: the image fills its area and follows the window, the
// settings panel fits, the help overlay (issue 19). ----

use egui_kittest::kittest::{by, NodeT};

/// A frame of `width` x `height` with the test pattern's start.
fn sized_start(width: u32, height: u32) -> FrameStart {
    let mut start = frame_start();
    (start.view.width, start.view.height) = (width, height);
    start
}

/// A window of `size` showing the complete frame `start`.
fn window_showing(size: [f32; 2], start: &FrameStart) -> Window {
    showing(window_of_size(size), start)
}

/// `window` once it shows the complete frame `start`.
fn showing(mut window: Window, start: &FrameStart) -> Window {
    window.connect();
    window.send(NetEvent::Message(Message::FrameStart(start.clone())));
    window.complete_of(start);
    window.settle();
    window
}

/// Largest distance, in points, between where the image is and where it
/// should be: corners are snapped to whole pixels (half a pixel each way)
/// and the aspect is kept, so one point covers both.
const PLACEMENT_TOLERANCE: f32 = 1.0;

/// The image is centred in its area and touches two opposite sides.
fn assert_fills(app: &ViewerApp, frame: [u32; 2]) {
    let (image, area) = (app.image_rect.unwrap(), app.image_area.unwrap());
    let centre_offset = (image.center() - area.center()).length();
    assert!(
        centre_offset <= PLACEMENT_TOLERANCE,
        "{image:?} in {area:?}"
    );
    let aspect = |w: f32, h: f32| w / h;
    let wanted = aspect(frame[0] as f32, frame[1] as f32);
    let scale = (area.width() / frame[0] as f32).min(area.height() / frame[1] as f32);
    for (got, want) in [
        (image.width(), frame[0] as f32 * scale),
        (image.height(), frame[1] as f32 * scale),
    ] {
        assert!(
            (got - want).abs() <= PLACEMENT_TOLERANCE,
            "{image:?} in {area:?}"
        );
    }
    assert!(
        (aspect(image.width(), image.height()) - wanted).abs() < 0.01,
        "aspect {image:?}"
    );
}

#[test]
fn the_image_fills_the_window_centred_at_two_sizes() {
    // One test, several harnesses: their snapshot results are kept together.
    let mut snapshots = egui_kittest::SnapshotResults::new();
    for (size, name) in [
        ([800.0, 600.0], "image_fills_800x600"),
        ([1280.0, 800.0], "image_fills_1280x800"),
    ] {
        let mut window = window_showing(size, &sized_start(256, 256));
        assert_fills(window.harness.state(), [256, 256]);
        window.harness.snapshot(name);
        assert_eq!(
            window.last_change_sent(),
            None,
            "{name}: no resize, no change"
        );
        snapshots.extend_harness(&mut window.harness);
    }
    // A wide frame fills the width instead.
    let window = window_showing([800.0, 600.0], &sized_start(400, 100));
    assert_fills(window.harness.state(), [400, 100]);
}

/// The window resized: nothing is sent while the size may still change
/// (each UI frame of the harness is 0.25 s), then one view change with
/// the image area's size in physical pixels.
#[test]
fn a_resized_window_restarts_the_frame_at_its_size_once_the_size_settles() {
    let mut window = window_showing([800.0, 600.0], &sized_start(256, 256));
    window.harness.set_size(egui::vec2(1280.0, 800.0));
    window.harness.step();
    assert_eq!(
        window.last_change_sent(),
        None,
        "sent before the resize settled"
    );
    window.harness.step();
    assert_eq!(
        window.last_change_sent(),
        None,
        "sent 0.25 s after the resize"
    );
    window.harness.run_steps(2);
    let sent = window.last_view_sent().expect("a view change after 0.5 s");
    let area = window.harness.state().image_area.unwrap();
    assert_eq!(
        (sent.width, sent.height),
        (area.width().round() as u32, area.height().round() as u32)
    );
    assert_eq!(sent.camera, camera(), "a resize keeps the camera");
    window.harness.run_steps(4);
    assert_eq!(window.last_change_sent(), None, "one change per resize");
}

/// Choosing a size in the settings turns following off: a later resize
/// sends nothing; switching it on again asks for the area's size at once.
#[test]
fn an_explicit_size_stops_following_the_window() {
    let mut window = window_showing([800.0, 600.0], &sized_start(256, 256));
    window.harness.get_by_label("Settings").click();
    window.settle();
    window.harness.get_by_label("512²").click();
    window.settle();
    let sent = window.last_view_sent().expect("the chosen size");
    assert_eq!((sent.width, sent.height), (512, 512));
    assert!(!window.harness.state().follow.on);
    window.harness.set_size(egui::vec2(1000.0, 700.0));
    window.harness.run_steps(6);
    assert_eq!(window.last_change_sent(), None, "following is off");
    window
        .harness
        .get_by_label("image size follows the window")
        .click();
    window.harness.run_steps(2);
    let sent = window.last_view_sent().expect("the area's size");
    let area = window.harness.state().image_area.unwrap();
    assert_eq!(
        (sent.width, sent.height),
        (area.width().round() as u32, area.height().round() as u32)
    );
}

/// A window on a 2x display asks for twice its points.
#[test]
fn the_followed_size_is_in_physical_pixels() {
    let mut window = showing(window_at([800.0, 600.0], 2.0), &sized_start(256, 256));
    window.harness.set_size(egui::vec2(640.0, 400.0));
    window.harness.run_steps(4);
    let sent = window.last_view_sent().expect("a view change");
    let area = window.harness.state().image_area.unwrap();
    assert_eq!(
        (sent.width, sent.height),
        (
            (area.width() * 2.0).round() as u32,
            (area.height() * 2.0).round() as u32
        )
    );
}

/// Every accessible widget in the settings panel's column (the panel and
/// below it, where its content scrolls to) lies, left to right, inside the
/// panel. Widgets are the accesskit nodes egui makes (labels, buttons,
/// sliders, ...); a node that contains the whole panel is the window or a
/// container, not a widget.
fn assert_settings_fit(window: &Window, tab: &str) {
    let panel = window.harness.state().settings_rect.expect("the panel");
    let column = egui::Rect::from_min_max(panel.min, egui::pos2(panel.max.x, f32::INFINITY));
    let mut checked = 0;
    let mut lowest = panel.top();
    for node in window.harness.query_all(by()) {
        let Some(bounds) = node.accesskit_node().bounding_box() else {
            continue;
        };
        let rect = node.rect();
        let overlap = rect.intersect(column);
        let overlaps = overlap.width() > 0.5 && overlap.height() > 0.5;
        let contains_panel = rect.expand(0.5).contains_rect(panel);
        // The panel's own edge, which resizes it, straddles its border.
        let edge = node.accesskit_node().label().as_deref() == Some("Resize panel");
        if !overlaps || contains_panel || edge || bounds.width() == 0.0 {
            continue;
        }
        checked += 1;
        lowest = lowest.max(rect.bottom());
        // Half a point for rounding to pixels.
        assert!(
            rect.left() >= panel.left() - 0.5 && rect.right() <= panel.right() + 0.5,
            "{tab}: {:?} at {rect:?} sticks out of the settings panel at {panel:?}",
            node.accesskit_node()
                .label()
                .or(node.accesskit_node().value())
        );
    }
    assert!(
        checked > 10,
        "{tab}: only {checked} widgets found in the panel"
    );
    // The last row is checked too, also where it is scrolled out of a
    // 480-point window (volume, iso).
    let last_row = window
        .harness
        .get_by_label("image size follows the window")
        .rect();
    assert!(
        last_row.bottom() <= lowest,
        "{tab}: the panel's last row at {last_row:?} was not checked (lowest {lowest})"
    );
}

/// The settings panel at its narrowest (the smallest window, the panel
/// at its minimum width) on every mode tab: nothing is cut off.
#[test]
fn every_settings_widget_fits_the_narrowest_panel_on_every_tab() {
    use protocol::rendering::IsoSurface;
    let surface = |value| IsoSurface {
        value,
        color: [0.9, 0.5, 0.2],
        opacity: 0.5,
    };
    let mut snapshots = egui_kittest::SnapshotResults::new();
    for mode in Mode::ALL {
        let mut start = sized_start(256, 256);
        let shading = &mut start.rendering.shading;
        shading.mode = mode;
        shading.transfer = crate::settings::default_transfer([0.0, 1.25]);
        // Two surfaces: both "Remove" buttons are live.
        shading.isosurfaces = vec![surface(0.4), surface(0.9)];
        let mut window = window_showing(MIN_WINDOW, &start);
        window.harness.get_by_label("Settings").click();
        window.settle();
        let panel = window.harness.state().settings_rect.unwrap();
        assert!(
            (panel.width() - SETTINGS_MIN_WIDTH).abs() <= 1.0,
            "{mode:?}: the panel opens at {} points",
            panel.width()
        );
        assert_settings_fit(&window, &format!("{mode:?}"));
        window
            .harness
            .snapshot(format!("settings_narrowest_{mode:?}").to_lowercase());
        snapshots.extend_harness(&mut window.harness);
    }
}

#[test]
fn f1_question_mark_and_h_toggle_the_help_and_esc_closes_it() {
    let mut window = window_showing([800.0, 600.0], &sized_start(256, 256));
    let shown = |window: &Window| {
        window
            .harness
            .query_by_label_contains("orbit about the focal point")
            .is_some()
    };
    assert!(!shown(&window));
    window.harness.key_press(egui::Key::F1);
    window.settle();
    assert!(shown(&window), "F1 opens the help");
    window.harness.snapshot("help_overlay");
    window.harness.key_press(egui::Key::Escape);
    window.settle();
    assert!(!shown(&window), "Esc closes it");
    for key in [egui::Key::Questionmark, egui::Key::H] {
        window.harness.key_press(key);
        window.settle();
        assert!(shown(&window), "{key:?} opens it");
        window.harness.key_press(key);
        window.settle();
        assert!(!shown(&window), "{key:?} closes it");
    }
    assert_eq!(window.last_change_sent(), None, "help keys steer nothing");
}

#[test]
fn the_dataset_line_says_the_basis_once() {
    let facts = |description: &str| protocol::DatasetFacts {
        description: description.into(),
        basis: "linear".into(),
        storage: "regular".into(),
        level: 6,
        points: 2561,
        value_range: [0.0, 1.25],
        histogram: vec![],
        ..Default::default()
    };
    assert_eq!(
        dataset_line(
            &facts("blobs on a regular level-6 sparse grid (linear basis)"),
            &[]
        ),
        "blobs on a regular level-6 sparse grid (linear basis) (2561 points, values 0 to 1.2500)"
    );
    assert_eq!(
        dataset_line(&facts("grid file /data/x.sgrid"), &[]),
        "grid file /data/x.sgrid (linear basis, regular, level 6, 2561 points, values 0 to 1.2500)"
    );
    // A volume rendered as its voxels has no basis, level or points.
    let voxels = protocol::DatasetFacts {
        storage: "voxels".into(),
        basis: "trilinear".into(),
        level: 0,
        points: 8_675_289,
        value_range: [0.0, 255.0],
        ..facts("volume /data/t1.nrrd (voxels)")
    };
    assert_eq!(
        dataset_line(&voxels, &[]),
        "volume /data/t1.nrrd (voxels): 8675289 voxels, values 0 to 255.0000"
    );
}

/// Under `viewer --open scans/cells.csv` the line and the window's title
/// name the data opened, not the grid file the job made of them; data of
/// five axes say "5-D", and that the level, points and values are of the
/// 3D volume (the relay sends no point count of the 5-D grid).
#[test]
fn the_title_and_dataset_line_name_the_data_opened_and_their_axes() {
    let opened = [std::path::PathBuf::from("scans/cells.csv")];
    let facts = protocol::DatasetFacts {
        description: "grid file /home/u/.cache/sparsecast/5f3a9e.sgrid".into(),
        basis: "linear".into(),
        storage: "regular".into(),
        level: 6,
        points: 2561,
        value_range: [0.0, 1.25],
        dimensions: 5,
        source: Some(protocol::scene_file::DataSource {
            dataset: Some("/home/u/.cache/sparsecast/5f3a9e.sgrid".into()),
            ..Default::default()
        }),
        ..Default::default()
    };
    assert_eq!(
        dataset_line(&facts, &opened),
        "scans/cells.csv (5-D, linear basis, regular; its first 3D volume: level 6, 2561 points, \
         values 0 to 1.2500)"
    );
    // With the grid's own point count (the relay's render-node sends it).
    let counted = protocol::DatasetFacts {
        grid_points: Some(98_785),
        ..facts.clone()
    };
    assert_eq!(
        dataset_line(&counted, &opened),
        "scans/cells.csv (5-D, linear basis, regular, 98785 points; its first 3D volume: level \
         6, 2561 points, values 0 to 1.2500)"
    );
    assert_eq!(
        window_title(&opened, Some(&facts)),
        "sparsecast \u{2014} cells.csv (5-D)"
    );
    // An SG++ pair: both files.
    let pair = [
        std::path::PathBuf::from("/data/grid.txt"),
        std::path::PathBuf::from("/data/alpha.txt"),
    ];
    let three = protocol::DatasetFacts {
        dimensions: 3,
        ..facts.clone()
    };
    assert_eq!(
        window_title(&pair, Some(&three)),
        "sparsecast \u{2014} grid.txt + alpha.txt"
    );
    assert_eq!(
        dataset_line(&three, &pair),
        "/data/grid.txt + /data/alpha.txt (linear basis, regular, level 6, 2561 points, values 0 \
         to 1.2500)"
    );
    // Connected to a relay (nothing opened): the file the relay names, or
    // the built-in function; before the relay says: the program.
    assert_eq!(
        window_title(&[], Some(&three)),
        "sparsecast \u{2014} 5f3a9e.sgrid"
    );
    let blobs = protocol::DatasetFacts {
        description: "blobs on a regular 5-dimensional level-6 sparse grid (linear basis)".into(),
        source: Some(protocol::scene_file::DataSource {
            function: Some("blobs".into()),
            ..Default::default()
        }),
        ..facts.clone()
    };
    assert_eq!(
        window_title(&[], Some(&blobs)),
        "sparsecast \u{2014} blobs (5-D)"
    );
    assert_eq!(
        dataset_line(&blobs, &[]),
        "blobs on a regular 5-dimensional level-6 sparse grid (linear basis) (its first 3D volume: level 6, 2561 points, values 0 to 1.2500)"
    );
    assert_eq!(window_title(&[], None), "sparsecast");
}

/// The window sets its title once the relay's facts arrive.
#[test]
fn the_window_title_names_the_data_opened() {
    let mut window = window();
    window.harness.state_mut().opened = vec!["scans/cells.csv".into()];
    window.harness.step();
    assert_eq!(
        window.harness.state().title.as_deref(),
        Some("sparsecast \u{2014} cells.csv")
    );
    window.connect_of(5);
    window.harness.step();
    let commands = &window.harness.output().viewport_output[&egui::ViewportId::ROOT].commands;
    assert!(
        commands.contains(&egui::ViewportCommand::Title(
            "sparsecast \u{2014} cells.csv (5-D)".into()
        )),
        "{commands:?}"
    );
}

/// The per-rank strip names each rank, and hovering a bar names its rays
/// and its share of the frame's.
#[test]
fn the_rank_strip_labels_its_bars_and_hovering_one_names_its_share() {
    let mut window = window_of_size([800.0, 600.0]);
    let start = sized_start(256, 256);
    window.connect();
    window.send(NetEvent::Message(Message::FrameStart(start.clone())));
    window.deliver_of(&start, 0.5);
    window.settle();
    let timing = window.harness.get_by_label_contains("1.25 M rays/s").rect();
    window.harness.snapshot("rank_strip");
    // The strip is the row below the timing; rank 2 is its right half.
    let spacing = window.harness.ctx.global_style().spacing.item_spacing.y;
    let strip_middle = timing.bottom() + spacing + 8.0;
    window
        .harness
        .hover_at(egui::pos2(0.75 * 800.0, strip_middle));
    window.harness.run_steps(4);
    // Half of each rank's 32768 rays of a 256² frame over 2 ranks.
    window
        .harness
        .get_by_label("rank 2: 16384 of 32768 rays (50.0% of the frame's rays)");
}

/// An area of more pixels than the relay renders (about 5500² on a 4x
/// display)
/// asks for the most it renders, same aspect, and says so.
#[test]
fn a_followed_size_beyond_the_relays_limit_is_clamped_and_the_status_says_so() {
    let mut window = showing(window_at([800.0, 600.0], 4.0), &sized_start(256, 256));
    window.harness.set_size(egui::vec2(1400.0, 1400.0));
    window.harness.run_steps(4);
    let sent = window.last_view_sent().expect("a view change");
    let pixels = sent.width as u64 * sent.height as u64;
    assert!(
        pixels <= crate::viewport::MAX_PIXELS,
        "{} x {}",
        sent.width,
        sent.height
    );
    assert!(
        pixels > crate::viewport::MAX_PIXELS * 99 / 100,
        "{} x {}",
        sent.width,
        sent.height
    );
    window.harness.get_by_label_contains(&format!(
        "image size clamped to {} x {}: the relay renders at most 4096² pixels",
        sent.width, sent.height
    ));
}

// Context overlay and saved views (`app/view_tools.rs`).

/// A complete frame of an oblique view of a stretched world box, with the
/// data source a relay names.
fn context_window() -> (Window, FrameStart) {
    let mut window = window();
    let mut start = frame_start();
    start.view.camera.eye = [2.6, 1.9, 2.4];
    start.view.camera.target = [0.25, 0.5, 0.25];
    window.send(NetEvent::Connected {
        render_ranks: 2,
        dataset: Some(protocol::DatasetFacts {
            description: "test pattern".into(),
            basis: "linear".into(),
            storage: "regular".into(),
            level: 6,
            points: 2561,
            value_range: [0.0, 1.25],
            world_box: Some(protocol::scene_file::WorldBox {
                min: [-0.25, 0.0, 0.0],
                max: [0.75, 1.0, 0.5],
            }),
            source: Some(protocol::scene_file::DataSource {
                function: Some("blobs".into()),
                level: Some(6),
                ..Default::default()
            }),
            ..Default::default()
        }),
    });
    window.send(NetEvent::Message(Message::FrameStart(start.clone())));
    window.complete_of(&start);
    window.settle();
    (window, start)
}

#[test]
fn context_overlay() {
    let (mut window, _) = context_window();
    window.harness.snapshot("context_overlay");
    // Toggled off, only the image is left; the texture is the same.
    let texture = window.harness.state().texture.as_ref().map(|t| t.id());
    window.harness.get_by_label("box & axes").click();
    window.settle();
    assert!(!window.harness.state().context_overlay);
    assert_eq!(
        window.harness.state().texture.as_ref().map(|t| t.id()),
        texture
    );
}

/// Ctrl+S writes the frame on screen as a scene file; Ctrl+O of that file
/// asks for that view, and of a hostile file says what is wrong.
#[test]
fn ctrl_s_saves_the_view_and_ctrl_o_opens_it_or_names_the_problem() {
    let (mut window, start) = context_window();
    let dir = std::env::temp_dir().join(format!("sparsecast-app-view-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("saved.toml");
    window.harness.state_mut().view_path = path.display().to_string();
    window
        .harness
        .key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::S);
    window.settle();
    let status = window.harness.state().status.clone();
    assert_eq!(status, format!("saved view {}", path.display()));
    let file = crate::view_file::read(&path).unwrap();
    assert_eq!(file.view.camera, Some(start.view.camera));
    assert_eq!(file.function.as_deref(), Some("blobs"));
    assert_eq!(file.world_box.unwrap().min, [-0.25, 0.0, 0.0]);
    // Steer away, then open the saved view: it is asked for again.
    window.harness.key_press(egui::Key::X);
    window.settle();
    assert_ne!(window.last_view_sent().unwrap(), start.view);
    window
        .harness
        .key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::O);
    window.settle();
    let change = window.last_change_sent().expect("the opened view");
    assert_eq!(change.view, start.view);
    assert_eq!(change.rendering.as_ref(), Some(&start.rendering));
    assert_eq!(
        window.harness.state().status,
        format!("opened view {}", path.display())
    );
    // Another dataset: the view is applied, the status says the data stay.
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, text.replace("\"blobs\"", "\"marschner_lobb\"")).unwrap();
    window
        .harness
        .key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::O);
    window.settle();
    let status = window.harness.state().status.clone();
    assert!(status.contains("the data were not changed"), "{status}");
    assert_eq!(window.last_view_sent(), Some(start.view));
    // A hostile file: the status names it and the problem; nothing is sent.
    std::fs::write(&path, "[shading]\nexposure = nan\n").unwrap();
    window
        .harness
        .key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::O);
    window.settle();
    let status = window.harness.state().status.clone();
    assert!(
        status.starts_with("could not open the view") && status.contains("exposure"),
        "{status}"
    );
    assert_eq!(window.last_change_sent(), None);
    std::fs::remove_dir_all(&dir).unwrap();
}

// Colour maps and the legend. The frames are made as a render rank would
// make them: each pixel the frame's colour of a value field (a bright blob
// on a faint ramp), so the image and the legend beside it must agree.

/// A frame of `rendering` whose pixel (x, y) shows the value
/// `1.6 exp(-r²/200) + 0.2 x/64` (`r` from the image's centre) in X-ray or
/// MIP through the rendering's colour map.
fn colour_frame(window: &mut Window, rendering: Rendering) -> FrameStart {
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
fn colour_frame_of(window: &mut Window, start: &FrameStart) {
    colour_frame_of_values(window, start, |x, y| {
        let (dx, dy) = (x - 32.0, y - 24.0);
        1.6 * (-(dx * dx + dy * dy) / 200.0).exp() + 0.2 * x / 64.0
    });
}

/// The frame `start` (X-ray or MIP) of the values `value(x, y)`, in the
/// colours its shading gives them, delivered whole.
fn colour_frame_of_values(
    window: &mut Window,
    start: &FrameStart,
    value: impl Fn(f64, f64) -> f64,
) {
    let shading = start.rendering.shading.clone();
    window.send(NetEvent::Message(Message::FrameStart(start.clone())));
    let batches = batches_of(start, 1.0, |x, y| {
        let [r, g, b] = shading.display_color(value(x as f64, y as f64));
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
    let start = colour_frame(&mut window, rendering_of(Mode::Xray, colormap));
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

/// Issue 33: a signed field (a statistical map's t-values) in X-ray with
/// both signs shown: a warm blob and a cool one about a neutral 0, the
/// legend's 0 in the middle and its ticks mirrored.
#[test]
fn a_signed_xray_with_its_legend() {
    let mut window = window();
    window.connect();
    let mut rendering = rendering_of(Mode::Xray, protocol::rendering::Colormap::CoolToWarm);
    rendering.shading.signed = true;
    let start = FrameStart {
        epoch: 1,
        rendering,
        ..frame_start()
    };
    colour_frame_of_values(&mut window, &start, |x, y| {
        let blob = |cx: f64, cy: f64| (-((x - cx).powi(2) + (y - cy).powi(2)) / 120.0).exp();
        1.8 * blob(20.0, 20.0) - 1.4 * blob(44.0, 30.0)
    });
    window.settle();
    let drawn = legend_drawn(&window).expect("the legend is on by default");
    let zero = drawn
        .ticks
        .iter()
        .find(|t| t.value == 0.0)
        .expect("a 0 tick");
    assert_eq!(zero.at, 0.5);
    assert!(drawn.ticks.iter().any(|t| t.value < 0.0), "{drawn:?}");
    window.harness.snapshot("legend_xray_signed_cool_to_warm");
}

#[test]
fn mip_with_its_legend() {
    let mut window = window();
    window.connect();
    colour_frame(
        &mut window,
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
    let start = colour_frame(&mut window, rendering_of(Mode::Xray, Colormap::Grey));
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
    colour_frame_of(&mut window, &restarted);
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

/// Every rank's first `share` of its rays of `start`, a frame whose pixels
/// travel as values: pixel (x, y) is `value(x, y)`.
fn value_batches(
    start: &FrameStart,
    share: f64,
    value: impl Fn(u32, u32) -> f32,
) -> Vec<PixelBatch> {
    assert_eq!(start.view.pixel_format, PixelFormat::Value);
    let mut batches = batches_of(start, share, |x, y| value(x, y).to_le_bytes());
    for batch in &mut batches {
        batch.format = PixelFormat::Value;
    }
    batches
}

/// Issue 33: X-ray and MIP values travel as values, so that an exposure
/// or colour-map change shows at once, with no new frame, and the legend
/// is that of the mapping shown. A steeper mapping at a display tolerance
/// shows at once too, and asks for the frame again (its bound was for the
/// old slope); a change of anything else is a new frame as before.
#[test]
fn an_exposure_or_colour_map_change_maps_the_values_again_without_a_new_frame() {
    use protocol::rendering::Colormap;
    let mut window = window();
    window.connect_and_start();
    let start = window.answer_first_request();
    let value = |x: u32, y: u32| 0.0004 * x as f32 + 0.0002 * y as f32;
    window.deliver_whole(&start, value_batches(&start, 1.0, value));
    window.settle();
    // The frame's display (what the preview on screen is made of).
    let shown = |window: &Window| -> Vec<u8> {
        let app = window.harness.state();
        assert!(!app.texture_stale, "the texture shows it");
        app.reception.frame.as_ref().unwrap().rgba.clone()
    };
    let expected = |shading: &protocol::rendering::Shading| -> Vec<u8> {
        let width = start.view.width;
        (0..start.view.pixels() as u32)
            .flat_map(|p| shading.value_rgba8(value(p % width, p / width)))
            .collect()
    };
    assert_eq!(shown(&window), expected(&start.rendering.shading));

    // Send the frame of `start` whole, its pixels being `value`.
    let deliver_values = |window: &mut Window, start: &FrameStart| {
        window.send(NetEvent::Message(Message::FrameStart(start.clone())));
        for batch in value_batches(start, 1.0, value) {
            window.send(NetEvent::Message(Message::Pixels(batch)));
        }
        window.settle();
    };
    let pick_colormap = |window: &mut Window, name: &str| {
        window.harness.get_by_label("colour map").click();
        window.settle();
        window.harness.get_by_label(name).click();
        window.settle();
    };
    window.harness.get_by_label("Settings").click();
    window.settle();

    // A colour map steeper than grey, picked in the panel: the new image at
    // once; the frame is asked for again, since its display bound was for
    // grey's slope (a channel may move 4.2 times as much under inferno).
    pick_colormap(&mut window, "inferno");
    let mut inferno = start.rendering.clone();
    inferno.shading.colormap = Colormap::Inferno;
    assert_eq!(shown(&window), expected(&inferno.shading));
    let frame = window.harness.state().reception.frame.as_ref().unwrap();
    assert_eq!((frame.epoch(), frame.is_complete()), (2, true));
    let change = window.last_change_sent().expect("the frame again");
    assert_eq!(change.rendering.as_ref(), Some(&inferno));
    let again = FrameStart {
        epoch: 3,
        rendering: inferno.clone(),
        ..start.clone()
    };
    deliver_values(&mut window, &again);
    assert_eq!(shown(&window), expected(&inferno.shading));

    // A colour map no steeper, and a lower exposure, keep the bound: no
    // new frame, the new image at once, its legend the new mapping's.
    pick_colormap(&mut window, "viridis");
    assert_eq!(window.last_change_sent(), None, "no new frame asked for");
    let mut viridis = inferno.clone();
    viridis.shading.colormap = Colormap::Viridis;
    assert_eq!(shown(&window), expected(&viridis.shading));
    assert_eq!(
        legend_drawn(&window),
        Some(crate::legend::scale(&viridis.shading, [0.0, 1.25]))
    );
    assert!(window
        .harness
        .query_by_label_contains("100.0% complete")
        .is_some());
    window.harness.snapshot("values_mapped_again_viridis");
    let mut dimmer = viridis.clone();
    dimmer.shading.exposure = 1.5;
    window.harness.state_mut().want(start.view, dimmer.clone());
    window.settle();
    assert_eq!(window.last_change_sent(), None, "no new frame asked for");
    assert_eq!(shown(&window), expected(&dimmer.shading));
    let app = window.harness.state();
    assert_eq!(app.steered_rendering(), Some(dimmer.clone()));
    assert_eq!(app.reception.frame.as_ref().unwrap().epoch(), 3);

    // A frame of a camera change the relay renders with its own mapping
    // (or another viewer's) is shown with this window's.
    let orbited = FrameStart {
        epoch: 4,
        view: View {
            camera: orbit(&start.view.camera, 10.0, 0.0),
            ..start.view
        },
        ..again.clone()
    };
    deliver_values(&mut window, &orbited);
    assert_eq!(shown(&window), expected(&dimmer.shading));

    // A brighter exposure: at once, and the frame again.
    let mut brighter = dimmer.clone();
    brighter.shading.exposure = 12.0;
    window
        .harness
        .state_mut()
        .want(orbited.view, brighter.clone());
    window.settle();
    assert_eq!(shown(&window), expected(&brighter.shading));
    let change = window.last_change_sent().expect("the frame again");
    assert_eq!(change.rendering, Some(brighter.clone()));

    // A mode change is a new frame, as ever.
    let mut mip = brighter.clone();
    mip.shading.mode = Mode::Mip;
    window.harness.state_mut().want(orbited.view, mip.clone());
    window.settle();
    assert_eq!(window.last_change_sent().unwrap().rendering, Some(mip));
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

// The Dimensions section and the slice player (`dimensions`, `player`).
mod dimensions;

// Saving without replacing: Save view asks before it replaces a file, and
// under `viewer --open` saves beside the data opened, naming them.
mod saving;

/// The texts drawn over the legend's box in the last UI frame: each must
/// lie inside the box, and none may overlap another.
fn assert_legend_texts_fit(window: &Window, case: &str) {
    let boxed = window.harness.state().legend.last_rect.expect("a legend");
    let texts: Vec<(String, egui::Rect)> = window
        .harness
        .output()
        .shapes
        .iter()
        .filter_map(|clipped| match &clipped.shape {
            egui::Shape::Text(text) => Some((
                text.galley.text().to_string(),
                text.galley.rect.translate(text.pos.to_vec2()),
            )),
            _ => None,
        })
        .filter(|(_, rect)| rect.intersects(boxed))
        .collect();
    assert!(texts.len() >= 2, "{case}: the title and a label");
    for (i, (text, rect)) in texts.iter().enumerate() {
        assert!(
            boxed.contains_rect(*rect),
            "{case}: {text:?} at {rect:?} is not inside the legend's box {boxed:?}"
        );
        for (other, other_rect) in &texts[i + 1..] {
            assert!(
                !rect.intersect(*other_rect).is_positive(),
                "{case}: {text:?} at {rect:?} overlaps {other:?} at {other_rect:?}"
            );
        }
    }
}

/// An iso legend of surfaces at the ends of the data's range and beyond
/// it, or of many close together: each label stays inside the box, clear
/// of the title and of the others (the box grows to hold them).
#[test]
fn the_iso_legend_box_holds_its_labels_apart() {
    use protocol::rendering::IsoSurface;
    let cases: [(&str, Vec<f64>); 3] = [
        ("the ends", vec![0.0, 1.25]),
        ("beyond the range", vec![-3.5, 1.2345678, 7.0]),
        ("sixteen", (0..16).map(|i| 0.2 + i as f64 * 0.05).collect()),
    ];
    for (case, values) in cases {
        let mut window = window();
        window.connect();
        let mut start = frame_start();
        start.rendering.shading.mode = Mode::Iso;
        start.rendering.shading.isosurfaces = values
            .iter()
            .enumerate()
            .map(|(i, &value)| IsoSurface {
                value,
                color: [1.0, 0.7 - 0.04 * i as f64, 0.3],
                opacity: 1.0,
            })
            .collect();
        window.send(NetEvent::Message(Message::FrameStart(start.clone())));
        window.complete_of(&start);
        window.settle();
        assert_legend_texts_fit(&window, case);
        if case == "sixteen" {
            window.harness.snapshot("legend_iso_crowded");
        }
    }
}

/// `viewer --mode iso`: at the first frame the window switches to
/// iso-surfaces with the data's fitted surfaces (of a field of both signs:
/// one at each sign), as the mode's button would; `--mode volume` to the
/// fitted transfer function. The frame's own rendering had none.
#[test]
fn a_start_mode_takes_the_datas_fitted_settings_at_the_first_frame() {
    use protocol::rendering::{ControlPoint, IsoSurface};
    let surfaces = vec![
        IsoSurface {
            value: 0.4,
            color: [0.95, 0.45, 0.2],
            opacity: 1.0,
        },
        IsoSurface {
            value: -0.4,
            color: [0.25, 0.5, 0.95],
            opacity: 1.0,
        },
    ];
    let transfer = vec![
        ControlPoint {
            value: -1.0,
            color: [0.1, 0.3, 0.9],
            density: 3.0,
        },
        ControlPoint {
            value: 1.0,
            color: [0.9, 0.2, 0.1],
            density: 3.0,
        },
    ];
    type Check<'a> = &'a dyn Fn(&protocol::rendering::Shading) -> bool;
    let iso: Check = &|s| s.isosurfaces == surfaces;
    let volume: Check = &|s| s.transfer == transfer;
    for (mode, check) in [(Mode::Iso, iso), (Mode::Volume, volume)] {
        let mut window = window_with([720.0, 560.0], 1.0, |o| o.mode = Some(mode));
        window
            .events
            .send(NetEvent::Connected {
                render_ranks: 2,
                dataset: Some(protocol::DatasetFacts {
                    value_range: [-1.25, 1.25],
                    fitted: Some(protocol::Fitted {
                        xray_exposure: 2.5,
                        mip_exposure: 0.75,
                        transfer: transfer.clone(),
                        isosurfaces: surfaces.clone(),
                    }),
                    ..Default::default()
                }),
            })
            .unwrap();
        let start = frame_start();
        assert!(start.rendering.shading.isosurfaces.is_empty());
        window
            .events
            .send(NetEvent::Message(Message::FrameStart(start.clone())))
            .unwrap();
        window.harness.run_steps(2);
        let change = window.last_change_sent().expect("the first request");
        let shading = change.rendering.expect("with the new mode").shading;
        assert_eq!(shading.mode, mode);
        assert!(check(&shading), "{mode}: {shading:?}");
        assert_eq!(change.view.pixel_format, PixelFormat::Value);
        assert_eq!(change.view.camera, start.view.camera);
    }
}

/// Issue 33: a field of both signs (a statistical map's -8 to 8) in each
/// mode with the settings its defaults give: X-ray and MIP values (sent as
/// values, mapped here) through cool-to-warm centred on 0, with a legend
/// mirrored about 0; volume rendering's two-sided transfer function and
/// the iso-surfaces at plus and minus a threshold, each in its legend.
/// The volume and iso pictures are colours made here (a warm and a cool
/// disc); what the ranks draw of such data is `window.rs`'s Xvfb test.
#[test]
fn a_signed_field_in_all_four_modes_with_its_defaults() {
    use protocol::rendering::{Colormap, ControlPoint, IsoSurface};
    let field = |x: u32, y: u32| {
        let blob = |cx: f64, sign: f64| {
            let (dx, dy) = (x as f64 - cx, y as f64 - 24.0);
            sign * 8.0 * (-(dx * dx + dy * dy) / 60.0).exp()
        };
        blob(20.0, 1.0) + blob(44.0, -1.0)
    };
    let point = |value: f64, color: [f64; 3], density: f64| ControlPoint {
        value,
        color,
        density,
    };
    let surface = |value: f64, color: [f64; 3]| IsoSurface {
        value,
        color,
        opacity: 1.0,
    };
    let mut snapshots = egui_kittest::SnapshotResults::new();
    for mode in Mode::ALL {
        let mut window = window_with([720.0, 560.0], 1.0, |o| o.follow_the_window = false);
        window.send(NetEvent::Connected {
            render_ranks: 2,
            dataset: Some(protocol::DatasetFacts {
                description: "volume t-map.nii.gz (voxels)".into(),
                basis: "trilinear".into(),
                storage: "voxels".into(),
                points: 153_594,
                value_range: [-7.94, 7.94],
                ..Default::default()
            }),
        });
        let mut start = frame_start();
        start.view.pixel_format = PixelFormat::Value;
        let shading = &mut start.rendering.shading;
        shading.mode = mode;
        shading.signed = true;
        shading.colormap = Colormap::CoolToWarm;
        shading.exposure = 0.4;
        shading.transfer = vec![
            point(-7.0, [0.15, 0.3, 0.95], 2.0),
            point(-2.1, [0.4, 0.6, 0.95], 0.0),
            point(2.1, [0.95, 0.55, 0.4], 0.0),
            point(7.0, [0.95, 0.2, 0.1], 2.0),
        ];
        shading.isosurfaces = vec![
            surface(2.6, [0.95, 0.45, 0.2]),
            surface(-2.6, [0.25, 0.5, 0.95]),
        ];
        window.send(NetEvent::Message(Message::FrameStart(start.clone())));
        let batches = match mode {
            Mode::Xray | Mode::Mip => value_batches(&start, 1.0, |x, y| field(x, y) as f32),
            Mode::Volume | Mode::Iso => {
                let mut batches = batches_of(&start, 1.0, |x, y| match field(x, y) {
                    v if v > 2.6 => [242, 115, 51, 255],
                    v if v < -2.6 => [64, 128, 242, 255],
                    _ => [0, 0, 0, 255],
                });
                for batch in &mut batches {
                    batch.format = PixelFormat::Value;
                }
                batches
            }
        };
        window.deliver_whole(&start, batches);
        window.settle();
        let legend = legend_drawn(&window).expect("a legend");
        let values: Vec<f64> = legend.ticks.iter().map(|t| t.value).collect();
        assert!(
            values.iter().any(|&v| v < 0.0) && values.iter().any(|&v| v > 0.0),
            "{mode}: the legend shows both signs: {values:?}"
        );
        if matches!(mode, Mode::Xray | Mode::Mip) {
            // 0 is the map's middle, shown as its middle colour.
            let frame = window.harness.state().reception.frame.as_ref().unwrap();
            let zero = start.rendering.shading.value_rgba8(0.0);
            let middle = Colormap::CoolToWarm
                .at(0.5)
                .map(|c| (c * 255.0).round() as u8);
            assert_eq!(zero[..3], middle);
            assert!(
                frame.rgba.chunks(4).any(|p| p[0] > p[2] + 60),
                "{mode}: warm"
            );
            assert!(
                frame.rgba.chunks(4).any(|p| p[2] > p[0] + 60),
                "{mode}: cool"
            );
        }
        window.harness.snapshot(format!("signed_field_{mode}"));
        snapshots.extend(window.harness.take_snapshot_results());
    }
}
