//! `sgrid`: build, inspect and evaluate sparsecast grid files (`.sgrid`,
//! see `sparse_grid::file`).

use clap::{Parser, Subcommand};
use sparse_grid::{analytic, file, RegularGrid};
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
}

#[derive(Subcommand)]
enum Command {
    /// Sample a built-in function on the regular grid of a level and
    /// hierarchize it into a grid file.
    Build {
        /// One of the built-in functions (`sgrid build --function list`).
        #[arg(long)]
        function: String,
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..=20))]
        level: u32,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Basis, storage, level, points, subspaces and value bounds of a file.
    Info { file: PathBuf },
    /// The interpolant's value and gradient at a point of the unit cube.
    Eval {
        file: PathBuf,
        #[arg(num_args = 3, value_names = ["X", "Y", "Z"], allow_negative_numbers = true)]
        point: Vec<f64>,
    },
}

fn main() {
    if let Err(error) = run(Args::parse()) {
        eprintln!("sgrid: {error}");
        std::process::exit(1);
    }
}

fn run(args: Args) -> Result<(), String> {
    match args.command {
        Command::Build {
            function,
            level,
            output,
        } => {
            let f = analytic::by_name(&function).ok_or_else(|| {
                format!(
                    "unknown function {function:?}: the built-in ones are {:?}",
                    analytic::NAMES
                )
            })?;
            let started = Instant::now();
            let grid = RegularGrid::from_function(level, f).map_err(|e| e.to_string())?;
            file::save(&grid, &output).map_err(|e| format!("{}: {e}", output.display()))?;
            println!(
                "{function} on the level-{level} regular grid: {} points in {:.2} s; wrote {}",
                grid.num_points(),
                started.elapsed().as_secs_f64(),
                output.display()
            );
        }
        Command::Info { file: path } => {
            let grid = file::load(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            let mut nodal = grid.clone();
            nodal.dehierarchize();
            let (low, high) = nodal
                .coefficients()
                .iter()
                .fold((f64::MAX, f64::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
            println!("{}", path.display());
            println!("  basis      linear (zero on the boundary; SG++ `linear`)");
            println!(
                "  storage    regular, compact layout (format version {})",
                file::VERSION
            );
            println!("  level      {}", grid.level());
            println!("  points     {}", grid.num_points());
            println!("  subspaces  {}", grid.subspaces().len());
            println!("  values     {low:.6e} .. {high:.6e} at the grid points");
            println!(
                "  |f| <=     {:.6e} anywhere (sum of largest surpluses)",
                grid.magnitude_bound()
            );
        }
        Command::Eval { file: path, point } => {
            let grid = file::load(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            let x = [point[0], point[1], point[2]];
            if x.iter().any(|c| !(0.0..=1.0).contains(c)) {
                return Err(format!("the point {x:?} is outside the unit cube [0, 1]^3"));
            }
            let (value, gradient) = grid.evaluate_with_gradient(x);
            println!("f{x:?} = {value:.17e}");
            println!(
                "grad f = [{:.17e}, {:.17e}, {:.17e}]",
                gradient[0], gradient[1], gradient[2]
            );
        }
    }
    Ok(())
}
