//! `render-node`: one render rank of a sparsecast MPI job. Start it with the
//! relay as rank 0: `mpirun -n 1 relay : -n N render-node`.

use anyhow::{bail, Context, Result};
use clap::Parser;
use protocol::order::{PixelOrder, Selector};
use protocol::View;
use render_node::balance_report;
use render_node::order_report::{self, Assignment};
use render_node::{rank, scene::Scene};
use std::time::Duration;

#[derive(Parser, Debug)]
#[command(
    version,
    about = "A render rank of a sparsecast MPI job (the relay is rank 0), and tools that need no MPI",
    args_conflicts_with_subcommands = true
)]
struct Args {
    #[command(subcommand)]
    command: Option<Tool>,
    /// Send a frame's first batch once it holds this many pixels (each later
    /// one may hold twice as many as the one before, up to 16 times this).
    #[arg(long, default_value_t = 256, value_parser = clap::value_parser!(u32).range(1..=65536))]
    batch_pixels: u32,
    /// Send a batch once its oldest pixel is this many milliseconds old.
    #[arg(long, default_value_t = 20)]
    batch_ms: u64,
    /// Test hook: panic after rendering this many rays.
    #[arg(long, hide = true)]
    panic_after_rays: Option<u64>,
    /// Benchmark hook: send a constant pixel per ray without tracing it
    /// (`scripts/bench-ingest.sh`, the relay's ingest rate).
    #[arg(long, hide = true)]
    flood: bool,
}

/// Tools that run without MPI.
#[derive(clap::Subcommand, Debug)]
enum Tool {
    /// Show the pixel order and rank assignment of an image size and rank count.
    Order(OrderArgs),
    /// Load balance of every selection function for a range of rank counts.
    Balance(BalanceArgs),
    /// Preview quality (PSNR against the final image) after early fractions.
    Preview(PreviewArgs),
    /// X-ray speed against error: exact segments and sampling at several steps.
    Accuracy(AccuracyArgs),
    /// Render a scene on this machine, on every core, to a PNG or EXR file.
    Render(RenderArgs),
    /// Check a scene before a job starts: parse it, read its dataset and
    /// complete what it leaves out, as every render rank will; print what
    /// it renders, or the error (once, with the file name).
    Check {
        /// Scene file (TOML); none: the built-in scene, or with --dataset
        /// everything from the data.
        scene: Option<std::path::PathBuf>,
        /// A grid file to render instead of the scene's data (as `relay
        /// --dataset`).
        #[arg(long)]
        dataset: Option<std::path::PathBuf>,
    },
}

#[derive(clap::Args, Debug)]
struct RenderArgs {
    /// Scene to render (TOML; default: the built-in scene).
    #[arg(long)]
    scene: Option<std::path::PathBuf>,
    /// Output: `.png` (the display) or `.exr` (floats: raw X-ray/MIP values,
    /// composited colours otherwise).
    #[arg(short, long)]
    output: std::path::PathBuf,
    /// Replace the output if it exists (without, an existing file is
    /// never overwritten).
    #[arg(long)]
    force: bool,
    /// Worker threads (default: every core).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
    threads: Option<u32>,
    /// The largest error of a displayed 8-bit channel the renderer may
    /// make, in 8-bit steps, 0 to 255 (default: the scene's, 0.5 unless it
    /// says otherwise); 0 turns it off. The scene's data-units tolerance
    /// applies as well, whichever is stricter.
    #[arg(
        long,
        value_name = "STEPS",
        allow_negative_numbers = true,
        value_parser = parse_display_tolerance
    )]
    display_tolerance: Option<f64>,
    /// Walk every ray over the whole cube's subspace tables instead of the
    /// local (per brick) ones: the walk before local tables, to compare.
    #[arg(long)]
    global_walk: bool,
    /// Memory for nodal bricks (MiB; default 512): where a brick keeps
    /// dense detail, the walk crosses cells of its kept interpolant's
    /// nodal values instead of walking its terms. 0 turns them off; at
    /// most 1048576 (1 TiB).
    #[arg(long, value_name = "MIB", value_parser = clap::value_parser!(u64).range(0..=1 << 20))]
    nodal_budget: Option<u64>,
    /// Image width instead of the scene's; given alone, the height follows
    /// the scene's aspect (so a view saved in the viewer renders at 4096
    /// pixels wide with `--width 4096`). The vertical field of view stays.
    #[arg(long, allow_negative_numbers = true, value_parser = parse_side)]
    width: Option<u32>,
    /// Image height instead of the scene's; given alone, the width follows
    /// the scene's aspect.
    #[arg(long, allow_negative_numbers = true, value_parser = parse_side)]
    height: Option<u32>,
    /// Of data with more than three axes, the 3D volume to render instead
    /// of the scene's: one entry per axis, as JSON, e.g.
    /// '["x","y","z",0.25,"marginal"]' (x, y and z once each; a number in
    /// [0, 1] fixes the axis there; marginal integrates it).
    #[arg(long, value_name = "JSON", value_parser = parse_reduction)]
    reduction: Option<protocol::Reduction>,
}

