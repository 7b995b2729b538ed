//! `viewer`: watch a sparsecast relay's frames refine, in a window or headless.

use anyhow::{bail, Context, Result};
use clap::Parser;
use std::path::PathBuf;
use std::time::Duration;
use viewer::headless::{self, Until};

#[derive(Parser, Debug)]
#[command(
    version,
    about = "The sparsecast viewer: connects to a relay and shows the image refining"
)]
struct Args {
    /// Relay address: host:port (usually a loopback port or an ssh tunnel),
    /// or unix:PATH for the relay's Unix socket.
    #[arg(long, required_unless_present = "open", conflicts_with = "open")]
    connect: Option<String>,
    /// Instead of --connect: start the job on this machine for DATA and
    /// connect to it; closing the window ends the job. DATA is a grid file
    /// (.sgrid), an SG++ pair (grid file and coefficient file), a
    /// Tasmanian grid file, an NRRD or NIfTI (.nii, .nii.gz) volume, or a raw volume (with --dims
    /// and --type). No scene file: the view and shading come from the data.
    #[arg(long, num_args = 1..=2, value_name = "DATA")]
    open: Vec<PathBuf>,
    /// With --open: how many times a job that dies is started again (the
    /// window then shows the same view and settings again).
    #[arg(long, default_value_t = 2, requires = "open")]
    restarts: u32,
    /// The state of the job behind --connect, as a launcher writes it
    /// (deploy/ssh/sparsecast-remote): the viewer follows its restarts,
    /// re-reading --token-file, and says when it ended; "Start the job
    /// again" asks the launcher through FILE.restart.
    #[arg(
        long,
        value_name = "FILE",
        requires = "token_file",
        conflicts_with = "open"
    )]
    job_state: Option<PathBuf>,
    /// Exit (ending a job --open started) when standard input ends: a
    /// launcher holds the other end of a pipe, so the viewer goes with it
    /// even if it is killed outright (scripts/demo.sh).
    #[arg(long)]
    exit_with_stdin: bool,
    /// With --open: render ranks to start.
    #[arg(long, default_value_t = 2, requires = "open", value_parser = clap::value_parser!(u32).range(1..=256))]
    ranks: u32,
    /// With --open, a raw volume: its size, e.g. 256,256,128.
    #[arg(long, requires = "open")]
    dims: Option<String>,
    /// With --open, a raw volume: its sample type (u8, i8, u16, i16, u32,
    /// i32, f32, f64).
    #[arg(long = "type", requires = "open", value_name = "TYPE")]
    sample_type: Option<String>,
    /// With --open, a raw volume: big-endian samples (default little).
    #[arg(long, requires = "open")]
    big_endian: bool,
    /// With --open, an NRRD or NIfTI volume: convert it to a sparse grid (`sgrid
    /// prepare`) instead of rendering its voxels as they are.
    #[arg(long, requires = "open")]
    as_sparse_grid: bool,
    /// The relay's token (or set SPARSECAST_TOKEN, or use --token-file).
    #[arg(long)]
    token: Option<String>,
    /// File holding the relay's token (the relay writes one, mode 0600).
    #[arg(long)]
    token_file: Option<PathBuf>,
    /// No window: wait for the frame and write it to the -o files.
    #[arg(long)]
    headless: bool,
    /// Headless: a JSON view to ask for first.
    #[arg(long)]
    view: Option<PathBuf>,
    /// Headless: a JSON rendering (shading, tolerance and display_tolerance,
    /// as `protocol::Rendering`; display_tolerance may be left out: 0.5) to
    /// ask for first.
    #[arg(long)]
    rendering: Option<PathBuf>,
    /// Headless: ask for the float pixel format, so that EXR outputs hold
    /// the renderer's floats (colours, or raw X-ray/MIP values) exactly.
    #[arg(long, conflicts_with = "values")]
    float: bool,
    /// Headless: ask for X-ray and MIP pixels as values (4 bytes a pixel)
    /// and map them to colour here, as the window does: the PNG is the
    /// same, and an EXR holds the values.
    #[arg(long)]
    values: bool,
    /// Headless: `done` or a percentage of pixels to wait for. A frame
    /// written before it is complete has the pixels not yet received filled
    /// as the window's preview fills them, unless --received-only.
    #[arg(long, default_value = "done")]
    until: Until,
    /// Headless, with --until PERCENT: write only the pixels received, the
    /// others transparent black, rather than the preview-filled picture.
    #[arg(long, requires = "headless")]
    received_only: bool,
    /// Headless: output image, .png or .exr (repeatable).
    #[arg(short = 'o', long = "output")]
    outputs: Vec<PathBuf>,
    /// Replace output files that exist (-o, --screenshot-when-done,
    /// --screenshot-every-frame's epoch-N.png); without it they are
    /// refused before anything starts.
    #[arg(long)]
    force: bool,
    /// Headless: give up when no complete frame came within this many
    /// seconds, however much the relay sends meanwhile.
    #[arg(long, default_value_t = 120.0)]
    timeout: f64,
    /// The largest frame this viewer takes, in pixels (4 bytes each, 20
    /// with floats, plus the pixel order, 4): a relay's frame start of
    /// more is refused by name before anything is allocated. The default
    /// is the relay's own default budget, 4096².
    #[arg(long, default_value_t = viewer::viewport::MAX_PIXELS, value_parser = clap::value_parser!(u64).range(1..=u64::from(protocol::View::MAX_SIDE).pow(2)))]
    max_pixels: u64,
    /// Measure instead: send this many view changes and print the time from
    /// each to the first pixel of its frame (median, p99, max).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    latency: Option<u32>,
    /// With --latency: what each change moves, the camera or (data of more
    /// than three axes) the first sliced axis.
    #[arg(long, value_enum, default_value = "camera", requires = "latency")]
    latency_of: viewer::latency::Change,
    /// Headless: read at most this many bytes per second, like a client on
    /// a slow link (for tests and benchmarks of the relay).
    #[arg(long, value_parser = positive_rate)]
    max_read_rate: Option<f64>,
    /// Window: close once a frame is complete.
    #[arg(long)]
    exit_when_done: bool,
    /// Window, data of more than three axes: once the first frame is on
    /// screen, play the first sliced (or integrated) axis from its value
    /// to 1, print each step once its frame is on screen, and close when
    /// the player stops.
    #[arg(long)]
    play: bool,
    /// Window: once a frame is complete and shown, save a screenshot of the
    /// window to this PNG, print where the image is in it, and close.
    #[arg(long)]
    screenshot_when_done: Option<PathBuf>,
    /// Window: once each frame is complete and shown, save a screenshot of
    /// the window as DIR/epoch-N.png, print where the image is in it, and
    /// go on.
    #[arg(long, value_name = "DIR")]
    screenshot_every_frame: Option<PathBuf>,
    /// Window: start with the world box's outline and the axes hidden
    /// (the toolbar's "box & axes" shows them).
    #[arg(long)]
    hide_box_and_axes: bool,
    /// Window: keep the frame size the job starts with (the scene's), the
    /// image scaled to fit, rather than render at the image area's size
    /// (the settings panel's "image size follows the window").
    #[arg(long)]
    keep_frame_size: bool,
    /// Window: show this mode (xray, mip, volume, iso) from the first frame
    /// on, with the data's fitted settings for it, as its button would.
    #[arg(long, value_name = "MODE")]
    mode: Option<protocol::rendering::Mode>,
}

