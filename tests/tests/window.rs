//! The real viewer window under Xvfb (software OpenGL, no GPU), connected
//! to the real MPI job: it shows the frame to completion, and a mouse drag
//! (xdotool, a real X pointer) orbits the camera and restarts the frame.

use glam::DVec3;
use protocol::Message;
use sparsecast_tests::{bin, Job, JobSpec};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Runs `script` under `xvfb-run` with `$VIEWER` set to the viewer command
/// line for `job`, bounded by `timeout -k`.
fn under_xvfb(job: &Job, viewer_flags: &str, script: &str) -> Output {
    xvfb_in(&job.dir, &viewer_command(job, viewer_flags), script)
}

/// The viewer's command line for a window on `job`.
fn viewer_command(job: &Job, viewer_flags: &str) -> String {
    format!(
        "{} --connect {} --token-file {} {viewer_flags}",
        bin("viewer").display(),
        job.address,
        job.token_file.display()
    )
}

/// Runs `script` under `xvfb-run` with `$VIEWER` set to `viewer`, with
/// its runtime folder in `dir`, bounded by `timeout -k`. The screen is
/// the 1280 x 800 the window's default size is made for; there is no
/// window manager, so the window sits at the screen's top-left corner.
fn xvfb_in(dir: &std::path::Path, viewer: &str, script: &str) -> Output {
    let runtime_dir = dir.join("xdg");
    std::fs::create_dir_all(&runtime_dir).unwrap();
    std::fs::set_permissions(
        &runtime_dir,
        std::os::unix::fs::PermissionsExt::from_mode(0o700),
    )
    .unwrap();
    Command::new("timeout")
        .args([
            "-k",
            "5",
            "120",
            "xvfb-run",
            "-a",
            "-s",
            "-screen 0 1280x800x24",
            "bash",
            "-c",
            script,
        ])
        .env("VIEWER", viewer)
        .env("XDG_RUNTIME_DIR", &runtime_dir)
        .env("WINIT_X11_SCALE_FACTOR", "1")
        .env_remove("WAYLAND_DISPLAY")
        .stdin(Stdio::null())
        .output()
        .expect("running xvfb-run (is xvfb installed?)")
}

