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
    let viewer = format!(
        "{} --connect {} --token-file {} {viewer_flags}",
        bin("viewer").display(),
        job.address,
        job.token_file.display()
    );
    xvfb_in(&job.dir, &viewer, script)
}

/// Runs `script` under `xvfb-run` with `$VIEWER` set to `viewer`, with
/// its runtime folder in `dir`, bounded by `timeout -k`.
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
            "-screen 0 760x700x24",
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

#[test]
fn the_viewer_window_shows_the_default_scene_to_completion() {
    let mut job = Job::start(&JobSpec::default()).unwrap();
    let stdout = window_until_it_closes(&job, "--exit-when-done");
    assert!(stdout.contains("frame complete: 65536 pixels"), "{stdout}");
    assert!(job.stop().unwrap().success(), "{}", job.stderr());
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

/// Where the colour legend covers the image, in points (x, y, width,
/// height), from the viewer's "legend at X Y size W H points" line.
fn legend_geometry(stdout: &str) -> [f64; 4] {
    let numbers: Vec<f64> = stdout
        .lines()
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
/// frame the headless viewer receives from the same job: every frame pixel,
/// sampled at its centre on screen, is the streamed pixel.
#[test]
fn the_window_shows_exactly_the_streamed_frame() {
    let mut job = Job::start(&JobSpec::default()).unwrap();
    let shot = job.dir.join("shot.png");
    let stdout =
        window_until_it_closes(&job, &format!("--screenshot-when-done {}", shot.display()));
    let [x, y, width, height, pixels_per_point] = screenshot_geometry(&stdout, &shot);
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
    // The colour legend is drawn over the image's corner by the window:
    // those pixels are the legend's, and must differ somewhere.
    let [lx, ly, lw, lh] = legend_geometry(&stdout);
    let under_legend = |sx: f64, sy: f64| {
        let (px, py) = (sx / pixels_per_point, sy / pixels_per_point);
        (lx..=lx + lw).contains(&px) && (ly..=ly + lh).contains(&py)
    };
    let (mut worst, mut legend_differs) = (0u8, false);
    for v in 0..frame.height {
        for u in 0..frame.width {
            let sx = (x + (u as f64 + 0.5) * width / frame.width as f64) * pixels_per_point;
            let sy = (y + (v as f64 + 0.5) * height / frame.height as f64) * pixels_per_point;
            fn at(image: &sparsecast_tests::Image, px: u32, py: u32) -> &[u8] {
                let i = ((py * image.width + px) * 4) as usize;
                &image.rgba[i..i + 3]
            }
            let on_screen = at(&screen, sx as u32, sy as u32);
            let streamed = at(&frame, u, v);
            let off = on_screen
                .iter()
                .zip(streamed)
                .map(|(a, b)| a.abs_diff(*b))
                .max()
                .unwrap();
            if under_legend(sx, sy) {
                legend_differs |= off > 1;
            } else {
                worst = worst.max(off);
            }
        }
    }
    assert!(
        legend_differs,
        "the legend at {lx} {ly} size {lw} {lh} is not drawn"
    );
    println!("worst difference {worst}; image at {x} {y} size {width} {height}, {pixels_per_point} px/pt; screenshot {}x{}", screen.width, screen.height);
    // The texture is sampled nearest, at texel centres: the same 8-bit
    // values, up to one step of rounding in the sRGB round trip.
    assert!(
        worst <= 1,
        "a pixel on screen differs by {worst} from the streamed one"
    );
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
    // Press in the image (the window's top-left is the screen's), drag 60
    // points to the right in steps, release; pauses let the window see the
    // pointer at rest before and after the press, as a person's hand would.
    let drag =
        "$VIEWER & sleep 3; xdotool mousemove 300 300; sleep 0.3; xdotool mousedown 1; sleep 0.3; \
                for x in 310 320 330 340 350 360; do xdotool mousemove $x 300; sleep 0.1; done; \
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