#[derive(clap::Args, Debug)]
struct AccuracyArgs {
    /// Scene whose shading (mode, transfer function, surfaces) is measured
    /// (TOML; default: the built-in scene, X-ray).
    #[arg(long)]
    scene: Option<std::path::PathBuf>,
    /// Built-in function sampled on the grid (default: the scene's).
    #[arg(long)]
    function: Option<String>,
    /// Mode: xray, mip, volume or iso (default: the scene's; volume and
    /// iso need the scene's transfer function or surfaces).
    #[arg(long)]
    mode: Option<render_node::shading::Mode>,
    /// Grid level (default 8).
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=20))]
    level: u32,
    /// Image width and height.
    #[arg(long, default_value_t = 512, value_parser = clap::value_parser!(u32).range(1..=8192))]
    size: u32,
    /// Sample steps of the sampled method, as 1/step (e.g. 256,1024).
    #[arg(long, value_delimiter = ',', default_value = "256,1024")]
    steps: Vec<u32>,
    /// Scene tolerances for the exact method (data units), e.g. 1e-3,1e-2.
    #[arg(long, value_delimiter = ',')]
    tolerances: Vec<f64>,
    /// Render only every STRIDE-th pixel in x and y (frame times scaled up).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1024))]
    stride: u32,
}

#[derive(clap::Args, Debug)]
struct PreviewArgs {
    /// Scene to render (TOML; default: the built-in scene).
    #[arg(long)]
    scene: Option<std::path::PathBuf>,
    /// Override the scene's image width and height.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=8192))]
    size: Option<u32>,
    /// Render ranks whose progress is simulated.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    ranks: u32,
}

#[derive(clap::Args, Debug)]
struct BalanceArgs {
    #[arg(long, default_value_t = 512, value_parser = clap::value_parser!(u32).range(1..=4096))]
    width: u32,
    #[arg(long, default_value_t = 512, value_parser = clap::value_parser!(u32).range(1..=4096))]
    height: u32,
    /// Fewest render ranks.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=4096))]
    min_ranks: u32,
    /// Most render ranks.
    #[arg(long, default_value_t = 256, value_parser = clap::value_parser!(u32).range(1..=4096))]
    max_ranks: u32,
    /// Scene whose real render gives the `scene` cost map (TOML; default:
    /// the built-in scene).
    #[arg(long)]
    scene: Option<std::path::PathBuf>,
    /// Write `ranks,cost_map,selector,balance` rows to this CSV file.
    #[arg(long)]
    csv: Option<std::path::PathBuf>,
}

#[derive(clap::Args, Debug)]
struct OrderArgs {
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=16384))]
    width: u32,
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=16384))]
    height: u32,
    /// Number of render ranks.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    ranks: u32,
    /// Selection function i~: const, linear, digit_sum, tiles, two_adic or shuffled.
    #[arg(long, default_value = "shuffled", value_parser = parse_selector)]
    selector: Selector,
    /// Write `order,rank,x,y` per pixel to this CSV file.
    #[arg(long)]
    dump: Option<std::path::PathBuf>,
    /// Draw each pixel in its rank's colour to this PNG file.
    #[arg(long)]
    png: Option<std::path::PathBuf>,
}