/// Runs the window with `flags` until it closes itself; its stdout.
fn window_until_it_closes(job: &Job, flags: &str) -> String {
    let output = under_xvfb(job, flags, "$VIEWER");
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    assert!(
        output.status.success(),
        "viewer window failed ({}): {stdout}\n{}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    stdout
}

/// The job starts at the scene's 256²; the window asks at once for a frame
/// of its image area's size, in physical pixels, and that is the frame it
/// completes (and shows 1:1).
#[test]
fn the_viewer_window_shows_the_default_scene_to_completion_at_its_own_size() {
    let mut job = Job::start(&JobSpec::default()).unwrap();
    let shot = job.dir.join("shot.png");
    let stdout =
        window_until_it_closes(&job, &format!("--screenshot-when-done {}", shot.display()));
    assert!(job.stop().unwrap().success(), "{}", job.stderr());
    let [_, _, width, height, pixels_per_point] = screenshot_geometry(&stdout, &shot);
    let (width, height) = (width * pixels_per_point, height * pixels_per_point);
    let pixels = (width.round() * height.round()) as u64;
    assert!(pixels > 4 * 65536, "{width} x {height}");
    assert!(
        stdout.contains(&format!("frame complete: {pixels} pixels")),
        "not a frame of the image area's {width} x {height}: {stdout}"
    );
}

/// The numbers of the screenshot line: image origin and size in points,
/// and pixels per point.
fn screenshot_geometry(stdout: &str, shot: &std::path::Path) -> [f64; 5] {
    // "screenshot PATH: image at X Y size W H points, P pixels per point"
    let numbers: Vec<f64> = stdout
        .lines()
        .find_map(|line| line.strip_prefix(&format!("screenshot {}: image at ", shot.display())))
        .unwrap_or_else(|| panic!("no screenshot line: {stdout}"))
        .split([' ', ','])
        .filter_map(|word| word.parse().ok())
        .collect();
    numbers[..]
        .try_into()
        .unwrap_or_else(|_| panic!("unexpected screenshot line: {stdout}"))
}

/// Where the colour legend covers the image in screenshot `shot`, in
/// points (x, y, width, height), from the viewer's "legend at X Y size W H
/// points" line that follows that screenshot's line.
fn legend_geometry(stdout: &str, shot: &std::path::Path) -> [f64; 4] {
    let shot_line = format!("screenshot {}: ", shot.display());
    let numbers: Vec<f64> = stdout
        .lines()
        .skip_while(|line| !line.starts_with(&shot_line))
        .find_map(|line| line.strip_prefix("legend at "))
        .unwrap_or_else(|| panic!("no legend line (the legend is on by default): {stdout}"))
        .split(' ')
        .filter_map(|word| word.parse().ok())
        .collect();
    numbers[..]
        .try_into()
        .unwrap_or_else(|_| panic!("unexpected legend line: {stdout}"))
}

/// A volume of values 100 to 300 opened with no scene (`viewer --open`):
/// the first frame is neither empty nor a solid box, and every control
/// point of the transfer function made from the data is inside the range
/// the editor plots.
#[test]
fn a_volume_opened_with_no_scene_shows_its_data_and_a_reachable_transfer_function() {
    let _alone = sparsecast_tests::one_job_at_a_time();
    let scratch = sparsecast_tests::Scratch::new();
    let nrrd = scratch.path("ramp.nrrd");
    let dims = [20usize, 16, 12];
    let mut bytes = format!(
        "NRRD0004\ntype: uint16\ndimension: 3\nsizes: {} {} {}\nspacing: 1 1.5 2\nendian: little\nencoding: raw\n\n",
        dims[0], dims[1], dims[2]
    )
    .into_bytes();
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let t = (i + j + k) as f64 / (dims.iter().sum::<usize>() - 3) as f64;
                bytes.extend(((100.0 + 200.0 * t).round() as u16).to_le_bytes());
            }
        }
    }
    std::fs::write(&nrrd, bytes).unwrap();
    let shot = scratch.path("shot.png");
    let viewer = format!(
        "{} --open {} --screenshot-when-done {}",
        bin("viewer").display(),
        nrrd.display(),
        shot.display()
    );
    std::fs::create_dir_all(scratch.path("cache")).unwrap();
    let script = format!("XDG_CACHE_HOME={} $VIEWER", scratch.path("cache").display());
    let output = xvfb_in(&scratch.path(""), &viewer, &script);
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    assert!(
        output.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let [x, y, width, height, pixels_per_point] = screenshot_geometry(&stdout, &shot);
    let screen = sparsecast_tests::read_png(&shot).unwrap();
    let (mut sum, mut count) = (0.0, 0.0);
    for py in (y * pixels_per_point) as u32..((y + height) * pixels_per_point) as u32 {
        for px in (x * pixels_per_point) as u32..((x + width) * pixels_per_point) as u32 {
            let i = ((py * screen.width + px) * 4) as usize;
            let rgb = &screen.rgba[i..i + 3];
            sum += (rgb[0] as f64 + rgb[1] as f64 + rgb[2] as f64) / (3.0 * 255.0);
            count += 1.0;
        }
    }
    let mean_grey = sum / count;
    println!("mean grey of the first frame: {mean_grey:.3}");
    assert!((0.05..0.95).contains(&mean_grey), "mean grey {mean_grey}");
    // "transfer function: control points at [v, ...], plotted over [lo, hi]"
    let line = stdout
        .lines()
        .find_map(|l| l.strip_prefix("transfer function: control points at "))
        .unwrap_or_else(|| panic!("no transfer function line: {stdout}"));
    let numbers: Vec<f64> = line
        .split(|c: char| c == '[' || c == ']' || c == ',' || c.is_whitespace())
        .filter_map(|w| w.parse().ok())
        .collect();
    let (points, range) = numbers.split_at(numbers.len() - 2);
    assert!(points.len() >= 2, "{line}");
    for value in points {
        assert!(
            (range[0]..=range[1]).contains(value),
            "control point {value} outside the plotted {range:?}"
        );
    }
    assert!(range[0] >= 99.0 && range[1] <= 301.0, "{range:?}");
}