fn main() {
    if let Err(error) = run(Args::parse()) {
        // A tool's refusal was shown in its own words, once.
        if error.is::<viewer::local_job::ToolFailed>() {
            std::process::exit(1);
        }
        // Relay-sent text may be in it: bounded, no control characters.
        eprintln!("viewer: {}", viewer::printable(&format!("{error:#}")));
        std::process::exit(1);
    }
}

/// The job `--open` started, for the signal handler and the panic hook.
static JOB: std::sync::OnceLock<viewer::local_job::JobStopper> = std::sync::OnceLock::new();

/// With `--open`, the viewer owns its job: SIGINT, SIGTERM and SIGHUP end
/// it cleanly before the viewer exits (even where the shell that started
/// the viewer left SIGINT ignored), and so does a panic (a window torn
/// down under the viewer); a SIGKILL leaves it to the relay's watch.
fn own_the_job() -> Result<()> {
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        default_hook(info);
        if let Some(job) = JOB.get() {
            eprintln!("viewer: ending the job it started");
            job.stop_unless_busy();
        }
    }));
    use tokio::signal::unix::{signal, SignalKind};
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let (interrupt, terminate, hang_up) = (
        SignalKind::interrupt(),
        SignalKind::terminate(),
        SignalKind::hangup(),
    );
    let mut streams = {
        let _entered = runtime.enter();
        [signal(interrupt)?, signal(terminate)?, signal(hang_up)?]
    };
    std::thread::Builder::new()
        .name("viewer-signals".into())
        .spawn(move || {
            let [i, t, h] = &mut streams;
            let (kind, name) = runtime.block_on(async {
                tokio::select! {
                    _ = i.recv() => (interrupt, "SIGINT"),
                    _ = t.recv() => (terminate, "SIGTERM"),
                    _ = h.recv() => (hang_up, "SIGHUP"),
                }
            });
            eprintln!("viewer: {name}: ending the job");
            if let Some(job) = JOB.get() {
                job.stop();
            }
            std::process::exit(128 + kind.as_raw_value());
        })?;
    Ok(())
}

