//! The loop of one render rank: render the current epoch's rays in the
//! assigned coarse-to-fine order, stream them in batches, and drop
//! everything the moment the relay announces a new epoch.

use crate::camera::CameraRays;
use crate::model::Model;
use crate::scene::Scene;
use crate::shading::Trace;
use anyhow::{Context, Result};
use cluster::{Command, Job, PixelSender, SceneInfo};
use protocol::order::{PixelOrder, Selector, Slots};
use protocol::{PixelBatch, Rendering, View};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// After SIGTERM or SIGINT, how long a rank waits for the relay's shutdown
/// command before it finalizes on its own.
const SHUTDOWN_GRACE: Duration = Duration::from_secs(10);

/// Batches double after each one sent, up to this many times the first:
/// the first pixels of a new view go out after a few rays, and a frame
/// under way costs the relay one message per thousands of rays, not per
/// hundreds (`scripts/bench-ingest.sh`).
pub const BATCH_GROWTH: usize = 16;

/// How many rays the next batch may hold.
struct BatchLimit {
    current: usize,
    max: usize,
}

impl BatchLimit {
    /// Starts at `first`; never more than one wire frame of `format` holds.
    fn new(first: usize, format: protocol::PixelFormat) -> Self {
        let cap = protocol::frame::max_batch_pixels(format);
        Self {
            current: first.min(cap),
            max: (first * BATCH_GROWTH).min(cap),
        }
    }

    fn get(&self) -> usize {
        self.current
    }

    fn grow(&mut self) {
        self.current = (self.current * 2).min(self.max);
    }
}

#[derive(Clone, Debug)]
pub struct RankOptions {
    /// A frame's first batch is sent when it holds this many pixels (later
    /// ones when they hold up to [`BATCH_GROWTH`] times as many)...
    pub batch_pixels: usize,
    /// ...or when its oldest pixel is this old, so previews flow early.
    pub batch_interval: Duration,
    /// Fault injection for tests: panic after this many rays.
    pub panic_after_rays: Option<u64>,
    /// Benchmark of the relay's ingest: send a constant pixel per ray
    /// without tracing it, so that the ranks send as fast as MPI allows.
    pub flood: bool,
}

/// How a frame ended (once a frame: its size does not matter).
#[allow(clippy::large_enum_variant)]
enum Ended {
    Complete,
    Interrupted(Command),
}

struct RenderRank<'a> {
    job: &'a Job,
    pixels: PixelSender<'a>,
    model: Model,
    /// The current frame's shading and tolerances (the model keeps the
    /// subspaces they need: `Model::prepare`).
    rendering: Rendering,
    options: RankOptions,
    /// The order depends only on the image size: kept across epochs.
    order: PixelOrder,
    rays_rendered: u64,
    /// Set by SIGTERM/SIGINT (a batch system or a user signalling every
    /// process of the job): the rank stops rendering and waits for the
    /// relay to end the job, so that every rank leaves through MPI_Finalize.
    interrupted: Arc<AtomicBool>,
    /// Signalled, the rank waited in vain for the relay's shutdown and
    /// leaves on its own.
    left_alone: bool,
}

/// Runs until the relay says shut down.
pub fn run(job: &Job, scene: &Scene, options: RankOptions) -> Result<()> {
    let model = scene
        .build_model()
        .context("building the scene's sparse grid")?;
    let rendering = scene.rendering();
    if job.rank == cluster::RELAY_RANK + 1 {
        job.send_scene_info(&SceneInfo {
            view: scene.view,
            rendering: rendering.clone(),
            dataset: protocol::DatasetFacts {
                world_box: Some(scene.world_box),
                source: Some(scene.data_source()),
                fitted: Some(scene.fitted(&model)),
                ..model.facts(scene.description())
            },
            world_box: [scene.world_box.min, scene.world_box.max],
        });
    }
    let interrupted = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(signal, interrupted.clone())
            .context("installing signal handlers")?;
    }
    let mut rank = RenderRank {
        job,
        pixels: PixelSender::new(job),
        model,
        rendering: rendering.clone(),
        options,
        order: PixelOrder::new(0, 0),
        rays_rendered: 0,
        interrupted,
        left_alone: false,
    };
    // Epoch 0's assignment is resolved here; the relay resolves the same
    // (`best` is reproducible) and sends later epochs' with their command.
    let mut next = Command::Render {
        epoch: 0,
        view: scene.view,
        rendering,
        selector: Selector::Best,
    };
    loop {
        let (epoch, view, selector) = match next {
            Command::Render {
                epoch,
                view,
                rendering,
                selector,
            } => {
                // What the walk keeps is selected per frame (`Model::prepare`
                // in `render_frame`, cheap when nothing changed): it depends
                // on the tolerances, on the shading under a display
                // tolerance, on a reduction and, for X-ray, on the rays'
                // directions.
                rank.rendering = rendering;
                (epoch, view, selector)
            }
            Command::Shutdown => {
                let left_alone = rank.left_alone;
                rank.pixels.say_goodbye();
                if left_alone {
                    // The relay answers a goodbye with a shutdown; until
                    // then it may still be sending this rank a view.
                    job.wait_for_shutdown(SHUTDOWN_GRACE)?;
                }
                return Ok(());
            }
        };
        next = match rank.render_frame(epoch, &view, selector)? {
            Ended::Interrupted(command) => command,
            Ended::Complete => rank.wait_for_command()?,
        };
    }
}