/// The window's own screenshot of the completed frame (`viewer
/// --screenshot-when-done`, eframe reading back what it drew) against the
/// frame the headless viewer receives from the same job: the window
/// magnifies the 256² frame to fit, with linear filtering, so every screen
/// pixel of the image is the streamed frame sampled bilinearly there.
#[test]
fn the_window_shows_the_streamed_frame_scaled_with_linear_filtering() {
    let mut job = Job::start(&JobSpec::default()).unwrap();
    let shot = job.dir.join("shot.png");
    // The box outline and axes would cover some pixels: hidden here. The
    // frame keeps the scene's 256², magnified to fit.
    let flags = format!(
        "--hide-box-and-axes --keep-frame-size --screenshot-when-done {}",
        shot.display()
    );
    let stdout = window_until_it_closes(&job, &flags);
    let geometry = screenshot_geometry(&stdout, &shot);
    let streamed_png = job.dir.join("streamed.png");
    let headless = sparsecast_tests::headless(&job, &[], &streamed_png).unwrap();
    assert!(
        headless.status.success(),
        "{}",
        String::from_utf8_lossy(&headless.stdout)
    );
    assert!(job.stop().unwrap().success(), "{}", job.stderr());
    let screen = sparsecast_tests::read_png(&shot).unwrap();
    let frame = sparsecast_tests::read_png(&streamed_png).unwrap();
    let [_, _, width, _, pixels_per_point] = geometry;
    let scale = width * pixels_per_point / frame.width as f64;
    assert!(scale > 1.5, "the 256² frame is magnified to fit: {scale}");
    // The colour legend is drawn over the image's corner by the window:
    // those pixels are the legend's, and must differ somewhere.
    let legend = legend_geometry(&stdout, &shot);
    let (worst, legend_drawn) = worst_difference(&screen, geometry, &frame, legend);
    assert!(legend_drawn, "the legend at {legend:?} is not drawn");
    println!(
        "worst difference {worst} against the bilinear frame at {scale:.3}x; geometry {geometry:?}"
    );
    assert!(
        worst <= LINEAR_FILTER_TOLERANCE,
        "a pixel on screen differs by {worst} from the streamed frame sampled bilinearly"
    );
}

/// How far, in 8-bit steps, a linearly filtered screen pixel may be from
/// [`bilinear`]'s: the GPU's filter weights have 8 fractional bits
/// (llvmpipe, like most GPUs), so a weight is off by up to 1/512, which at
/// an edge between black and white is 0.5 step, plus one step of rounding
/// in each of the two sRGB conversions (decoding the texel, encoding the
/// blend).
const LINEAR_FILTER_TOLERANCE: u8 = 3;

/// The largest channel difference between the screen's image area
/// (`geometry` as the screenshot line gives it) and `frame` sampled
/// bilinearly at each screen pixel's centre, leaving out the pixels under
/// the colour legend (`legend`: x, y, width, height in points); and
/// whether some pixel there differs by more than a step (the legend is
/// drawn).
fn worst_difference(
    screen: &sparsecast_tests::Image,
    [x, y, width, height, pixels_per_point]: [f64; 5],
    frame: &sparsecast_tests::Image,
    [lx, ly, lw, lh]: [f64; 4],
) -> (u8, bool) {
    let (left, top) = (x * pixels_per_point, y * pixels_per_point);
    let (columns, rows) = (width * pixels_per_point, height * pixels_per_point);
    let under_legend = |px: u32, py: u32| {
        let (sx, sy) = (px as f64 / pixels_per_point, py as f64 / pixels_per_point);
        (lx..=lx + lw).contains(&sx) && (ly..=ly + lh).contains(&sy)
    };
    let (mut worst, mut legend_drawn) = (0u8, false);
    for py in top.round() as u32..(top + rows).round() as u32 {
        for px in left.round() as u32..(left + columns).round() as u32 {
            // The pixel's centre in texel units (texel u spans [u, u + 1]).
            let u = (px as f64 + 0.5 - left) / columns * frame.width as f64;
            let v = (py as f64 + 0.5 - top) / rows * frame.height as f64;
            let expected = bilinear(frame, u, v);
            let i = ((py * screen.width + px) * 4) as usize;
            let off = (screen.rgba[i..i + 3].iter().zip(expected))
                .map(|(a, b)| a.abs_diff(b))
                .max()
                .unwrap();
            if under_legend(px, py) {
                legend_drawn |= off > 1;
            } else {
                worst = worst.max(off);
            }
        }
    }
    (worst, legend_drawn)
}