/// `--exit-with-stdin`: reads standard input to its end on a thread of
/// its own, then ends the job (if any) and the viewer.
fn exit_with_stdin() -> Result<()> {
    std::thread::Builder::new()
        .name("viewer-stdin".into())
        .spawn(|| {
            let mut buffer = [0u8; 512];
            let mut stdin = std::io::stdin().lock();
            while std::io::Read::read(&mut stdin, &mut buffer).is_ok_and(|n| n > 0) {}
            eprintln!("viewer: standard input ended: exiting");
            if let Some(job) = JOB.get() {
                job.stop();
            }
            std::process::exit(0);
        })?;
    Ok(())
}

fn run(mut args: Args) -> Result<()> {
    check_outputs(&args)?;
    if args.exit_with_stdin {
        exit_with_stdin()?;
    }
    // Kept until the window closes or the frame is written: dropping it
    // ends the job.
    // The window opens at once and says what the job is waiting for; the
    // headless client and the latency probe need the relay first.
    let window = !args.headless && args.latency.is_none();
    let job = match args.open.is_empty() {
        true => None,
        false if window => {
            own_the_job()?;
            let job = viewer::local_job::OwnedJob::start_in_background(&open_options(&args))?;
            let _ = JOB.set(job.stopper());
            // Placeholders: the network thread takes the job's relay.
            args.connect = Some("(starting)".into());
            args.token = Some(String::new());
            Some(job)
        }
        false => {
            own_the_job()?;
            let job = viewer::local_job::OwnedJob::start(&open_options(&args))?;
            let _ = JOB.set(job.stopper());
            let endpoint = job.endpoint().context("the job ended as it started")?;
            args.connect = Some(endpoint.address);
            args.token = Some(endpoint.token);
            Some(job)
        }
    };
    let connect = args
        .connect
        .clone()
        .expect("clap requires --connect or --open");
    let (job_watch, restart_job) = match (&job, &args.job_state) {
        (Some(job), _) => (Some(job.watch()), Some(job.restarter())),
        (None, Some(file)) => {
            let token_file = args.token_file.as_deref().expect("clap requires it");
            let (watch, restarter) = viewer::remote_job::watch(file, &connect, token_file)?;
            (Some(watch), Some(restarter))
        }
        (None, None) => (None, None),
    };
    let token = viewer::resolve_token(args.token, args.token_file.as_deref())?;
    if let Some(rounds) = args.latency {
        let latencies = viewer::latency::measure(
            &connect,
            &token,
            rounds,
            args.latency_of,
            Duration::from_secs(30),
        )?;
        let (median, p99, max) = viewer::latency::summary(&latencies);
        let what = match args.latency_of {
            viewer::latency::Change::Camera => "view",
            viewer::latency::Change::Slice => "slice",
        };
        viewer::say!(
            "{what} change to first pixel over {rounds} changes: median {:.2} ms, p99 {:.2} ms, max {:.2} ms",
            median.as_secs_f64() * 1e3,
            p99.as_secs_f64() * 1e3,
            max.as_secs_f64() * 1e3
        );
        return Ok(());
    }
    if !args.headless {
        viewer::window_gone::exit_when_destroyed(|| {
            if let Some(job) = JOB.get() {
                job.stop_unless_busy();
            }
        });
        return viewer::app::run(viewer::app::Options {
            address: connect.clone(),
            token,
            exit_when_done: args.exit_when_done,
            play: args.play,
            screenshot_when_done: args.screenshot_when_done,
            screenshot_every_frame: args.screenshot_every_frame,
            box_and_axes: !args.hide_box_and_axes,
            follow_the_window: !args.keep_frame_size,
            mode: args.mode,
            job: job_watch,
            restart_job,
            max_pixels: args.max_pixels,
            force: args.force,
            opened: args.open.clone(),
        });
    }
    if args.outputs.is_empty() {
        bail!("--headless needs at least one -o OUT.png or -o OUT.exr");
    }
    // A week at most: a deadline must stay representable as an Instant.
    const MAX_TIMEOUT: f64 = 7.0 * 24.0 * 3600.0;
    if !(args.timeout > 0.0 && args.timeout <= MAX_TIMEOUT) {
        bail!(
            "--timeout must be a positive number of seconds up to {MAX_TIMEOUT} (a week), got {}",
            args.timeout
        );
    }
    let view = args
        .view
        .as_deref()
        .map(|path| read_json("view", path, protocol::View::validate))
        .transpose()?;
    let rendering = args
        .rendering
        .as_deref()
        .map(|path| read_json("rendering", path, check_rendering))
        .transpose()?;
    headless::run(&headless::Options {
        address: connect.clone(),
        token,
        view,
        rendering,
        float: args.float,
        values: args.values,
        until: args.until,
        received_only: args.received_only,
        outputs: args.outputs,
        force: args.force,
        timeout: Duration::from_secs_f64(args.timeout),
        max_pixels: args.max_pixels,
        max_read_rate: args.max_read_rate,
        job: job_watch,
    })?;
    Ok(())
}