/// A reduction as JSON, checked in itself (its length against the data
/// when the data are read).
fn parse_reduction(text: &str) -> Result<protocol::Reduction, String> {
    let reduction: protocol::Reduction = serde_json::from_str(text)
        .map_err(|e| format!("{text:?} is not a reduction (one entry per axis: \"x\", \"y\", \"z\", \"marginal\" or a number in [0, 1]): {e}"))?;
    reduction.validate(reduction.axes.len())?;
    Ok(reduction)
}

/// A display tolerance in 8-bit steps, checked as a relay checks a
/// viewer's (`Rendering::validate`): clap names the flag when it is bad.
fn parse_display_tolerance(text: &str) -> Result<f64, String> {
    let steps: f64 = text
        .parse()
        .map_err(|_| format!("{text:?} is not a number of 8-bit steps"))?;
    protocol::Rendering {
        display_tolerance: steps,
        ..Default::default()
    }
    .validate()?;
    Ok(steps)
}

/// An image side, within the protocol's limit for a view.
fn parse_side(text: &str) -> Result<u32, String> {
    match text.parse::<u32>() {
        Ok(side) if (1..=View::MAX_SIDE).contains(&side) => Ok(side),
        _ => Err(format!(
            "{text:?} is not an image side: a whole number of pixels from 1 to {}",
            View::MAX_SIDE
        )),
    }
}

/// The scene's image size with `width`/`height` put in; one alone keeps
/// the aspect (rounded, at least 1 pixel, within the protocol's limit).
fn resized(view: &View, width: Option<u32>, height: Option<u32>) -> Result<(u32, u32)> {
    let aspect = view.width as f64 / view.height as f64;
    let size = match (width, height) {
        (None, None) => (view.width, view.height),
        (Some(w), Some(h)) => (w, h),
        (Some(w), None) => (w, (w as f64 / aspect).round().max(1.0) as u32),
        (None, Some(h)) => ((h as f64 * aspect).round().max(1.0) as u32, h),
    };
    if size.0 > View::MAX_SIDE || size.1 > View::MAX_SIDE {
        bail!(
            "{}x{} keeps the scene's aspect but exceeds the largest side, {}: give both --width and --height",
            size.0,
            size.1,
            View::MAX_SIDE
        );
    }
    Ok(size)
}

fn parse_selector(name: &str) -> Result<Selector, String> {
    Selector::ALL
        .into_iter()
        .find(|s| s.name() == name)
        .ok_or_else(|| {
            let names: Vec<_> = Selector::ALL.iter().map(|s| s.name()).collect();
            format!(
                "unknown selector {name:?}: choose one of {}",
                names.join(", ")
            )
        })
}

fn order(args: &OrderArgs) -> Result<()> {
    let assignment = Assignment::new(args.width, args.height, args.ranks, args.selector);
    if let Some(path) = &args.dump {
        assignment.write_csv(path)?;
        println!("wrote {}", path.display());
    }
    if let Some(path) = &args.png {
        assignment.write_png(path)?;
        println!("wrote {}", path.display());
    }
    println!(
        "{}x{} pixels, {} ranks, selector {}: spatial evenness {:.4}",
        args.width,
        args.height,
        args.ranks,
        args.selector.name(),
        assignment.evenness()
    );
    for name in order_report::COST_MAPS {
        let cost =
            order_report::cost_map(name, args.width, args.height).expect("a listed cost map");
        println!(
            "load balance (min/max rank work), {name} cost: {:.4}",
            assignment.balance(&cost)
        );
    }
    Ok(())
}