/// `image` sampled at `(u, v)` (texel units) as a GPU's linear filter
/// samples an sRGB texture: the four nearest texel centres, clamped at the
/// edges, blended in linear light (the GPU decodes sRGB before it filters)
/// and encoded back to sRGB.
fn bilinear(image: &sparsecast_tests::Image, u: f64, v: f64) -> [u8; 3] {
    let decode = |c: u8| {
        let c = c as f64 / 255.0;
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    };
    let encode = |l: f64| {
        let c = if l <= 0.0031308 {
            l * 12.92
        } else {
            1.055 * l.powf(1.0 / 2.4) - 0.055
        };
        (c * 255.0).round().clamp(0.0, 255.0) as u8
    };
    let (fu, fv) = (u - 0.5, v - 0.5);
    let (u0, v0) = (fu.floor(), fv.floor());
    let (tu, tv) = (fu - u0, fv - v0);
    let texel = |a: f64, b: f64, channel: usize| {
        let a = a.clamp(0.0, image.width as f64 - 1.0) as u32;
        let b = b.clamp(0.0, image.height as f64 - 1.0) as u32;
        decode(image.rgba[((b * image.width + a) * 4) as usize + channel])
    };
    std::array::from_fn(|c| {
        let top = texel(u0, v0, c) * (1.0 - tu) + texel(u0 + 1.0, v0, c) * tu;
        let bottom = texel(u0, v0 + 1.0, c) * (1.0 - tu) + texel(u0 + 1.0, v0 + 1.0, c) * tu;
        encode(top * (1.0 - tv) + bottom * tv)
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn dragging_in_the_window_orbits_the_camera_and_restarts_the_frame() {
    let mut job = Job::start(&JobSpec::default()).unwrap();
    let mut observer = viewer::client::connect(&job.address, &job.token(), Duration::from_secs(30))
        .await
        .unwrap();
    let first = loop {
        if let Message::FrameStart(start) = observer.reader.read_message().await.unwrap().unwrap() {
            break start;
        }
    };
    // Press in the image (the window's top-left is the screen's; the
    // image is centred below the status and tools), drag 60 points to the
    // right in steps, release; pauses let the window see the pointer at
    // rest before and after the press, as a person's hand would.
    let drag =
        "$VIEWER & sleep 3; xdotool mousemove 600 430; sleep 0.3; xdotool mousedown 1; sleep 0.3; \
                for x in 610 620 630 640 650 660; do xdotool mousemove $x 430; sleep 0.1; done; \
                sleep 0.3; xdotool mouseup 1; sleep 1; kill %1; wait";
    // Blocking is fine here: the observer is not read meanwhile, and the
    // relay holds what it has not sent (the test reads it afterwards).
    let window = under_xvfb(&job, "", drag);
    assert!(
        window.status.success(),
        "{}",
        String::from_utf8_lossy(&window.stderr)
    );

    // A horizontal drag is a pure turn about the up vector, to the left
    // for a drag to the right: at most 60 points, -0.6 rad (egui may keep the
    // first few points to tell a drag from a click).
    let c = first.view.camera;
    let (target, up) = (
        DVec3::from_array(c.target),
        DVec3::from_array(c.up).normalize(),
    );
    let start_offset = DVec3::from_array(c.eye) - target;
    let turn_of = |eye: [f64; 3]| {
        let offset = DVec3::from_array(eye) - target;
        let (a, b) = (start_offset.reject_from(up), offset.reject_from(up));
        a.cross(b).dot(up).atan2(a.dot(b))
    };
    let deadline = Instant::now() + Duration::from_secs(90);
    let mut last = first.clone();
    let mut done_epoch = None;
    // Read until the newest view's frame is complete and nothing new comes.
    while done_epoch != Some(last.epoch) || !observer_is_idle(&mut observer, &mut last).await {
        let left = deadline.saturating_duration_since(Instant::now());
        match tokio::time::timeout(left, observer.reader.read_message()).await {
            Ok(Ok(Some(Message::FrameStart(start)))) => last = start,
            Ok(Ok(Some(Message::FrameDone(done)))) => done_epoch = Some(done.epoch),
            Ok(Ok(Some(_))) => {}
            other => panic!("no complete frame of the dragged view within 90 s: {other:?}"),
        }
    }
    assert!(last.epoch > first.epoch, "the drag sent no view change");
    let eye = DVec3::from_array(last.view.camera.eye);
    let turn = turn_of(last.view.camera.eye);
    println!("a 60-point drag turned the camera by {turn} rad");
    assert!(
        (-0.6 - 1e-12..-0.3).contains(&turn),
        "turned by {turn} rad for a 60-point drag"
    );
    assert!(
        ((eye - target).length() - start_offset.length()).abs() < 1e-12,
        "distance to the target changed"
    );
    assert!(
        ((eye - target).dot(up) - start_offset.dot(up)).abs() < 1e-12,
        "a horizontal drag tilted the camera"
    );
    assert!(job.stop().unwrap().success(), "{}", job.stderr());
}

/// True if no frame start arrives within half a second (the drag is over).
async fn observer_is_idle(
    observer: &mut viewer::client::Connection,
    last: &mut protocol::FrameStart,
) -> bool {
    loop {
        match tokio::time::timeout(Duration::from_millis(500), observer.reader.read_message()).await
        {
            Err(_) => return true,
            Ok(Ok(Some(Message::FrameStart(start)))) => {
                *last = start;
                return false;
            }
            Ok(Ok(Some(_))) => {}
            other => panic!("observer stopped: {other:?}"),
        }
    }
}

/// A wrong token: the window says what to do and does not retry (the relay
/// sees one refused hello in five seconds, where retries would make about
/// ten).
#[test]
fn the_window_does_not_retry_a_wrong_token() {
    let job = Job::start(&JobSpec::default()).unwrap();
    let output = under_xvfb(
        &job,
        "--token not-the-token",
        "$VIEWER & viewer=$!; sleep 5; kill $viewer; wait $viewer; true",
    );
    assert!(output.status.success(), "{output:?}");
    let log = job.stdout() + &job.stderr();
    assert_eq!(
        log.matches("closing connection: wrong token").count(),
        1,
        "{log}"
    );
}

/// The window resized from 800 x 600 to 1280 x 800 (xdotool, as a window
/// manager would): each size, once it settles, restarts the frame at the
/// image area's size (the observer sees the view changes), and the window
/// shows the new complete frame 1:1, the frame a headless viewer fetches.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_resized_window_restarts_the_frame_at_its_new_size_and_shows_it() {
    let mut job = Job::start(&JobSpec::default()).unwrap();
    let mut observer = viewer::client::connect(&job.address, &job.token(), Duration::from_secs(30))
        .await
        .unwrap();
    let shots = job.dir.join("shots");
    std::fs::create_dir_all(&shots).unwrap();
    let (go, stop) = (job.dir.join("go"), job.dir.join("stop"));
    let script = format!(
        "$VIEWER & viewer=$!; \
         window=$(xdotool search --sync --name '^sparsecast( |$)' | head -1); \
         xdotool windowsize $window 800 600; \
         until [ -e {go} ]; do sleep 0.1; done; xdotool windowsize $window 1280 800; \
         until [ -e {stop} ]; do sleep 0.1; done; kill $viewer; wait $viewer; true",
        go = go.display(),
        stop = stop.display()
    );
    let viewer = viewer_command(
        &job,
        // The box outline and axes would cover pixels compared below.
        &format!(
            "--hide-box-and-axes --screenshot-every-frame {}",
            shots.display()
        ),
    );
    let dir = job.dir.clone();
    let window = std::thread::spawn(move || xvfb_in(&dir, &viewer, &script));

    let deadline = Instant::now() + Duration::from_secs(90);
    let mut next_start = async |what: &str| loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match tokio::time::timeout(left, observer.reader.read_message()).await {
            Ok(Ok(Some(Message::FrameStart(start)))) => return start,
            Ok(Ok(Some(_))) => {}
            other => panic!("no frame start {what} within 90 s: {other:?}"),
        }
    };
    let first = next_start("at all").await;
    let small = loop {
        let start = next_start("for the 800 x 600 window").await;
        if start.view.width <= 800 && start.view.width != first.view.width {
            break start;
        }
    };
    std::fs::write(&go, "").unwrap();
    let large = loop {
        let start = next_start("for the 1280 x 800 window").await;
        if start.view.width > 800 {
            break start;
        }
    };
    // The image area is the window less the panels' margins, the status
    // and the tools above it.
    println!(
        "first {}x{}, at 800x600 {}x{}, at 1280x800 {}x{}",
        first.view.width,
        first.view.height,
        small.view.width,
        small.view.height,
        large.view.width,
        large.view.height
    );
    for (start, [w, h]) in [(&small, [800, 600]), (&large, [1280, 800])] {
        let view = start.view;
        assert!(
            (w - 40..=w).contains(&view.width) && (h - 300..h).contains(&view.height),
            "{}x{} for a {w}x{h} window",
            view.width,
            view.height
        );
        assert_eq!(view.camera, first.view.camera, "a resize keeps the camera");
    }
    let shot = shots.join(format!("epoch-{}.png", large.epoch));
    while !shot.exists() {
        assert!(
            Instant::now() < deadline,
            "no screenshot of epoch {} within 90 s",
            large.epoch
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    // The screenshot line is printed once the file is written.
    tokio::time::sleep(Duration::from_millis(500)).await;
    std::fs::write(&stop, "").unwrap();
    let window = window.join().unwrap();
    let stdout = String::from_utf8_lossy(&window.stdout).into_owned();
    assert!(
        window.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&window.stderr)
    );
    let streamed_png = job.dir.join("streamed.png");
    let headless = sparsecast_tests::headless(&job, &[], &streamed_png).unwrap();
    assert!(headless.status.success(), "{headless:?}");
    assert!(job.stop().unwrap().success(), "{}", job.stderr());
    let frame = sparsecast_tests::read_png(&streamed_png).unwrap();
    assert_eq!(
        (frame.width, frame.height),
        (large.view.width, large.view.height),
        "the headless viewer fetched the resized frame"
    );
    let geometry = screenshot_geometry(&stdout, &shot);
    let [_, _, width, height, pixels_per_point] = geometry;
    assert_eq!(
        (
            (width * pixels_per_point).round(),
            (height * pixels_per_point).round()
        ),
        (frame.width as f64, frame.height as f64),
        "the frame is drawn 1:1"
    );
    // 1:1, each screen pixel is its texel (the linear filter samples at
    // texel centres): the same 8-bit values up to one step of rounding in
    // the sRGB round trip.
    let screen = sparsecast_tests::read_png(&shot).unwrap();
    let legend = legend_geometry(&stdout, &shot);
    let (worst, _) = worst_difference(&screen, geometry, &frame, legend);
    println!("worst difference {worst}; geometry {geometry:?}, legend {legend:?}");
    assert!(
        worst <= 1,
        "a pixel on screen differs by {worst} from the streamed one"
    );
}

/// `--screenshot-every-frame` with a folder not made yet: made (issue 33;
/// under a missing parent, a clear error); with a file: a clear error
/// naming it, before any window or connection.
#[test]
fn the_window_refuses_a_screenshot_folder_that_is_not_one() {
    let scratch = sparsecast_tests::Scratch::new();
    let file = scratch.path("a-file");
    std::fs::write(&file, "").unwrap();
    // A folder not there yet is made; one under a missing parent is not.
    let missing = scratch.path("missing");
    let output = Command::new("timeout")
        .args(["-k", "5", "20"])
        .arg(bin("viewer"))
        .args(["--connect", "127.0.0.1:9", "--token", "t"])
        .arg("--screenshot-every-frame")
        .arg(missing.join("shots"))
        .env_remove("DISPLAY")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("making the folder"), "{stderr}");
    assert!(!missing.exists());
    let made = scratch.path("shots");
    let _ = Command::new("timeout")
        .args(["-k", "5", "20"])
        .arg(bin("viewer"))
        .args(["--connect", "127.0.0.1:9", "--token", "t"])
        .arg("--screenshot-every-frame")
        .arg(&made)
        .env_remove("DISPLAY")
        .output()
        .unwrap();
    assert!(made.is_dir(), "--screenshot-every-frame made no folder");
    let output = Command::new("timeout")
        .args(["-k", "5", "20"])
        .arg(bin("viewer"))
        .args(["--connect", "127.0.0.1:9", "--token", "t"])
        .arg("--screenshot-every-frame")
        .arg(&file)
        .env_remove("DISPLAY")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    let said = format!("--screenshot-every-frame {}: not a folder", file.display());
    assert!(stderr.contains(&said), "{stderr}");
}

/// "Save view" in the real window (Ctrl+S, pressed with xdotool) of a job
/// on a volume scene, then `render-node render --scene` of the saved file
/// on this machine: its PNG is the frame the job streamed (the headless
/// viewer's), pixel for pixel at the same size. The saved file names the
/// data as the ranks resolved them and every field of the view and the
/// rendering, so nothing is derived again.
#[test]
fn a_view_saved_in_the_window_renders_offline_to_the_frame_it_showed() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/blobs-volume.toml");
    let mut job = Job::start(&JobSpec {
        relay_args: &["--scene", scene],
        ..JobSpec::default()
    })
    .unwrap();
    // The streamed frame, complete; the window then gets it at once.
    let streamed_png = job.dir.join("streamed.png");
    let headless = sparsecast_tests::headless(&job, &[], &streamed_png).unwrap();
    assert!(
        headless.status.success(),
        "{}",
        String::from_utf8_lossy(&headless.stdout)
    );
    // Pointer into the window (keys go to the window under it without a
    // window manager), Ctrl+S, then close.
    let script = format!(
        "cd {} && $VIEWER & sleep 4; xdotool mousemove 300 400; sleep 0.3; \
         xdotool search --name sparsecast windowfocus; sleep 0.3; \
         xdotool key ctrl+s; sleep 1.5; kill %1; wait",
        job.dir.display()
    );
    // The frame the headless viewer got, at the scene's size.
    let window = under_xvfb(&job, "--keep-frame-size", &script);
    let stdout = String::from_utf8_lossy(&window.stdout).into_owned();
    let saved = stdout
        .lines()
        .find_map(|line| line.strip_prefix("saved view "))
        .unwrap_or_else(|| {
            panic!(
                "the window saved no view: {stdout}\n{}",
                String::from_utf8_lossy(&window.stderr)
            )
        });
    let saved = job.dir.join(saved);
    let name = saved.file_name().unwrap().to_string_lossy().into_owned();
    assert!(
        name.starts_with("sparsecast-blobs-") && name.ends_with(".toml"),
        "{name}"
    );
    let text = std::fs::read_to_string(&saved).unwrap();
    assert!(
        text.contains("function = \"blobs\"") && text.contains("mode = \"volume\""),
        "{text}"
    );
    assert!(job.stop().unwrap().success(), "{}", job.stderr());

    let rendered_png = job.dir.join("rendered.png");
    let render = Command::new("timeout")
        .args(["-k", "5", "120"])
        .arg(bin("render-node"))
        .args(["render", "--threads", "2", "--scene"])
        .arg(&saved)
        .arg("--output")
        .arg(&rendered_png)
        .output()
        .unwrap();
    assert!(
        render.status.success(),
        "render-node render --scene {}: {}",
        saved.display(),
        String::from_utf8_lossy(&render.stderr)
    );
    let rendered = sparsecast_tests::read_png(&rendered_png).unwrap();
    let streamed = sparsecast_tests::read_png(&streamed_png).unwrap();
    assert_eq!(
        (rendered.width, rendered.height),
        (streamed.width, streamed.height)
    );
    let differing = rendered
        .rgba
        .chunks(4)
        .zip(streamed.rgba.chunks(4))
        .filter(|(a, b)| a != b)
        .count();
    assert_eq!(
        differing, 0,
        "{differing} pixels of the offline render differ from the streamed frame"
    );
}

