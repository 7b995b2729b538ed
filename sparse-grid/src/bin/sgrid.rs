//! `sgrid`: build, inspect and evaluate sparsecast grid files (`.sgrid`,
//! see `sparse_grid::file`).

#[path = "sgrid/cache.rs"]
mod cache;
#[path = "sgrid/nd.rs"]
mod nd;
#[path = "sgrid/prepare.rs"]
mod prepare;
#[path = "sgrid/volume_info.rs"]
mod volume_info;

use clap::{Parser, Subcommand};
use sparse_grid::adaptive::{voxel_levels, Progress, RefineOptions};
use sparse_grid::volume::{SampleType, Volume};
use sparse_grid::{analytic, file, sgpp, AdaptiveGrid, Basis, Grid, RegularGrid, MAX_LEVEL};
use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Parser)]
#[command(
    version,
    about = "Build, inspect and evaluate sparsecast sparse-grid files"
)]
struct Args {
    #[command(subcommand)]
    command: Command,
    /// Replace an output file (-o, export-sgpp's files) that exists; without
    /// it such a file is never overwritten.
    #[arg(long, global = true)]
    force: bool,
}

/// How much of a volume is read, and from where (build, prepare, error).
#[derive(clap::Args, Clone, Debug)]
pub struct VolumeArgs {
    /// Most voxels a volume may have. Memory: the voxels in their own
    /// sample type (1 byte a u8 voxel, 4 an f32), read once, plus the
    /// grid being built (about 170 bytes a grid point; a volume's adaptive
    /// grid has far fewer points than voxels: 4.5 bytes a voxel in all
    /// for a 512³ u8 CT-like phantom).
    #[arg(long, default_value_t = sparse_grid::volume::DEFAULT_MAX_VOXELS,
          value_parser = clap::value_parser!(u64).range(1..=sparse_grid::volume::MAX_VOXELS))]
    max_voxels: u64,
    /// A folder a detached NRRD's data file may lie in, besides the
    /// header's own folder (or below it).
    #[arg(long, value_name = "DIR")]
    data_under: Option<PathBuf>,
}

impl VolumeArgs {
    pub fn limits(&self) -> sparse_grid::volume::Limits {
        sparse_grid::volume::Limits {
            max_voxels: self.max_voxels,
            data_under: self.data_under.clone(),
        }
    }

    /// The same settings as `sgrid build` arguments.
    pub fn to_args(&self) -> Vec<String> {
        let mut args = vec![format!("--max-voxels={}", self.max_voxels)];
        if let Some(dir) = &self.data_under {
            args.push(format!("--data-under={}", dir.display()));
        }
        args
    }
}

