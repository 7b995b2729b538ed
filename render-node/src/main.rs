//! `render-node`: one render rank of a sparsecast MPI job. Start it with the
//! relay as rank 0: `mpirun -n 1 relay : -n N render-node`.

use anyhow::{bail, Result};
use clap::Parser;
use render_node::{rank, scene::Scene};
use std::time::Duration;

#[derive(Parser, Debug)]
#[command(
    version,
    about = "A render rank of a sparsecast MPI job (the relay is rank 0)"
)]
struct Args {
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

fn main() -> Result<()> {
    let args = Args::parse();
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
