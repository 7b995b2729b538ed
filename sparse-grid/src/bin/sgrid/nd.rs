//! `sgrid` for grids of 2 and 4 to 10 dimensions (`sparse_grid::nd`,
//! format version 3): building one from a test function, describing it,
//! evaluating it at d-column points, and reducing it to the 3D grid a
//! scene draws (`sgrid reduce`).

use sparse_grid::nd::{functions, Axis, NdGrid, Reduction, MAX_DIM};
use sparse_grid::{file, Basis};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What `sgrid build --dim D` (D != 3) was given.
pub struct Build {
    pub dim: usize,
    pub function: Option<String>,
    pub basis: Basis,
    pub level: Option<u32>,
    pub tolerance: Option<f64>,
    pub adaptive: bool,
    pub max_points: usize,
    pub min_level: u32,
    pub output: PathBuf,
}

/// Samples a test function on a regular grid, or refines one adaptively,
/// in `dim` dimensions, and writes it in format version 3.
pub fn build(args: Build) -> Result<(), String> {
    let started = Instant::now();
    let dim = args.dim;
    if !(2..=MAX_DIM).contains(&dim) {
        return Err(format!(
            "--dim {dim}: {}",
            sparse_grid::nd::NdError::Dimension(dim)
        ));
    }
    let Some(name) = args.function else {
        return Err(format!(
            "--dim {dim}: a {dim}-dimensional grid is built from --function (volumes are 3D)"
        ));
    };
    let fitting = || -> Vec<&str> {
        (functions::names())
            .filter(|n| functions::by_name(n).is_some_and(|(_, min)| min <= dim))
            .collect()
    };
    let (f, min) = functions::by_name(&name).ok_or_else(|| {
        format!(
            "unknown function {name:?}: the {dim}-dimensional ones are {:?}",
            fitting()
        )
    })?;
    if dim < min {
        return Err(format!(
            "function {name} needs at least {min} dimensions, --dim {dim} has fewer; the {dim}-dimensional ones are {:?}",
            fitting()
        ));
    }
    let named = |e: sparse_grid::nd::NdError| e.to_string();
    let grid = match (args.level, args.tolerance) {
        (Some(level), _) => (NdGrid::regular(dim, args.basis, level).map_err(named)?)
            .sample(f)
            .map_err(named)?,
        (None, Some(tolerance)) if args.adaptive => {
            let (grid, refinement) = NdGrid::refine_to_tolerance(
                dim,
                args.basis,
                args.min_level,
                f,
                tolerance,
                args.max_points,
            )
            .map_err(named)?;
            if refinement.capped {
                eprintln!(
                    "sgrid: refinement stopped at --max-points {} after {} rounds, before --tolerance {tolerance} was met",
                    args.max_points, refinement.rounds
                );
            }
            grid
        }
        (None, Some(_)) => {
            return Err(format!(
                "--dim {dim}: --tolerance needs --adaptive (refinement from the regular grid of --min-level)"
            ))
        }
        (None, None) => unreachable!("clap requires --level or --tolerance"),
    };
    file::save_nd(&grid, &args.output).map_err(|e| format!("{}: {e}", args.output.display()))?;
    let bytes = std::fs::metadata(&args.output).map_or(0, |m| m.len());
    println!(
        "{name} on the {} {dim}-dimensional {} grid: {} points in {:.2} s; wrote {} ({:.2} bytes a point)",
        kind(&grid),
        args.basis,
        grid.num_points(),
        started.elapsed().as_secs_f64(),
        args.output.display(),
        bytes as f64 / grid.num_points().max(1) as f64
    );
    Ok(())
}

fn kind(grid: &NdGrid) -> String {
    match grid.regular_level() {
        Some(level) => format!("level-{level} regular"),
        None => format!("adaptive (finest level {})", grid.finest_level()),
    }
}

/// The dimension of the grid in the file at `path`, from its header; 3 if
/// the header cannot be read (the 3D loader then says why).
pub fn dimension(path: &Path) -> usize {
    let mut head = vec![0u8; file::SNIFF_LEN];
    let read = sparse_grid::input::open_regular(path)
        .and_then(|(mut f, _)| std::io::Read::read(&mut f, &mut head))
        .unwrap_or(0);
    file::dimension_of(&head[..read]).unwrap_or(3)
}