#[derive(Subcommand)]
enum Command {
    /// Sample a built-in function or a uniform volume on the regular grid
    /// of a level and hierarchize it into a grid file.
    #[command(group = clap::ArgGroup::new("size").required(true))]
    Build {
        /// One of the built-in functions.
        #[arg(long, group = "source")]
        function: Option<String>,
        /// An NRRD volume (raw or gzip encoding), resampled trilinearly; the
        /// file records its world box (from the NRRD spacing and origin).
        #[arg(long, group = "source")]
        volume: Option<PathBuf>,
        /// A headerless raw volume (x fastest); needs --dims and --type.
        #[arg(long, group = "source", requires_all = ["dims", "sample_type"])]
        raw: Option<PathBuf>,
        /// The raw volume's size, e.g. 256,256,128.
        #[arg(long, value_delimiter = ',')]
        dims: Option<Vec<usize>>,
        /// The raw volume's sample type: u8, i8, u16, i16, u32, i32, f32, f64.
        #[arg(long = "type")]
        sample_type: Option<String>,
        /// The raw volume's samples are big-endian (default little).
        #[arg(long)]
        big_endian: bool,
        /// The basis: linear (zero on the boundary), linearBoundary or
        /// modlinear (SG++'s names and functions). Default: linearBoundary
        /// for --volume and --raw (a volume is rarely zero on its faces),
        /// linear for --function.
        #[arg(long)]
        basis: Option<Basis>,
        /// The regular grid's level.
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..=20), group = "size")]
        level: Option<u32>,
        /// Instead of --level: the coarsest level whose finest subspaces'
        /// surpluses are all at most this (data units), up to --max-level;
        /// a positive number.
        #[arg(long, group = "size", allow_negative_numbers = true)]
        tolerance: Option<f64>,
        #[arg(long, default_value_t = 14, value_parser = clap::value_parser!(u32).range(1..=20))]
        max_level: u32,
        /// With --tolerance: build an adaptive grid instead, refining from
        /// the regular grid of --min-level every point whose surplus
        /// exceeds the tolerance (down to level 20; for a volume, by
        /// default, down to its voxel spacing).
        #[arg(long, requires = "tolerance")]
        adaptive: bool,
        /// With --adaptive and a volume: refine below the voxel spacing, down
        /// to level 20. By default no dimension is refined past the level L
        /// with 2^L >= its voxel count (spacing 2^-L at most one voxel and
        /// more than half of one: level 8 for 129 to 256 voxels); finer
        /// levels chase the kinks of trilinear resampling between voxel
        /// centres rather than the data.
        #[arg(long, requires = "adaptive")]
        below_voxels: bool,
        /// With --adaptive: stop refining at this many points.
        #[arg(long, default_value_t = 10_000_000)]
        max_points: usize,
        /// With --tolerance: the coarsest level considered (a coarse grid
        /// can miss a feature entirely and look converged).
        #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=20))]
        min_level: u32,
        /// The grid's dimension, 2 to 10: other than 3, --function names one
        /// of the d-dimensional test functions (the Genz family,
        /// moving_gaussian from 4 on) and the file is format version 3,
        /// which `sgrid reduce` turns into a 3D grid to draw.
        #[arg(long, default_value_t = 3)]
        dim: usize,
        #[command(flatten)]
        volume_limits: VolumeArgs,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// The 3D grid of a d-dimensional one (format version 3): one --axes
    /// entry per axis, x, y and z once each (the volume's axes), every
    /// other a number in [0, 1] (fixed there: a slice) or `marginal`
    /// (integrated over [0, 1]); exact, no resampling. Writes version 2.
    Reduce {
        file: PathBuf,
        /// E.g. x,y,z,0.5,marginal for a 5-dimensional grid.
        #[arg(
            long,
            value_delimiter = ',',
            required = true,
            allow_negative_numbers = true
        )]
        axes: Vec<String>,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Convert SG++ text files (Grid::serialize, DataVector::toString of the
    /// hierarchical coefficients) of a regular linear, linearBoundary or
    /// modlinear grid to a grid file.
    ImportSgpp {
        grid: PathBuf,
        alpha: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Any data sgrid reads as a grid file, converted once and cached by
    /// content (what `viewer --open` and `sparsecast-remote --data` run);
    /// prints the grid file's path.
    Prepare(prepare::PrepareArgs),
    /// Convert a Tasmanian grid file (TasmanianSparseGrid::write, ASCII or
    /// binary) of a local polynomial grid of order 1, rule localp-zero or
    /// localp-boundary, 3D, 1 output, to a grid file on the unit cube;
    /// prints the rule, depth, points and the domain (Tasmanian's box).
    ImportTasmanian {
        file: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Write a grid file as SG++ text files (grid and coefficients).
    ExportSgpp {
        file: PathBuf,
        grid: PathBuf,
        alpha: PathBuf,
    },
    /// Basis, storage, level, points, subspaces, world box and value bounds
    /// of a file.
    Info { file: PathBuf },
    /// Rewrite a grid file in the current format version (keeping its
    /// world box): e.g. version 1 adaptive files shrink from 23 to 9 to 11
    /// bytes a point.
    Upgrade {
        file: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// The interpolant at points: `x,y,z` per line of a CSV file (or `-`
    /// for standard input; `#` starts a comment), one value per line on
    /// standard output with 17 significant digits.
    Eval {
        file: PathBuf,
        #[arg(long)]
        points: PathBuf,
        /// Also print the gradient: `value,df/dx,df/dy,df/dz`.
        #[arg(long)]
        gradient: bool,
    },
    /// Measure (for scripts/bench-sgpp.sh): hierarchization of the regular
    /// grid of a level, and pointwise evaluation at the points of a CSV
    /// file, on one core; prints points per second and the sum of the
    /// values (to check against a peer's).
    Bench {
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..=20))]
        level: u32,
        #[arg(long)]
        points: PathBuf,
        #[arg(long, default_value = "genz_gaussian")]
        function: String,
        #[arg(long, default_value = "linear")]
        basis: Basis,
    },
    /// Max and RMS error of the grid against a built-in function at random
    /// points of the unit cube, or (--volume) max and RMS error and PSNR
    /// against an NRRD volume's voxels at every voxel centre.
    #[command(group = clap::ArgGroup::new("reference").required(true))]
    Error {
        file: PathBuf,
        #[arg(long, group = "reference")]
        function: Option<String>,
        /// The NRRD volume the grid was built from (`sgrid build --volume`).
        #[arg(long, group = "reference")]
        volume: Option<PathBuf>,
        /// With --function: how many random points.
        #[arg(long, default_value_t = 100_000, value_parser = clap::value_parser!(u64).range(1..=100_000_000), conflicts_with = "volume")]
        samples: u64,
        #[arg(long, default_value_t = 1, conflicts_with = "volume")]
        seed: u64,
        #[command(flatten)]
        volume_limits: VolumeArgs,
    },
}

