//! `render-node`: one render rank of a sparsecast MPI job. Start it with the
//! relay as rank 0: `mpirun -n 1 relay : -n N render-node`.

use anyhow::{bail, Result};
use clap::Parser;
use protocol::order::Selector;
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
    /// Send a batch once it holds this many pixels.
    #[arg(long, default_value_t = 256, value_parser = clap::value_parser!(u32).range(1..=65536))]
    batch_pixels: u32,
    /// Send a batch once its oldest pixel is this many milliseconds old.
    #[arg(long, default_value_t = 20)]
    batch_ms: u64,
    /// Test hook: panic after rendering this many rays.
    #[arg(long, hide = true)]
    panic_after_rays: Option<u64>,
}

/// Tools that run without MPI.
#[derive(clap::Subcommand, Debug)]
enum Tool {
    /// Show the pixel order and rank assignment of an image size and rank count.
    Order(OrderArgs),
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
    /// Selection function i~: const, linear, digit_sum or adaptive.
    #[arg(long, default_value = "adaptive", value_parser = parse_selector)]
    selector: Selector,
    /// Write `order,rank,x,y` per pixel to this CSV file.
    #[arg(long)]
    dump: Option<std::path::PathBuf>,
    /// Draw each pixel in its rank's colour to this PNG file.
    #[arg(long)]
    png: Option<std::path::PathBuf>,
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

fn main() -> Result<()> {
    let args = Args::parse();
    if let Some(Tool::Order(order_args)) = &args.command {
        return order(order_args);
    }
    let job = cluster::start("render-node")?;
    if job.rank == cluster::RELAY_RANK || job.size < 2 {
        bail!(
            "render-node must not be rank 0: start the relay first, as in `mpirun -n 1 relay : -n N render-node` (this is rank {} of {})",
            job.rank,
            job.size
        );
    }
    let scene_bytes = job.broadcast_bytes(Vec::new());
    let options = rank::RankOptions {
        batch_pixels: args.batch_pixels as usize,
        batch_interval: Duration::from_millis(args.batch_ms),
        panic_after_rays: args.panic_after_rays,
    };
    let result = Scene::from_bytes(&scene_bytes).and_then(|scene| rank::run(&job, &scene, options));
    cluster::abort_on_error(result, "render-node");
    Ok(())
}