/// The slice player in the real window (`--play`: Play on the first
/// sliced axis once the first frame is on screen) of a job on a
/// space-time scene whose time slice starts at 0, the window shrunk to
/// its smallest size (smaller frames): it reaches all 16 steps, 0 to 1,
/// each left only once its frame was complete on screen, then stops and
/// closes the window. (It used to stay at "step 2 of 16": the panel's
/// slider rounded 1/15 to 6 decimals and sent that as a change of its
/// own.)
#[test]
fn the_slice_player_reaches_its_16_steps_in_the_window_each_frame_complete() {
    let scratch = sparsecast_tests::Scratch::new();
    let original = include_str!("../../scenes/space-time.toml");
    let text = original.replace("\nlevel = 8\n", "\nlevel = 5\n").replace(
        "reduction = [\"x\", \"y\", \"z\", 0.25]",
        "reduction = [\"x\", \"y\", \"z\", 0.0]",
    );
    assert!(
        text.contains("level = 5") && text.contains("0.0]"),
        "{text}"
    );
    let scene = scratch.path("space-time-0.toml");
    std::fs::write(&scene, text).unwrap();
    let scene = scene.to_str().unwrap();
    let job = Job::start(&JobSpec {
        render_ranks: 2,
        relay_args: &["--scene", scene],
        ..JobSpec::default()
    })
    .unwrap();
    let script = "$VIEWER & window=$(xdotool search --sync --name '^sparsecast( |$)' | head -1); \
                  xdotool windowsize $window 720 480; wait %1";
    let window = under_xvfb(&job, "--play", script);
    let stdout = String::from_utf8_lossy(&window.stdout).into_owned();
    let context = || format!("{stdout}\n{}", String::from_utf8_lossy(&window.stderr));
    let steps: Vec<&str> = stdout
        .lines()
        .filter(|line| line.starts_with("slice player: step "))
        .collect();
    assert_eq!(steps.len(), 16, "{}", context());
    for (k, line) in steps.iter().enumerate() {
        let value = k as f64 / 15.0;
        let head = format!(
            "slice player: step {} of 16 (axis 3 at {value}) shown,",
            k + 1
        );
        assert!(
            line.starts_with(&head),
            "{line:?} is not {head:?}: {}",
            context()
        );
        assert!(
            line.ends_with("100.0 % of the frame, complete: true"),
            "{line}"
        );
    }
    assert!(stdout.contains("slice player: stopped"), "{}", context());
    assert!(window.status.success(), "{}", context());
}