impl Command {
    /// The files the command writes, to refuse replacing without --force.
    fn outputs(&self) -> Vec<&std::path::Path> {
        match self {
            Command::Build { output, .. }
            | Command::Reduce { output, .. }
            | Command::ImportSgpp { output, .. }
            | Command::ImportTasmanian { output, .. }
            | Command::Upgrade { output, .. } => vec![output],
            Command::ExportSgpp { grid, alpha, .. } => vec![grid, alpha],
            _ => Vec::new(),
        }
    }
}

/// Refuses, by name, to replace an existing file without --force.
fn refuse_to_replace(outputs: &[&std::path::Path], force: bool) -> Result<(), String> {
    match outputs.iter().find(|path| path.symlink_metadata().is_ok()) {
        Some(path) if !force => Err(format!(
            "{} exists: give another -o, or --force to replace it",
            path.display()
        )),
        _ => Ok(()),
    }
}

/// A field on the unit cube to sample.
type Field = dyn Fn([f64; 3]) -> f64;

fn main() {
    restore_default_sigpipe();
    if let Err(error) = run(Args::parse()) {
        eprintln!("sgrid: {error}");
        std::process::exit(1);
    }
}

fn run(args: Args) -> Result<(), String> {
    refuse_to_replace(&args.command.outputs(), args.force)?;
    match args.command {
        Command::Prepare(prepare_args) => prepare::run(prepare_args)?,
        Command::Build {
            function,
            volume,
            raw,
            basis,
            level,
            tolerance,
            min_level,
            adaptive,
            below_voxels,
            max_points,
            dim,
            output,
            ..
        } if dim != 3 => {
            if volume.is_some() || raw.is_some() || below_voxels {
                return Err(format!(
                    "--dim {dim}: volumes are 3D; a {dim}-dimensional grid is built from --function"
                ));
            }
            nd::build(nd::Build {
                dim,
                function,
                basis: basis.unwrap_or(Basis::Linear),
                level,
                tolerance,
                adaptive,
                max_points,
                min_level,
                output,
            })?
        }
        Command::Reduce { file, axes, output } => nd::reduce(&file, &axes, &output)?,
        Command::Build {
            function,
            volume,
            raw,
            dims,
            sample_type,
            big_endian,
            basis,
            level,
            tolerance,
            max_level,
            min_level,
            adaptive,
            below_voxels,
            max_points,
            volume_limits,
            output,
            ..
        } => {
            let started = Instant::now();
            if let Some(tolerance) = tolerance {
                if !(tolerance > 0.0 && tolerance.is_finite()) {
                    return Err(format!(
                        "--tolerance must be a positive number, got {tolerance}"
                    ));
                }
            }
            // The voxel counts, for a volume.
            let mut voxels = None;
            // A volume is rarely zero on its faces: it gets boundary points.
            let basis = basis.unwrap_or(if function.is_some() {
                Basis::Linear
            } else {
                Basis::LinearBoundary
            });
            let mut world = None;
            let (field, source): (Box<Field>, String) = match (function, volume, raw) {
                (Some(function), None, None) => (Box::new(builtin(&function)?), function),
                (None, volume, raw) => {
                    let (volume, path) = match (volume, raw) {
                        (Some(path), None) => (
                            Volume::read_any_within(&path, &volume_limits.limits()),
                            path,
                        ),
                        (None, Some(path)) => {
                            let dims = dims.expect("clap requires --dims");
                            if dims.len() != 3 {
                                return Err(format!("--dims needs 3 sizes, got {dims:?}"));
                            }
                            let name = sample_type.expect("clap requires --type");
                            let kind = SampleType::parse(&name).ok_or_else(|| {
                                format!("--type {name:?} is not one of u8, i8, u16, i16, u32, i32, f32, f64")
                            })?;
                            (
                                Volume::read_raw(
                                    &path,
                                    [dims[0], dims[1], dims[2]],
                                    kind,
                                    big_endian,
                                ),
                                path,
                            )
                        }
                        _ => return Err("give one of --function, --volume or --raw".into()),
                    };
                    let volume = volume.map_err(|e| e.to_string())?;
                    for note in volume.notes() {
                        eprintln!("sgrid: {}: {note}", path.display());
                    }
                    world = Some(volume.world_bounds());
                    let source = format!("{} ({:?} voxels)", path.display(), volume.dims);
                    voxels = Some(volume.dims);
                    (Box::new(move |x| volume.sample(x)), source)
                }
                _ => return Err("give one of --function, --volume or --raw".into()),
            };
            let grid = match (level, tolerance) {
                (Some(level), _) => {
                    Grid::Regular(sample(basis, level, &field).map_err(|e| e.to_string())?)
                }
                (None, Some(tolerance)) if adaptive => {
                    let finest = match voxels {
                        Some(dims) if !below_voxels => voxel_levels(dims),
                        _ => [MAX_LEVEL; 3],
                    };
                    let options = RefineOptions {
                        max_points,
                        finest,
                        ..RefineOptions::new(basis, min_level, tolerance)
                    };
                    let (grid, refinement) =
                        AdaptiveGrid::refine(options, &field, refinement_bar())
                            .map_err(|e| e.to_string())?;
                    if refinement.unresolved > 0.0 {
                        eprintln!(
                            "sgrid: surpluses up to {:.3e} are left at level 20 or at --max-points {max_points}",
                            refinement.unresolved
                        );
                    }
                    if refinement.floored > 0.0 {
                        eprintln!(
                            "sgrid: refined down to the voxel spacing, levels {finest:?}, where surpluses up to {:.3e} are left (--below-voxels refines further)",
                            refinement.floored
                        );
                    }
                    Grid::Adaptive(grid)
                }
                (None, Some(tolerance)) => Grid::Regular(to_tolerance(
                    basis,
                    &field,
                    tolerance,
                    min_level..=max_level,
                )?),
                (None, None) => unreachable!("clap requires --level or --tolerance"),
            };
            let dataset = file::Dataset { grid, world };
            file::save_dataset(&dataset, &output)
                .map_err(|e| format!("{}: {e}", output.display()))?;
            let grid = dataset.grid;
            println!(
                "{source} on the {} {basis} grid: {} points in {:.2} s; wrote {}",
                kind(&grid),
                grid.num_points(),
                started.elapsed().as_secs_f64(),
                output.display()
            );
        }
        Command::ImportSgpp {
            grid,
            alpha,
            output,
        } => {
            let read = |path: &PathBuf| {
                sparse_grid::input::read_regular_text(path)
                    .map_err(|e| format!("{}: {e}", path.display()))
            };
            let (grid_text, alpha_text) = (read(&grid)?, read(&alpha)?);
            let named =
                |e: sgpp::SgppError| format!("{} and {}: {e}", grid.display(), alpha.display());
            // A regular point set gets the compact layout; any other the
            // adaptive storage.
            let imported = match sgpp::import(&grid_text, &alpha_text) {
                Ok(regular) => Grid::Regular(regular),
                // Any other dimension: a d-dimensional grid (format 3).
                Err(sgpp::SgppError::Dimension(_)) => {
                    let grid = sgpp::import_nd(&grid_text, &alpha_text).map_err(named)?;
                    file::save_nd(&grid, &output)
                        .map_err(|e| format!("{}: {e}", output.display()))?;
                    println!(
                        "SG++ {}-dimensional {} grid, {}, {} points; wrote {}",
                        grid.dim(),
                        grid.basis(),
                        match grid.regular_level() {
                            Some(level) => format!("regular level {level}"),
                            None => format!("adaptive, finest level {}", grid.finest_level()),
                        },
                        grid.num_points(),
                        output.display()
                    );
                    return Ok(());
                }
                Err(sgpp::SgppError::NotRegular { .. }) => {
                    Grid::Adaptive(sgpp::import_adaptive(&grid_text, &alpha_text).map_err(named)?)
                }
                Err(e) => return Err(named(e)),
            };
            file::save_any(&imported, &output).map_err(|e| format!("{}: {e}", output.display()))?;
            let kind = match &imported {
                Grid::Regular(g) => format!("regular level {}", g.level()),
                Grid::Adaptive(g) => format!("adaptive, finest level {}", g.finest_level()),
            };
            println!(
                "SG++ {} grid, {kind}, {} points; wrote {}",
                imported.basis(),
                imported.num_points(),
                output.display()
            );
        }
        Command::ImportTasmanian { file: path, output } => {
            let bytes = sparse_grid::input::read_regular(&path)
                .map_err(|e| format!("{}: {e}", path.display()))?;
            let imported = sparse_grid::tasmanian::import(&bytes)
                .map_err(|e| format!("{}: {e}", path.display()))?;
            // Tasmanian's domain is where the data live: the world box.
            let world = file::WorldBounds {
                min: imported.domain.map(|[low, _]| low),
                max: imported.domain.map(|[_, high]| high),
            };
            let dataset = file::Dataset {
                grid: imported.grid.clone(),
                world: Some(world),
            };
            file::save_dataset(&dataset, &output)
                .map_err(|e| format!("{}: {e}", output.display()))?;
            let grid = &imported.grid;
            let kind = match grid {
                Grid::Regular(g) => format!("regular {} level {}", g.basis(), g.level()),
                Grid::Adaptive(g) => {
                    format!("adaptive {}, finest level {}", g.basis(), g.finest_level())
                }
            };
            let domain: Vec<String> = (imported.domain.iter())
                .map(|[a, b]| format!("[{a}, {b}]"))
                .collect();
            println!(
                "Tasmanian {} file: local polynomial grid, rule {} (order 1), depth {}, {} points{}; domain {}",
                if imported.binary { "binary" } else { "ASCII" },
                imported.rule.name(),
                imported.depth,
                imported.points,
                match imported.needed {
                    0 => String::new(),
                    n => format!(" ({n} needed points of a pending refinement left out)"),
                },
                domain.join(" x "),
            );
            println!(
                "imported as {kind}: {} points{}; wrote {}",
                grid.num_points(),
                match imported.zero_ancestors {
                    0 => String::new(),
                    n => format!(" ({n} missing hierarchical ancestors added with surplus 0)"),
                },
                output.display()
            );
        }
        Command::ExportSgpp {
            file: path,
            grid,
            alpha,
        } => {
            let (grid_text, alpha_text) = match nd::dimension(&path) {
                3 => match load(&path)? {
                    Grid::Regular(g) => sgpp::export(&g),
                    Grid::Adaptive(g) => sgpp::export_adaptive(&g),
                },
                _ => sgpp::export_nd(&nd::load(&path)?),
            };
            for (target, text) in [(&grid, grid_text), (&alpha, alpha_text)] {
                std::fs::write(target, text).map_err(|e| format!("{}: {e}", target.display()))?;
            }
            println!("wrote {} and {}", grid.display(), alpha.display());
        }
        Command::Info { file: path }
            if sparse_grid::volume::Format::of_file(&path).is_ok_and(|f| f.is_some()) =>
        {
            volume_info::info(&path)?
        }
        Command::Info { file: path } if nd::dimension(&path) != 3 => nd::info(&path)?,
        Command::Info { file: path } => {
            let file::Dataset { grid, world } =
                file::load_dataset(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            let version = format_version(&path);
            let nodal = grid.nodal_values();
            let (low, high) = nodal
                .iter()
                .fold((f64::MAX, f64::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
            println!("{}", path.display());
            println!("  dimension  3");
            println!(
                "  basis      {} ({}; SG++ names)",
                grid.basis(),
                about(grid.basis())
            );
            let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
            match &grid {
                Grid::Regular(g) => {
                    println!("  storage    regular, compact layout (format version {version})");
                    println!("  level      {}", g.level());
                    println!("  points     {}", g.num_points());
                    println!("  subspaces  {}", g.subspaces().len());
                    println!(
                        "  |f| <=     {:.6e} anywhere (sum of largest surpluses)",
                        g.magnitude_bound()
                    );
                    println!(
                        "  bytes      {bytes} in the file, {} in memory (8 per point and {} per subspace)",
                        8 * g.num_points() + std::mem::size_of_val(g.subspaces()),
                        std::mem::size_of::<sparse_grid::Subspace>()
                    );
                }
                Grid::Adaptive(g) => {
                    println!("  storage    adaptive, a point set (format version {version})");
                    println!("  level      {} (finest)", g.finest_level());
                    println!("  points     {}", g.num_points());
                    println!("  subspaces  {} present", g.num_subspaces());
                    println!("  bytes      {bytes} in the file");
                }
            }
            println!("  values     {low:.6e} .. {high:.6e} at the grid points");
            match world {
                Some(w) => println!(
                    "  world box  [{}, {}] x [{}, {}] x [{}, {}] (the unit cube's place in the data's units; size {} x {} x {})",
                    w.min[0], w.max[0], w.min[1], w.max[1], w.min[2], w.max[2],
                    w.size()[0], w.size()[1], w.size()[2]
                ),
                None => println!("  world box  none (the unit cube)"),
            }
            let started = std::time::Instant::now();
            let local = grid.local_tables();
            let built = started.elapsed().as_secs_f64();
            println!(
                "  local      {} bricks, {:.0} subspaces present per brick; {:.2} bytes per point of bounds, built in {:.2} s (the ray walk's local tables; a tolerance's kept sets come on top, as render-node render reports)",
                local.bricks(),
                local.mean_present(),
                local.bound_bytes() as f64 / grid.num_points().max(1) as f64,
                built
            );
            // The nodal bricks of tolerance 0, as the first ray makes them.
            local.prepare_nodal(&grid);
            if let Some((nodal, bytes, seconds)) = local.nodal_report() {
                println!(
                    "  nodal      {nodal} of {} bricks at tolerance 0 within {} MiB: {:.1} bytes per point, built in {seconds:.2} s (cells walked instead of terms)",
                    local.bricks(),
                    local.nodal_budget() >> 20,
                    bytes as f64 / grid.num_points().max(1) as f64,
                );
            }
            let points = grid.points();
            println!("  surpluses per level |l|_1 (level 0 counted as 1): points, largest |surplus|, RMS surplus");
            let finest = points
                .iter()
                .map(|(p, _)| p.effective_level_sum())
                .max()
                .unwrap_or(3);
            for sum in 3..=finest {
                let (mut count, mut largest, mut squares) = (0usize, 0.0f64, 0.0);
                for (point, c) in &points {
                    if point.effective_level_sum() == sum {
                        count += 1;
                        largest = largest.max(c.abs());
                        squares += c * c;
                    }
                }
                let rms = (squares / count.max(1) as f64).sqrt();
                println!("    {sum:>2}  {count:>9}  {largest:.3e}  {rms:.3e}");
            }
        }
        Command::Eval {
            file: path,
            points,
            gradient,
        } if nd::dimension(&path) != 3 => nd::eval(&path, &points, gradient)?,
        Command::Eval {
            file: path,
            points,
            gradient,
        } => {
            let grid = load(&path)?;
            let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
            eval_lines(&points, 3, |chunk, out| {
                let xs: Vec<[f64; 3]> = (chunk.chunks_exact(3))
                    .map(|x| [x[0], x[1], x[2]])
                    .collect();
                if !gradient {
                    return write_values(out, &grid.evaluate_batch(&xs, threads));
                }
                for x in xs {
                    let (value, g) = grid.evaluate_with_gradient(x);
                    writeln!(
                        out,
                        "{value:.16e},{:.16e},{:.16e},{:.16e}",
                        g[0], g[1], g[2]
                    )
                    .map_err(write_failed)?;
                }
                Ok(())
            })?;
        }
        Command::Bench {
            level,
            points,
            function,
            basis,
        } => {
            let f = builtin(&function)?;
            let text = sparse_grid::input::read_regular_text(&points)
                .map_err(|e| format!("{}: {e}", points.display()))?;
            let xs: Vec<[f64; 3]> = text
                .lines()
                .filter(|l| !l.trim().is_empty())
                .enumerate()
                .map(|(n, l)| {
                    parse_point(l).map_err(|e| format!("{} line {}: {e}", points.display(), n + 1))
                })
                .collect::<Result<_, _>>()?;
            let mut grid =
                RegularGrid::sample(basis, level, f, |_, _| {}).map_err(|e| e.to_string())?;
            grid.dehierarchize();
            let started = Instant::now();
            grid.hierarchize();
            let hierarchize = started.elapsed().as_secs_f64();
            let (mut rounds, mut sum) = (0u32, 0.0);
            let started = Instant::now();
            while rounds == 0 || started.elapsed().as_secs_f64() < 0.5 {
                sum = xs.iter().map(|&x| grid.evaluate(x)).sum::<f64>();
                rounds += 1;
            }
            let rate = (rounds as usize * xs.len()) as f64 / started.elapsed().as_secs_f64();
            println!(
                "sparsecast {basis} level {level}: {} points, hierarchize {hierarchize:.4} s, evaluate {rate:.0} points/s, sum {sum:.15e}",
                grid.num_points()
            );
        }
        Command::Upgrade { file: path, output } => {
            let dataset =
                file::load_dataset(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            file::save_dataset(&dataset, &output)
                .map_err(|e| format!("{}: {e}", output.display()))?;
            let size = |p: &PathBuf| std::fs::metadata(p).map(|m| m.len()).unwrap_or(0);
            let points = dataset.grid.num_points().max(1) as f64;
            println!(
                "{} ({:.2} bytes a point) -> {} in format version {} ({:.2} bytes a point)",
                path.display(),
                size(&path) as f64 / points,
                output.display(),
                file::VERSION,
                size(&output) as f64 / points
            );
        }
        Command::Error {
            file: path,
            function: None,
            volume: Some(volume_path),
            volume_limits,
            ..
        } => {
            let grid = load(&path)?;
            let volume = Volume::read_any_within(&volume_path, &volume_limits.limits())
                .map_err(|e| e.to_string())?;
            let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
            let errors = volume.errors_of(&grid, threads);
            let psnr = match errors.psnr() {
                Some(psnr) => format!("{psnr:.2} dB"),
                None => "undefined (the voxels are constant)".into(),
            };
            println!(
                "{} against {}: max error {:.6e}, RMS error {:.6e}, PSNR {psnr} (value range {:.6e}) at {} voxel centres",
                path.display(),
                volume_path.display(),
                errors.max,
                errors.rms,
                errors.range,
                errors.voxels
            );
        }
        Command::Error {
            file: path,
            function,
            samples,
            seed,
            ..
        } => {
            let function = function.expect("clap requires --function or --volume");
            let grid = load(&path)?;
            let f = builtin(&function)?;
            let mut random = seed;
            let (mut max, mut sum) = (0.0f64, 0.0);
            for _ in 0..samples {
                let x = std::array::from_fn(|_| split_mix(&mut random));
                let e = (grid.evaluate(x) - f(x)).abs();
                max = max.max(e);
                sum += e * e;
            }
            println!(
                "{function} against {}: max error {max:.6e}, RMS error {:.6e} at {samples} random points",
                path.display(),
                (sum / samples as f64).sqrt()
            );
        }
    }
    Ok(())
}

/// A progress callback for [`AdaptiveGrid::refine`]: a spinner on stderr
/// with the round, the level sum it refines, the finest level and the
/// points so far, cleared when dropped (with the callback, at the end of the
/// build). Hidden when stderr is not a terminal (indicatif's default), so
/// logs get no output; with `SGRID_PROGRESS_LINES` set (the viewer sets it,
/// to show a conversion's progress in its window), each round is also a
/// line `sgrid: progress: ...`.
fn refinement_bar() -> impl FnMut(Progress) {
    struct Clear(indicatif::ProgressBar);
    impl Drop for Clear {
        fn drop(&mut self) {
            self.0.finish_and_clear();
        }
    }
    let bar = indicatif::ProgressBar::new_spinner().with_style(
        indicatif::ProgressStyle::with_template("{spinner} [{elapsed}] {msg}")
            .expect("a valid template"),
    );
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    let bar = Clear(bar);
    let lines = std::env::var_os("SGRID_PROGRESS_LINES").is_some();
    move |p: Progress| {
        let said = format!(
            "adaptive build, round {}: level sum {}, finest level {}, {} points",
            p.round, p.level_sum, p.finest_level, p.points
        );
        if lines {
            eprintln!("sgrid: progress: {said}");
        }
        bar.0.set_message(said);
    }
}

/// Makes a write to a closed pipe end the process quietly, as it does for
/// `cat` or `ls`: `sgrid info F | head -1` then stops when `head` exits.
/// Rust starts programs with SIGPIPE ignored, so such writes fail with
/// EPIPE and `println!` panics ("failed printing to stdout"). Restoring
/// the default disposition once, here, covers every subcommand and every
/// print, present and future; the alternative (every print through
/// `writeln!` with BrokenPipe mapped to exit 0) has to be kept up in each
/// subcommand. The status is then "killed by SIGPIPE", which shells treat
/// as the normal end of a pipeline.
fn restore_default_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first thing in main, before any thread exists;
    // SIG_DFL is a valid disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn load(path: &std::path::Path) -> Result<Grid, String> {
    file::load_any(path).map_err(|e| format!("{}: {e}", path.display()))
}

/// The format version a grid file's header names (already read and checked
/// by the loader; `?` if it cannot be read again).
fn format_version(path: &std::path::Path) -> String {
    let mut head = [0u8; 12];
    match std::fs::File::open(path).and_then(|mut f| std::io::Read::read_exact(&mut f, &mut head)) {
        Ok(()) => u32::from_le_bytes([head[8], head[9], head[10], head[11]]).to_string(),
        Err(_) => "?".into(),
    }
}

/// "level-N regular" or "adaptive (finest level N)".
fn kind(grid: &Grid) -> String {
    match grid {
        Grid::Regular(g) => format!("level-{} regular", g.level()),
        Grid::Adaptive(g) => format!("adaptive (finest level {})", g.finest_level()),
    }
}

/// What a basis does at the cube's faces, for `sgrid info`.
fn about(basis: Basis) -> &'static str {
    match basis {
        Basis::Linear => "zero on the boundary",
        Basis::LinearBoundary => "with boundary points",
        Basis::ModLinear => "extrapolating to the boundary",
    }
}

/// Reads points of `dim` coordinates a line from the CSV file `points` (or
/// `-` for standard input; `#` starts a comment) and hands them to `flush`
/// in chunks (flat, `dim` numbers a point) with standard output: every
/// core evaluates a chunk, memory bounded however long the input.
fn eval_lines(
    points: &std::path::Path,
    dim: usize,
    mut flush: impl FnMut(&[f64], &mut dyn Write) -> Result<(), String>,
) -> Result<(), String> {
    let input: Box<dyn BufRead> = if points.as_os_str() == "-" {
        Box::new(std::io::stdin().lock())
    } else {
        let (file, _) = sparse_grid::input::open_regular(points)
            .map_err(|e| format!("{}: {e}", points.display()))?;
        Box::new(std::io::BufReader::new(file))
    };
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    const CHUNK: usize = 1 << 16;
    let mut chunk = Vec::with_capacity(CHUNK * dim);
    // A line holds at most 10 coordinates: 4 KiB is plenty, and bounds
    // what an endless line (`/dev/zero` on standard input) can cost.
    for (number, line) in sparse_grid::input::bounded_lines(input, 4096).enumerate() {
        let line = line.map_err(|e| format!("{}: {e}", points.display()))?;
        let content = line.split('#').next().unwrap_or("").trim();
        if content.is_empty() {
            continue;
        }
        let x = parse_coordinates(content, dim)
            .map_err(|problem| format!("{} line {}: {problem}", points.display(), number + 1))?;
        chunk.extend_from_slice(&x);
        if chunk.len() == CHUNK * dim {
            flush(&chunk, &mut out)?;
            chunk.clear();
        }
    }
    flush(&chunk, &mut out)?;
    out.flush().map_err(write_failed)
}

/// One value a line, with 17 significant digits.
fn write_values(out: &mut dyn Write, values: &[f64]) -> Result<(), String> {
    for value in values {
        writeln!(out, "{value:.16e}").map_err(write_failed)?;
    }
    Ok(())
}

fn write_failed(e: std::io::Error) -> String {
    format!("writing the values: {e}")
}

fn builtin(name: &str) -> Result<analytic::Field, String> {
    analytic::by_name(name).ok_or_else(|| {
        format!(
            "unknown function {name:?}: the built-in ones are {:?}",
            analytic::NAMES
        )
    })
}

/// `x,y,z` in the unit cube.
fn parse_point(text: &str) -> Result<[f64; 3], String> {
    let x = parse_coordinates(text, 3)?;
    Ok([x[0], x[1], x[2]])
}

/// `dim` comma-separated coordinates in the unit cube; a wrong count is
/// refused by name (for 3D as "expected x,y,z").
fn parse_coordinates(text: &str, dim: usize) -> Result<Vec<f64>, String> {
    let fields: Vec<&str> = text.split(',').map(str::trim).collect();
    if fields.len() != dim {
        return Err(match dim {
            3 => format!("expected x,y,z, got {text:?}"),
            _ => format!(
                "expected {dim} coordinates for a {dim}-dimensional grid, got {} in {text:?}",
                fields.len()
            ),
        });
    }
    (fields.iter())
        .map(|field| {
            let c: f64 = field
                .parse()
                .map_err(|_| format!("{field:?} is not a number"))?;
            match (0.0..=1.0).contains(&c) {
                true => Ok(c),
                false => Err(format!("{field} is outside the unit cube [0, 1]")),
            }
        })
        .collect()
}

/// SplitMix64: uniform in [0, 1), repeatable from the seed.
fn split_mix(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// Samples `f` on the grid of `level` with a progress bar on stderr
/// (hidden when stderr is not a terminal, or for grids under 2^20 points).
fn sample(basis: Basis, level: u32, f: &Field) -> Result<RegularGrid, sparse_grid::GridError> {
    let bar = indicatif::ProgressBar::hidden();
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} samples, eta {eta}",
        )
        .expect("a valid template"),
    );
    let grid = RegularGrid::sample(basis, level, f, |done, total| {
        if done == 0 && total >= 1 << 20 {
            bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
            bar.set_length(total as u64);
        }
        bar.set_position(done as u64);
    });
    bar.finish_and_clear();
    grid
}

