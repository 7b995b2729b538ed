//! The Dimensions section of 5-D data: its look, its slider and picker
//! sending the reduction, the status naming the frame's reduction, and the
//! slice player stepping on the frames shown.

use super::*;
use egui_kittest::kittest::by;
use protocol::rendering::{AxisUse, Reduction};

/// The frame's reduction: axis 3 fixed at 0.25, axis 4 integrated.
const FIVE: &str = r#"["x","y","z",0.25,"marginal"]"#;

fn reduction(text: &str) -> Reduction {
    serde_json::from_str(text).unwrap()
}

/// The test pattern's start, of 5-D data reduced by `text`.
fn start_of(epoch: u64, text: &str) -> FrameStart {
    let mut start = frame_start();
    start.epoch = epoch;
    start.rendering.reduction = Some(reduction(text));
    start
}

/// A window of `size` connected to 5-D data, showing the complete frame
/// of [`FIVE`], the settings panel open.
fn five_d_window(size: [f32; 2]) -> Window {
    let mut window = window_of_size(size);
    window.connect_of(5);
    let start = start_of(1, FIVE);
    window.send(NetEvent::Message(Message::FrameStart(start.clone())));
    window.complete_of(&start);
    window.settle();
    window.harness.get_by_label("Settings").click();
    window.settle();
    window
}

impl Window {
    /// The reduction of the newest view change, which must carry one.
    fn last_reduction_sent(&mut self) -> Reduction {
        let change = self.last_change_sent().expect("a view change");
        change
            .rendering
            .and_then(|r| r.reduction)
            .expect("a reduction")
    }

    /// The relay restarts the frame at `start` and completes it.
    fn show_complete(&mut self, start: &FrameStart) {
        self.send(NetEvent::Message(Message::FrameStart(start.clone())));
        self.complete_of(start);
        self.settle();
    }
}

#[test]
fn dimensions_of_5d_data() {
    let mut window = five_d_window([720.0, 560.0]);
    for axis in 0..5 {
        let name = format!("axis {axis}");
        window
            .harness
            .get(by().role(egui::Role::ComboBox).label(&name));
    }
    window.harness.get_by_label("∫ over [0, 1]");
    window.harness.snapshot("dimensions_5d");
    assert_eq!(window.last_change_sent(), None, "showing it sends nothing");
}

/// For 3D data there is no section (the other snapshots stay as they were).
#[test]
fn three_axes_have_no_dimensions_section() {
    let (window, _) = volume_window();
    let section = window.harness.query_all_by_label("Dimensions").count();
    assert_eq!(section, 0);
    assert!(window
        .harness
        .query_all_by_label_contains("axes x")
        .next()
        .is_none());
}

#[test]
fn the_dimensions_section_fits_the_narrowest_panel() {
    let mut window = five_d_window(MIN_WINDOW);
    assert_settings_fit(&window, "5-D");
    window.harness.snapshot("settings_narrowest_5d");
}