fn render(args: &RenderArgs) -> Result<()> {
    // Checked before the (possibly long) frame, and for a dangling link too.
    if !args.force && args.output.symlink_metadata().is_ok() {
        anyhow::bail!(
            "{} exists: give another -o, or --force to replace it",
            args.output.display()
        );
    }
    let mut scene = load_scene(args.scene.as_deref())?;
    if let Some(steps) = args.display_tolerance {
        scene.display_tolerance = steps;
    }
    if let Some(reduction) = &args.reduction {
        scene.reduction = Some(reduction.clone());
    }
    (scene.view.width, scene.view.height) = resized(&scene.view, args.width, args.height)?;
    let threads = args
        .threads
        .map_or_else(render_node::render::default_threads, |t| t as usize);
    // The model is built from the scene and prepared for its rendering,
    // both tolerances included (`Scene::build_model`, `Model::prepare`).
    // Within 2^40 bytes (the flag's range): no shift can wrap.
    let nodal_budget = args.nodal_budget.map(|mib| (mib << 20) as usize);
    render_node::render::render_to_file(
        &scene,
        &args.output,
        threads,
        args.global_walk,
        nodal_budget,
    )
}

/// A scene file (a relative dataset path relative to its folder), or the
/// built-in scene; read as the relay and the render ranks read it.
fn load_scene(path: Option<&std::path::Path>) -> Result<Scene> {
    let source = match path {
        Some(path) => cluster::SceneSource::read(path)?,
        None => cluster::SceneSource::default(),
    };
    Scene::from_bytes_in(&source.text, source.folder())
        .with_context(|| format!("in {}", source.name()))
}

/// The scene a render rank makes of what the relay sent.
fn scene_of(source: &cluster::SceneSource) -> Result<Scene> {
    Scene::with_dataset(&source.text, source.folder(), source.dataset.as_deref())
        .with_context(|| format!("in {}", source.name()))
}

/// Prints what the scene renders, and last `dataset PATH` (the grid file
/// it reads, absolute) or `dataset none` (a built-in function), for
/// launchers that ship the data.
/// The tools print tables and lines for `| head` and the like: restored to
/// the default, SIGPIPE ends such a tool quietly once its reader is gone
/// (Rust ignores it, and `println!` then panics). Not for a render rank,
/// which must end through MPI.
fn quiet_on_closed_pipe() {
    // SAFETY: setting a signal's disposition to its default is sound at
    // any time; no handler runs.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn check(path: Option<&std::path::Path>, dataset: Option<&std::path::Path>) -> Result<()> {
    let mut source = match path {
        Some(path) => cluster::SceneSource::read(path)?,
        None => cluster::SceneSource::default(),
    };
    source.dataset = dataset.map(std::path::absolute).transpose()?;
    let scene = scene_of(&source)?;
    let (view, shading) = (&scene.view, &scene.shading);
    println!(
        "{}: {}; {}x{} {} ({}), world box {:?} to {:?}",
        source.name(),
        scene.description(),
        view.width,
        view.height,
        shading.mode,
        match shading.method {
            protocol::rendering::Method::Exact => "exact",
            protocol::rendering::Method::Sampled => "sampled",
        },
        scene.world_box.min,
        scene.world_box.max
    );
    match &scene.dataset {
        Some(file) => println!("dataset {}", std::path::absolute(file)?.display()),
        None => println!("dataset none"),
    }
    Ok(())
}

fn balance(args: &BalanceArgs) -> Result<()> {
    if args.min_ranks > args.max_ranks {
        bail!(
            "--min-ranks {} is above --max-ranks {}",
            args.min_ranks,
            args.max_ranks
        );
    }
    let scene = load_scene(args.scene.as_deref())?;
    let maps = balance_report::cost_maps(&scene, args.width, args.height)?;
    let order = PixelOrder::new(args.width, args.height);
    let rows = balance_report::table(&order, &maps, args.min_ranks..=args.max_ranks);
    if let Some(path) = &args.csv {
        balance_report::write_csv(&rows, path)?;
        println!("wrote {}", path.display());
    }
    println!(
        "{}x{} pixels, {}..={} render ranks; scene cost: {}",
        args.width,
        args.height,
        args.min_ranks,
        args.max_ranks,
        scene.description()
    );
    balance_report::print_summary(&rows, &maps);
    Ok(())
}