/// The coarsest regular grid in `levels` whose finest subspaces
/// (`|l|_1 = n + 2`) have no surplus above `tolerance`: the usual
/// a-posteriori indicator of what a further level would still add. (With
/// the interior basis a field that is not 0 on the cube's faces keeps
/// surpluses of about half its boundary values at every level there.)
fn to_tolerance(
    basis: Basis,
    field: &Field,
    tolerance: f64,
    levels: std::ops::RangeInclusive<u32>,
) -> Result<RegularGrid, String> {
    let max_level = *levels.end();
    if !(tolerance > 0.0 && tolerance.is_finite()) {
        return Err(format!(
            "--tolerance must be a positive number, got {tolerance}"
        ));
    }
    let mut largest = f64::INFINITY;
    for level in levels {
        let grid = sample(basis, level, field).map_err(|e| e.to_string())?;
        let finest = level + 2;
        largest = grid
            .subspaces()
            .iter()
            .filter(|s| s.effective_level_sum() == finest)
            .flat_map(|s| &grid.coefficients()[s.offset..s.offset + s.num_points()])
            .fold(0.0f64, |m, c| m.max(c.abs()));
        if largest <= tolerance {
            return Ok(grid);
        }
    }
    Err(format!(
        "no level up to {max_level} reaches --tolerance {tolerance}: the finest surpluses are still {largest:.3e}; raise --max-level or the tolerance"
    ))
}
