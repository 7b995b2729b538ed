//! The window's frame time while pixels stream in at full rate: the UI is
//! driven by egui_kittest (no display), one UI frame per display refresh,
//! each fed what the relay delivers in 1/60 s at a given ray rate. What is
//! timed is the UI thread's work per frame (draining messages, assembling,
//! preview reconstruction, texture update, layout), not the GPU's painting.
//!
//! Each case runs twice: with the settings panel closed, and open on a
//! volume rendering (the transfer-function editor drawn over a histogram).
//!
//!   cargo bench -p viewer --bench ui_frame

use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use protocol::order::{PixelOrder, Selector, Slots};
use protocol::{Camera, FrameStart, Message, PixelBatch, PixelFormat, Progress, View};
use std::time::{Duration, Instant};
use viewer::app::{NetEvent, Options, ViewerApp};

const RANKS: u32 = 4;

fn frame_start(side: u32) -> FrameStart {
    FrameStart {
        epoch: 1,
        view: View {
            camera: Camera {
                eye: [0.5, 0.5, 3.0],
                target: [0.5; 3],
                up: [0.0, 1.0, 0.0],
                vertical_fov_deg: 30.0,
                orthographic_height: None,
            },
            width: side,
            height: side,
            pixel_format: PixelFormat::Rgba8,
        },
        rendering: Default::default(),
        render_ranks: RANKS,
        selector: Selector::Shuffled,
    }
}

/// A volume rendering with a four-point transfer function.
fn volume() -> protocol::Rendering {
    use protocol::rendering::{ControlPoint, Mode, Shading};
    let point = |value: f64, density: f64| ControlPoint {
        value,
        color: [value, 0.5, 1.0 - value],
        density,
    };
    protocol::Rendering {
        shading: Shading {
            mode: Mode::Volume,
            transfer: vec![
                point(0.1, 0.0),
                point(0.3, 3.0),
                point(0.6, 12.0),
                point(0.9, 60.0),
            ],
            ..Shading::default()
        },
        ..protocol::Rendering::default()
    }
}

/// UI frame times for a `side` x `side` frame streaming at `rays_per_second`,
/// with the settings panel open or not.
fn measure(side: u32, rays_per_second: f64, settings: bool) -> Vec<Duration> {
    let (events, event_rx) = std::sync::mpsc::channel();
    let (view_tx, _views) = tokio::sync::mpsc::unbounded_channel();
    let options = Options {
        address: "bench".into(),
        token: String::new(),
        exit_when_done: false,
        play: false,
        screenshot_when_done: None,
        screenshot_every_frame: None,
        box_and_axes: true,
        // The benchmark's frames keep their size.
        follow_the_window: false,
        mode: None,
        job: None,
        restart_job: None,
        max_pixels: viewer::viewport::MAX_PIXELS,
        force: false,
        opened: Vec::new(),
    };
    let app = ViewerApp::new(event_rx, view_tx, &options);
    let mut harness = Harness::builder()
        .with_size([1280.0, 1024.0])
        .build_ui_state(|ui, app: &mut ViewerApp| app.show(ui), app);
    let mut start = frame_start(side);
    if settings {
        start.rendering = volume();
    }
    let order = PixelOrder::new(side, side);
    let slots = Slots::with_order(&order, RANKS, start.selector);
    events
        .send(NetEvent::Connected {
            render_ranks: RANKS,
            dataset: Some(protocol::DatasetFacts {
                value_range: [0.0, 1.0],
                histogram: (0..protocol::HISTOGRAM_BINS as u64)
                    .map(|bin| 30_000 / (1 + bin))
                    .collect(),
                // The box outline and axes are drawn over the image.
                world_box: Some(protocol::scene_file::WorldBox::default()),
                ..Default::default()
            }),
        })
        .unwrap();
    events
        .send(NetEvent::Message(Message::FrameStart(start.clone())))
        .unwrap();
    harness.step();
    if settings {
        harness.get_by_label("Settings").click();
        harness.step();
    }
    let per_rank_per_frame = (rays_per_second / 60.0 / RANKS as f64).ceil() as u64;
    let mut sent = vec![0u64; RANKS as usize];
    let mut times = Vec::new();
    while (0..RANKS).any(|r| sent[r as usize] < slots.rays_of(r)) {
        for rank in 0..RANKS {
            let have = sent[rank as usize];
            let count = per_rank_per_frame.min(slots.rays_of(rank) - have);
            // Batches of 256, as the ranks send them.
            for first in (have..have + count).step_by(256) {
                let n = 256.min(have + count - first) as usize;
                let batch = PixelBatch {
                    epoch: 1,
                    rank,
                    first_slot: first as u32,
                    format: PixelFormat::Rgba8,
                    rgba: vec![(first % 251) as u8; n * 4],
                };
                events
                    .send(NetEvent::Message(Message::Pixels(batch)))
                    .unwrap();
            }
            sent[rank as usize] += count;
        }
        let progress = Progress {
            epoch: 1,
            done: sent.iter().sum(),
            total: start.view.pixels(),
            rank_done: sent.clone(),
            rays_per_second,
        };
        events
            .send(NetEvent::Message(Message::Progress(progress)))
            .unwrap();
        let begun = Instant::now();
        harness.step();
        times.push(begun.elapsed());
    }
    times
}

fn main() {
    println!("side  rays/s     settings  frames  median ms  p99 ms  max ms");
    for side in [256, 512, 1024, 2048] {
        for (rays_per_second, settings) in [(1e6, false), (4e6, false), (1e6, true), (4e6, true)] {
            let mut times = measure(side, rays_per_second, settings);
            times.sort();
            let ms = |d: Duration| d.as_secs_f64() * 1e3;
            let p99 = times[(times.len() * 99 / 100).min(times.len() - 1)];
            let panel = if settings { "open" } else { "closed" };
            println!(
                "{side:4}  {rays_per_second:9.0}  {panel:8}  {:6}  {:9.2}  {:6.2}  {:6.2}",
                times.len(),
                ms(times[times.len() / 2]),
                ms(p99),
                ms(*times.last().unwrap())
            );
        }
    }
}