impl RenderRank<'_> {
    fn wait_for_command(&mut self) -> Result<Command> {
        let mut interrupted_at = None;
        loop {
            if let Some(command) = self.job.poll_command()? {
                return Ok(command);
            }
            if self.interrupted.load(Ordering::Relaxed) {
                let since = *interrupted_at.get_or_insert_with(Instant::now);
                if since.elapsed() > SHUTDOWN_GRACE {
                    self.left_alone = true;
                    return Ok(Command::Shutdown);
                }
            }
            // OpenMPI's blocking probe would spin a core the other ranks need.
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    fn render_frame(&mut self, epoch: u64, view: &View, selector: Selector) -> Result<Ended> {
        // The relay validates views before it sends them; a failure here is
        // a bug, reported loudly rather than rendered as garbage.
        let camera = CameraRays::new(view).map_err(anyhow::Error::msg)?;
        self.model.prepare(&self.rendering, view)?;
        if (self.order.width, self.order.height) != (view.width, view.height) {
            self.order = PixelOrder::new(view.width, view.height);
        }
        let me = (self.job.rank - 1) as u32;
        let slots = Slots::with_order(&self.order, self.job.render_ranks(), selector);
        let mut limit = BatchLimit::new(self.options.batch_pixels, view.pixel_format);
        let mut batch = PixelBatch {
            epoch,
            rank: me,
            first_slot: 0,
            format: view.pixel_format,
            rgba: Vec::with_capacity(limit.max * view.pixel_format.bytes_per_pixel()),
        };
        if self.options.flood {
            return self.flood_frame(&slots, batch, limit);
        }
        let mut batch_started = Instant::now();
        for slot in 0..slots.count() {
            if let Some(command) = self.job.poll_command()? {
                return Ok(Ended::Interrupted(command));
            }
            if self.interrupted.load(Ordering::Relaxed) {
                return Ok(Ended::Interrupted(self.wait_for_command()?));
            }
            let Some(position) = slots.position(me, slot) else {
                continue; // only in the last, partial slot
            };
            let pixel = self.order.pixel(position);
            let ray = camera.ray(pixel % view.width, pixel / view.width);
            self.rendering.shading.shade_into(
                &self.model,
                &ray,
                view.pixel_format,
                &mut batch.rgba,
            );
            self.count_ray();
            if batch.count() as usize >= limit.get()
                || batch_started.elapsed() >= self.options.batch_interval
            {
                self.pixels.send(&batch);
                batch.first_slot += batch.count();
                batch.rgba.clear();
                batch_started = Instant::now();
                limit.grow();
            }
        }
        if batch.count() > 0 {
            self.pixels.send(&batch);
        }
        Ok(Ended::Complete)
    }

    /// The ingest benchmark's frame: this rank's share as whole batches of
    /// a constant pixel, as fast as MPI takes them, checking for a new view
    /// between batches.
    fn flood_frame(
        &mut self,
        slots: &Slots,
        mut batch: PixelBatch,
        mut limit: BatchLimit,
    ) -> Result<Ended> {
        let rays = slots.rays_of(batch.rank);
        let mut pixel = Vec::new();
        batch
            .format
            .push([128, 128, 128, 255], [0.5; 4], &mut pixel);
        while (batch.first_slot as u64) < rays {
            if let Some(command) = self.job.poll_command()? {
                return Ok(Ended::Interrupted(command));
            }
            let count = (rays - batch.first_slot as u64).min(limit.get() as u64) as usize;
            batch.rgba.clear();
            for _ in 0..count {
                batch.rgba.extend_from_slice(&pixel);
            }
            self.pixels.send(&batch);
            batch.first_slot += count as u32;
            limit.grow();
        }
        Ok(Ended::Complete)
    }

    fn count_ray(&mut self) {
        self.rays_rendered += 1;
        if Some(self.rays_rendered) == self.options.panic_after_rays {
            panic!(
                "injected fault: rank {} panics after {} rays, as asked",
                self.job.rank, self.rays_rendered
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batches_start_small_grow_sixteen_fold_and_always_fit_a_frame() {
        let mut limit = BatchLimit::new(256, protocol::PixelFormat::Rgba8);
        let sizes: Vec<usize> = (0..7)
            .map(|_| {
                let size = limit.get();
                limit.grow();
                size
            })
            .collect();
        assert_eq!(sizes, [256, 512, 1024, 2048, 4096, 4096, 4096]);
        let float = BatchLimit::new(65536, protocol::PixelFormat::Rgba8Float);
        let cap = protocol::frame::max_batch_pixels(protocol::PixelFormat::Rgba8Float);
        assert_eq!((float.get(), float.max), (cap, cap));
    }
}