/// Dragging axis 3's slider to its right end sends one change per UI
/// frame at most, the last at 1; the status keeps naming the frame's
/// reduction until the relay restarts the frame with the new one.
#[test]
fn a_dragged_slice_slider_sends_its_value_and_the_status_follows_the_frame() {
    let mut window = five_d_window([720.0, 560.0]);
    window.harness.get_by_label_contains("axes x y z 0.250 ∫");
    let rail = window
        .harness
        .get(by().role(egui::Role::Slider).label("axis 3"))
        .rect();
    let from = rail.left_center() + egui::vec2(rail.width() * 0.25, 0.0);
    let to = rail.right_center() + egui::vec2(40.0, 0.0);
    window.harness.drag_at(from);
    let mut changes = Vec::new();
    for step in 0..=8 {
        if step > 0 {
            let pointer = from + (to - from) * step as f32 / 8.0;
            window.harness.hover_at(pointer);
        }
        window.harness.step();
        let sent: Vec<_> = std::iter::from_fn(|| window.views.try_recv().ok()).collect();
        assert!(sent.len() <= 1, "{} changes in one UI frame", sent.len());
        changes.extend(sent);
    }
    window.harness.drop_at(to);
    window.settle();
    changes.extend(window.last_change_sent());
    assert!(changes.len() >= 2, "{} changes", changes.len());
    let last = changes.last().unwrap().rendering.clone().unwrap();
    assert_eq!(
        last.reduction,
        Some(reduction(r#"["x","y","z",1.0,"marginal"]"#))
    );
    // Still the frame's 0.25 on screen: the change is on its way.
    window.harness.get_by_label_contains("axes x y z 0.250 ∫");
    let restarted = FrameStart {
        rendering: last,
        ..start_of(2, FIVE)
    };
    window.show_complete(&restarted);
    window.harness.get_by_label_contains("axes x y z 1.000 ∫");
}

/// Picking "volume x" for axis 2, which was z, swaps the two.
#[test]
fn picking_x_for_the_z_axis_swaps_them() {
    let mut window = five_d_window([720.0, 560.0]);
    window
        .harness
        .get(by().role(egui::Role::ComboBox).label("axis 2"))
        .click();
    window.settle();
    window
        .harness
        .get(by().role(egui::Role::Button).label("volume x"))
        .click();
    window.settle();
    assert_eq!(
        window.last_reduction_sent(),
        reduction(r#"["z","y","x",0.25,"marginal"]"#)
    );
}

/// Play steps axis 3 from its value, 0.25, through 0.625 and 1: the frame
/// on screen is the first step, each next one is sent once the frame of
/// the one before is complete on screen, then it stops; played at 1 it
/// starts from 0; Stop stops it.
#[test]
fn the_player_steps_a_slice_once_each_frame_is_shown() {
    let mut window = five_d_window([720.0, 560.0]);
    window.harness.state_mut().settings.dimensions.player.steps = 3;
    window.harness.get_by_label("Play").click();
    window.settle();
    let sent = |value: f64| reduction(&format!(r#"["x","y","z",{value:?},"marginal"]"#));
    // 0.25, the frame on screen, complete: the next step at once.
    assert_eq!(window.last_reduction_sent(), sent(0.625));
    window.harness.get_by_label_contains("step 2 of 3");
    // Its frame half there: no step yet.
    let second = start_of(2, r#"["x","y","z",0.625,"marginal"]"#);
    window.send(NetEvent::Message(Message::FrameStart(second.clone())));
    window.deliver_of(&second, 0.5);
    window.settle();
    assert_eq!(window.last_change_sent(), None);
    window.complete_of(&second);
    window.settle();
    assert_eq!(window.last_reduction_sent(), sent(1.0));
    window.show_complete(&start_of(3, r#"["x","y","z",1.0,"marginal"]"#));
    assert_eq!(window.last_change_sent(), None, "stopped at 1");
    // Played again at 1 it starts from 0; stopped, its frame sends nothing.
    window.harness.get_by_label("Play").click();
    window.settle();
    assert_eq!(window.last_reduction_sent(), sent(0.0));
    window.harness.get_by_label("Stop").click();
    window.settle();
    window.show_complete(&start_of(4, r#"["x","y","z",0.0,"marginal"]"#));
    assert_eq!(window.last_change_sent(), None, "stopped");
    window.harness.get_by_label("Play");
}

/// The 16 default steps from 0, with the panel (and its slider of the
/// played axis) open, against a relay that renders what the window sent
/// last: every step is reached, at k/15 exactly, each once its frame is
/// complete. (The slider used to round 1/15 to 6 decimals and send that
/// as a change of its own, whose frame the player never took for its
/// step: it stayed at "step 2 of 16".)
#[test]
fn sixteen_steps_from_0_are_each_reached_with_the_panel_open() {
    let mut window = window_of_size([720.0, 560.0]);
    window.connect_of(5);
    let start = start_of(1, r#"["x","y","z",0.0,"marginal"]"#);
    window.show_complete(&start);
    window.harness.get_by_label("Settings").click();
    window.settle();
    window.harness.get_by_label("Play").click();
    window.settle();
    let mut epoch = 1;
    let mut steps = vec![0.0];
    while let Some(change) = window.last_change_sent() {
        assert!(steps.len() < 16, "a change after the 16th step: {change:?}");
        let reduction = change.rendering.clone().and_then(|r| r.reduction);
        let value = match reduction.map(|r| r.axes[3]) {
            Some(AxisUse::Slice(value)) => value,
            other => panic!("step {}: axis 3 is {other:?}", steps.len() + 1),
        };
        let k = steps.len() as f64;
        assert!(
            (value - k / 15.0).abs() < 1e-12,
            "step {}: {value}",
            k + 1.0
        );
        steps.push(value);
        window
            .harness
            .get_by_label_contains(&format!("step {} of 16", steps.len()));
        epoch += 1;
        window.show_complete(&FrameStart {
            epoch,
            rendering: change.rendering.expect("a rendering"),
            ..start.clone()
        });
    }
    assert_eq!(steps.len(), 16, "steps reached: {steps:?}");
    assert_eq!(steps.last(), Some(&1.0));
    window.harness.get_by_label("Play");
}

/// A step the relay refuses stops the player, saying so (it would
/// otherwise wait for that step's frame forever); after a reconnection a
/// playing player sends its step again.
#[test]
fn a_refused_step_stops_the_player_and_a_reconnection_resends_the_step() {
    let mut window = five_d_window([720.0, 560.0]);
    window.harness.get_by_label("Play").click();
    window.settle();
    let step = window.last_reduction_sent();
    window.connect_of(5);
    window.settle();
    assert_eq!(window.last_reduction_sent(), step, "sent again");
    window.send(NetEvent::Message(Message::Error(protocol::ErrorMessage {
        code: protocol::ErrorCode::BadView,
        message: "rendering refused: a test".into(),
    })));
    window.settle();
    let status = &window.harness.state().status;
    assert!(status.ends_with("the player stopped"), "{status}");
    assert!(status.contains("rendering refused: a test"), "{status}");
    window.harness.get_by_label("Play");
    window.show_complete(&start_of(2, r#"["x","y","z",0.0,"marginal"]"#));
    assert_eq!(window.last_change_sent(), None, "stopped");
}

/// After a swap that makes axis 3 the volume's x and axis 0 its y, the
/// triad over the image names those data axes, not X, Y and Z.
#[test]
fn the_triad_names_the_data_axes_the_frame_shows() {
    let mut window = window();
    window.send(NetEvent::Connected {
        render_ranks: 2,
        dataset: Some(protocol::DatasetFacts {
            description: "test pattern".into(),
            value_range: [0.0, 1.25],
            dimensions: 5,
            world_box: Some(protocol::scene_file::WorldBox {
                min: [0.0; 3],
                max: [1.0; 3],
            }),
            ..Default::default()
        }),
    });
    let start = start_of(1, r#"["y", 0.5, "z", "x", "marginal"]"#);
    window.show_complete(&start);
    let texts: Vec<String> = window
        .harness
        .output()
        .shapes
        .iter()
        .filter_map(|clipped| match &clipped.shape {
            egui::Shape::Text(text) => Some(text.galley.text().to_string()),
            _ => None,
        })
        .collect();
    for name in ["axis 3", "axis 0", "axis 2"] {
        assert!(texts.iter().any(|t| t == name), "{name} in {texts:?}");
    }
    assert!(!texts.iter().any(|t| t == "X"), "{texts:?}");
}