/// Refuses output files the viewer cannot write before anything starts
/// (rather than after the frame has rendered).
fn check_outputs(args: &Args) -> Result<()> {
    if !args.outputs.is_empty() && !args.headless {
        bail!("-o writes the frame headless: add --headless (a window saves with --screenshot-when-done)");
    }
    if let Some(folder) = &args.screenshot_every_frame {
        // A folder that does not exist yet is made (its parent must).
        if !folder.exists() {
            std::fs::create_dir(folder).with_context(|| {
                format!(
                    "--screenshot-every-frame {}: making the folder",
                    folder.display()
                )
            })?;
        }
        if !folder.is_dir() {
            bail!(
                "--screenshot-every-frame {}: not a folder (the window writes epoch-N.png files into one)",
                folder.display()
            );
        }
        if !args.force {
            if let Some(old) = earlier_screenshot(folder)? {
                bail!(
                    "--screenshot-every-frame {}: it holds {old} already, which a new epoch-N.png would replace: pick an empty folder, or add --force",
                    folder.display()
                );
            }
        }
    }
    let outputs = args.outputs.iter().map(|p| ("-o", p));
    let screenshot = args.screenshot_when_done.iter();
    for (option, path) in outputs.chain(screenshot.map(|p| ("--screenshot-when-done", p))) {
        if !args.force && path.symlink_metadata().is_ok() {
            bail!(
                "{option} {}: the file exists; not replaced without --force",
                path.display()
            );
        }
    }
    for path in &args.outputs {
        let extension = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        if !matches!(extension.as_deref(), Some("png" | "exr")) {
            bail!(
                "-o {}: the viewer writes .png or .exr files",
                path.display()
            );
        }
    }
    Ok(())
}

/// The first `epoch-N.png` in `folder`, if it holds one.
fn earlier_screenshot(folder: &std::path::Path) -> Result<Option<String>> {
    let entries =
        std::fs::read_dir(folder).with_context(|| format!("reading {}", folder.display()))?;
    for entry in entries {
        let name = entry?.file_name().to_string_lossy().into_owned();
        if name.starts_with("epoch-") && name.ends_with(".png") {
            return Ok(Some(name));
        }
    }
    Ok(None)
}

/// What `--open` passes on to the local job.
fn open_options(args: &Args) -> viewer::local_job::OpenOptions {
    let mut prepare_args = Vec::new();
    if let Some(dims) = &args.dims {
        prepare_args.extend(["--dims".to_string(), dims.clone()]);
    }
    if let Some(sample_type) = &args.sample_type {
        prepare_args.extend(["--type".to_string(), sample_type.clone()]);
    }
    if args.big_endian {
        prepare_args.push("--big-endian".into());
    }
    viewer::local_job::OpenOptions {
        data: args.open.clone(),
        prepare_args,
        as_sparse_grid: args.as_sparse_grid,
        ranks: args.ranks,
        restarts: args.restarts,
    }
}