fn main() -> Result<()> {
    let args = Args::parse();
    if args.command.is_some() {
        quiet_on_closed_pipe();
    }
    match &args.command {
        Some(Tool::Order(order_args)) => return order(order_args),
        Some(Tool::Balance(balance_args)) => return balance(balance_args),
        Some(Tool::Accuracy(a)) => {
            let mut scene = load_scene(a.scene.as_deref())?;
            scene.level = Some(a.level);
            if let Some(function) = &a.function {
                scene.function = Some(function.clone());
            }
            if scene.function.is_none() {
                bail!("accuracy samples a built-in function: give --function");
            }
            scene.dataset = None;
            if let Some(mode) = a.mode {
                scene.shading.mode = mode;
                scene.shading.validate().map_err(anyhow::Error::msg)?;
            }
            (scene.view.width, scene.view.height) = (a.size, a.size);
            let steps: Vec<f64> = a.steps.iter().map(|&s| 1.0 / s.max(1) as f64).collect();
            if let Some(bad) = a.tolerances.iter().find(|t| !(**t >= 0.0 && t.is_finite())) {
                bail!("--tolerances: {bad} is not a number >= 0");
            }
            return render_node::accuracy_report::report(
                scene.build_grid()?,
                &scene.shading,
                &scene.view,
                &steps,
                &a.tolerances,
                a.stride,
            );
        }
        Some(Tool::Render(r)) => return render(r),
        Some(Tool::Check { scene, dataset }) => return check(scene.as_deref(), dataset.as_deref()),
        Some(Tool::Preview(preview_args)) => {
            let mut scene = load_scene(preview_args.scene.as_deref())?;
            if let Some(size) = preview_args.size {
                (scene.view.width, scene.view.height) = (size, size);
            }
            return render_node::preview_report::report(&scene, preview_args.ranks);
        }
        None => {}
    }
    let job = cluster::start("render-node")?;
    if job.rank == cluster::RELAY_RANK || job.size < 2 {
        bail!(
            "render-node must not be rank 0: start the relay first, as in `mpirun -n 1 relay : -n N render-node` (this is rank {} of {})",
            job.rank,
            job.size
        );
    }
    let source = job.broadcast_scene(&cluster::SceneSource::default())?;
    let options = rank::RankOptions {
        batch_pixels: args.batch_pixels as usize,
        batch_interval: Duration::from_millis(args.batch_ms),
        panic_after_rays: args.panic_after_rays,
        flood: args.flood,
    };
    let scene = scene_of(&source);
    if scene.is_err() && job.rank != cluster::RELAY_RANK + 1 {
        // Every rank finds the same fault: the first render rank reports
        // it and ends the job; the others only if it somehow does not.
        std::thread::sleep(Duration::from_secs(10));
    }
    let result = scene.and_then(|scene| rank::run(&job, &scene, options));
    cluster::abort_on_error(result, "render-node");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view(width: u32, height: u32) -> View {
        View {
            width,
            height,
            ..Scene::default().view
        }
    }

    #[test]
    fn one_side_given_keeps_the_scenes_aspect() {
        assert_eq!(
            resized(&view(800, 600), Some(4096), None).unwrap(),
            (4096, 3072)
        );
        assert_eq!(
            resized(&view(800, 600), None, Some(300)).unwrap(),
            (400, 300)
        );
        assert_eq!(resized(&view(800, 600), Some(7), Some(9)).unwrap(), (7, 9));
        assert_eq!(resized(&view(800, 600), None, None).unwrap(), (800, 600));
        // A very flat image still keeps a row.
        assert_eq!(resized(&view(16384, 1), Some(2), None).unwrap(), (2, 1));
    }

    #[test]
    fn sides_beyond_the_protocols_limit_are_refused_by_name() {
        let tall = resized(&view(100, 1000), Some(4096), None).unwrap_err();
        assert!(
            tall.to_string().contains("exceeds the largest side"),
            "{tall}"
        );
        for bad in ["0", "-1", "16385", "1e3", "", "nan"] {
            let error = parse_side(bad).unwrap_err();
            assert!(error.contains("not an image side"), "{bad}: {error}");
        }
        assert_eq!(parse_side("16384"), Ok(16384));
    }
}