pub fn load(path: &Path) -> Result<NdGrid, String> {
    file::load_nd(path).map_err(|e| format!("{}: {e}", path.display()))
}

/// `sgrid info` of a d-dimensional file.
pub fn info(path: &Path) -> Result<(), String> {
    let grid = load(path)?;
    let mut nodal = grid.clone();
    nodal.dehierarchize();
    let (low, high) = (nodal.coefficients().iter())
        .fold((f64::MAX, f64::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    let bytes = std::fs::metadata(path).map_or(0, |m| m.len());
    println!("{}", path.display());
    println!(
        "  dimension  {} (reduce to 3D to draw: `sgrid reduce`)",
        grid.dim()
    );
    println!(
        "  basis      {} ({}; SG++ names)",
        grid.basis(),
        super::about(grid.basis())
    );
    let version = super::format_version(path);
    match grid.regular_level() {
        Some(level) => {
            println!("  storage    regular (format version {version})");
            println!("  level      {level}");
        }
        None => {
            println!("  storage    adaptive, a point set (format version {version})");
            println!("  level      {} (finest)", grid.finest_level());
        }
    }
    println!("  finest     {:?} per axis", grid.finest_levels());
    println!("  points     {}", grid.num_points());
    println!("  subspaces  {} present", grid.num_subspaces());
    println!(
        "  bytes      {bytes} in the file ({:.2} a point)",
        bytes as f64 / grid.num_points().max(1) as f64
    );
    println!(
        "  |f| <=     {:.6e} anywhere (sum of largest surpluses)",
        grid.magnitude_bound()
    );
    println!("  values     {low:.6e} .. {high:.6e} at the grid points");
    Ok(())
}

/// What one `--axes` entry means: `x`, `y`, `z`, `marginal` or a number
/// (a slice; [`Reduction::new`] refuses one outside `[0, 1]` or NaN).
fn parse_axis(k: usize, text: &str) -> Result<Axis, String> {
    match text.trim() {
        "x" => Ok(Axis::X),
        "y" => Ok(Axis::Y),
        "z" => Ok(Axis::Z),
        "marginal" => Ok(Axis::Marginal),
        other => other.parse().map(Axis::Slice).map_err(|_| {
            format!("--axes entry {k} ({text:?}) is not x, y, z, marginal or a number in [0, 1]")
        }),
    }
}

/// `sgrid reduce`: the 3D grid of a d-dimensional one, written in format
/// version 2 (regular stays regular), for the renderer.
pub fn reduce(path: &Path, axes: &[String], output: &Path) -> Result<(), String> {
    if axes.len() > MAX_DIM {
        return Err(format!(
            "--axes has {} entries, but grids have at most {MAX_DIM} dimensions",
            axes.len()
        ));
    }
    let axes = (axes.iter().enumerate())
        .map(|(k, a)| parse_axis(k, a))
        .collect::<Result<Vec<_>, _>>()?;
    let reduction = Reduction::new(axes).map_err(|e| format!("--axes: {e}"))?;
    let grid = load(path)?;
    let started = Instant::now();
    let reduced = (grid.reduce(&reduction)).map_err(|e| format!("--axes: {e}"))?;
    let seconds = started.elapsed().as_secs_f64();
    file::save_any(&reduced, output).map_err(|e| format!("{}: {e}", output.display()))?;
    println!(
        "{} ({}-dimensional, {} points) reduced to the 3D {} grid of {} points in {seconds:.3} s; wrote {}",
        path.display(),
        grid.dim(),
        grid.num_points(),
        super::kind(&reduced),
        reduced.num_points(),
        output.display()
    );
    Ok(())
}

/// `sgrid eval` of a d-dimensional file: `d` columns a line.
pub fn eval(path: &Path, points: &Path, gradient: bool) -> Result<(), String> {
    if gradient {
        return Err(format!(
            "{}: --gradient is for 3D grids; this one has {} dimensions",
            path.display(),
            dimension(path)
        ));
    }
    let grid = load(path)?;
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    super::eval_lines(points, grid.dim(), |chunk, out| {
        let values = (grid.evaluate_batch(chunk, threads)).map_err(|e| e.to_string())?;
        super::write_values(out, &values)
    })
}