/// Reads a JSON `what` file and checks it with `validate`; errors name the
/// file and the field.
fn read_json<T: serde::de::DeserializeOwned>(
    what: &str,
    path: &std::path::Path,
    validate: impl Fn(&T) -> Result<(), String>,
) -> Result<T> {
    let text = protocol::small_file::read(path, protocol::small_file::MAX_SCENE_FILE_BYTES)
        .with_context(|| format!("reading {what} {}", path.display()))?;
    let value: T = serde_json::from_slice(&text)
        .with_context(|| format!("invalid {what} file {}", path.display()))?;
    validate(&value).map_err(|e| anyhow::anyhow!("invalid {what} file {}: {e}", path.display()))?;
    Ok(value)
}

/// `Rendering::validate`, and a reduction must be one of its own length:
/// x, y and z once each, slices in [0, 1]. Whether its length is the data's
/// only the relay knows (it refuses a change that does not fit).
fn check_rendering(rendering: &protocol::Rendering) -> Result<(), String> {
    let axes = rendering.reduction.as_ref().map_or(3, |r| r.axes.len());
    rendering.validate_for(axes)
}

fn positive_rate(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(rate) if rate > 0.0 && rate.is_finite() => Ok(rate),
        _ => Err(format!(
            "expected a positive number of bytes per second, got {text:?}"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `--rendering` files: one written before `display_tolerance` existed
    /// still reads (half a step), one with it keeps it, a bad one is
    /// refused naming the field and the file; one with a reduction reads
    /// it.
    #[test]
    fn rendering_files_with_and_without_display_tolerance_or_a_reduction_read() {
        let dir = std::env::temp_dir().join(format!("viewer-rendering-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let read = |name: &str, text: &str| {
            let path = dir.join(name);
            std::fs::write(&path, text).unwrap();
            read_json("rendering", &path, check_rendering)
        };
        let shading = r#""shading": {"mode": "mip", "step": 0.01, "exposure": 2.0}"#;
        let old = read("old.json", &format!(r#"{{{shading}, "tolerance": 0.001}}"#)).unwrap();
        assert_eq!(
            old.display_tolerance,
            protocol::rendering::DEFAULT_DISPLAY_TOLERANCE
        );
        assert_eq!(old.tolerance, 0.001);
        let exact = read(
            "exact.json",
            &format!(r#"{{{shading}, "tolerance": 0, "display_tolerance": 0}}"#),
        )
        .unwrap();
        assert_eq!(exact.display_tolerance, 0.0);
        let coarse = read(
            "coarse.json",
            &format!(r#"{{{shading}, "tolerance": 0, "display_tolerance": 4}}"#),
        )
        .unwrap();
        assert_eq!(coarse.display_tolerance, 4.0);
        let bad = read(
            "bad.json",
            &format!(r#"{{{shading}, "tolerance": 0, "display_tolerance": -1}}"#),
        )
        .unwrap_err();
        let bad = format!("{bad:#}");
        assert!(
            bad.contains("display_tolerance") && bad.contains("bad.json"),
            "{bad}"
        );
        let typo = read(
            "typo.json",
            &format!(r#"{{{shading}, "tolerance": 0, "display_tolerence": 1}}"#),
        )
        .unwrap_err();
        assert!(
            format!("{typo:#}").contains("display_tolerence"),
            "{typo:#}"
        );
        // Of data of more than three axes: the reduction reads, and a bad
        // one is refused naming the field.
        let reduced = read(
            "reduced.json",
            &format!(
                r#"{{{shading}, "tolerance": 0, "reduction": ["x","y","z",0.25,"marginal"]}}"#
            ),
        )
        .unwrap();
        let reduction = reduced.reduction.expect("a reduction");
        assert_eq!(reduction.describe(), "x y z 0.250 ∫");
        for (name, reduction, words) in [
            ("unknown.json", r#"["x","y","w"]"#, "unknown.json"),
            ("twice.json", r#"["x","x","z",0.5]"#, "both the volume's x"),
        ] {
            let text = format!(r#"{{{shading}, "tolerance": 0, "reduction": {reduction}}}"#);
            let error = format!("{:#}", read(name, &text).unwrap_err());
            assert!(error.contains(words) && error.contains(name), "{error}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