/// A float NIfTI of a field of both signs, as a statistical map is: a
/// positive blob and a negative one side by side (left and right of the
/// front view), values about -8 to 8 on a zero background.
fn signed_nifti(path: &std::path::Path) {
    let dims = [24usize, 20, 16];
    let mut data = Vec::new();
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let blob = |ci: f64, sign: f64| {
                    let (x, y, z) = (i as f64 - ci, j as f64 - 10.0, k as f64 - 8.0);
                    sign * 8.0 * (-(x * x + y * y + z * z) / 12.0).exp()
                };
                let value = blob(6.0, 1.0) + blob(17.0, -1.0);
                data.extend((value as f32).to_le_bytes());
            }
        }
    }
    let sform = [
        [2.0, 0.0, 0.0, -24.0],
        [0.0, 2.0, 0.0, -20.0],
        [0.0, 0.0, 2.0, -16.0],
    ];
    let dims = dims.map(|d| d as i16);
    std::fs::write(path, sparsecast_tests::nifti1(dims, 16, 32, sform, &data)).unwrap();
}

/// Issue 33: a field of both signs opened in the real window shows both,
/// in every mode, with the defaults alone (`viewer --open F --mode M`):
/// X-ray and MIP through cool-to-warm centred on 0, volume rendering's
/// two-sided transfer function, iso-surfaces at plus and minus Otsu's
/// threshold. Counted in the image, outside the legend (which shows both
/// colours whatever the image does): warm pixels (red well above blue)
/// and cool ones (blue well above red), each at least 1 % of it.
#[test]
fn a_signed_field_in_the_window_shows_both_signs_in_every_mode() {
    let _alone = sparsecast_tests::one_job_at_a_time();
    let scratch = sparsecast_tests::Scratch::new();
    let nifti = scratch.path("signed.nii");
    signed_nifti(&nifti);
    std::fs::create_dir_all(scratch.path("cache")).unwrap();
    for mode in ["xray", "mip", "volume", "iso"] {
        let shot = scratch.path(&format!("signed-{mode}.png"));
        let viewer = format!(
            "{} --open {} --mode {mode} --hide-box-and-axes --screenshot-when-done {}",
            bin("viewer").display(),
            nifti.display(),
            shot.display()
        );
        let script = format!("XDG_CACHE_HOME={} $VIEWER", scratch.path("cache").display());
        let output = xvfb_in(&scratch.path(""), &viewer, &script);
        let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
        assert!(
            output.status.success(),
            "{mode}: {stdout}\n{}",
            String::from_utf8_lossy(&output.stderr)
        );
        let [x, y, width, height, ppp] = screenshot_geometry(&stdout, &shot);
        let [lx, ly, lw, lh] = legend_geometry(&stdout, &shot);
        let screen = sparsecast_tests::read_png(&shot).unwrap();
        let (mut warm, mut cool, mut all) = (0, 0, 0);
        for py in (y * ppp) as u32..((y + height) * ppp) as u32 {
            for px in (x * ppp) as u32..((x + width) * ppp) as u32 {
                let (qx, qy) = (px as f64 / ppp, py as f64 / ppp);
                if (lx..=lx + lw).contains(&qx) && (ly..=ly + lh).contains(&qy) {
                    continue;
                }
                let i = ((py * screen.width + px) * 4) as usize;
                let (r, b) = (screen.rgba[i] as i32, screen.rgba[i + 2] as i32);
                all += 1;
                warm += (r > b + 40) as u32;
                cool += (b > r + 40) as u32;
            }
        }
        let (warm, cool) = (warm as f64 / all as f64, cool as f64 / all as f64);
        println!(
            "{mode}: {:.1} % warm, {:.1} % cool",
            100.0 * warm,
            100.0 * cool
        );
        assert!(
            warm > 0.01 && cool > 0.01,
            "{mode}: {:.2} % warm, {:.2} % cool pixels: both signs must show",
            100.0 * warm,
            100.0 * cool
        );
    }
}
