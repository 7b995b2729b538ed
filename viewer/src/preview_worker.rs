//! Preview reconstruction off the UI thread. Pull-push over a large frame
//! takes tens of milliseconds (about 45 ms at 1024 x 1024 here), more than a
//! display frame, so the UI hands a copy of the received pixels to this
//! worker and shows each finished preview when it comes back; it never
//! waits for one. At most one job is in flight, so previews follow the
//! stream at the worker's pace and stale work never piles up; and after each
//! job the worker rests [`REST`] times as long as the job took, so that it
//! uses at most a third of a core (`scripts/bench-viewer-idle.sh`): on a
//! machine shared with render ranks, the window must not take their CPU.
//! At 1024 x 1024 that is about 7 previews a second, at 512 x 512 about 30.

use eframe::egui;
use protocol::preview::{reconstruct, Fill};
use std::sync::mpsc;

/// A finished preview of frame `epoch`.
pub struct Preview {
    pub epoch: u64,
    /// How many of the frame's pixels it was made of (the slice player
    /// steps on what is on screen, not on what has arrived).
    pub pixels: u64,
    pub image: egui::ColorImage,
}

struct Job {
    epoch: u64,
    pixels: u64,
    width: u32,
    height: u32,
    rgba: Vec<u8>,
    received: Vec<bool>,
    fill: Fill,
}

/// The worker's rest after a job, in multiples of the job's time.
pub const REST: u32 = 2;

pub struct PreviewWorker {
    jobs: mpsc::Sender<Job>,
    done: mpsc::Receiver<Preview>,
    in_flight: bool,
}

impl PreviewWorker {
    /// Starts the worker; it asks `ctx` for a repaint when a preview is ready.
    pub fn start(ctx: egui::Context) -> Self {
        let (jobs, job_rx) = mpsc::channel::<Job>();
        let (done_tx, done) = mpsc::channel();
        std::thread::Builder::new()
            .name("viewer-preview".into())
            .spawn(move || {
                for job in job_rx {
                    let started = std::time::Instant::now();
                    let rgba =
                        reconstruct(job.fill, job.width, job.height, &job.rgba, &job.received);
                    let size = [job.width as usize, job.height as usize];
                    let image = egui::ColorImage::from_rgba_unmultiplied(size, &rgba);
                    if done_tx
                        .send(Preview {
                            epoch: job.epoch,
                            pixels: job.pixels,
                            image,
                        })
                        .is_err()
                    {
                        return;
                    }
                    ctx.request_repaint();
                    std::thread::sleep(started.elapsed() * REST);
                }
            })
            .expect("spawning the preview thread");
        Self {
            jobs,
            done,
            in_flight: false,
        }
    }

    pub fn is_busy(&self) -> bool {
        self.in_flight
    }

    /// Queues a preview of this frame unless one is being made.
    pub fn request(&mut self, frame: &protocol::assemble::FrameAssembler, fill: Fill) -> bool {
        if self.in_flight {
            return false;
        }
        let view = frame.start.view;
        let job = Job {
            epoch: frame.epoch(),
            pixels: frame.done,
            width: view.width,
            height: view.height,
            rgba: frame.rgba.clone(),
            received: frame.received().to_vec(),
            fill,
        };
        self.in_flight = self.jobs.send(job).is_ok();
        self.in_flight
    }

    /// The finished preview, if one came back since the last call.
    pub fn take(&mut self) -> Option<Preview> {
        let preview = self.done.try_recv().ok()?;
        self.in_flight = false;
        Some(preview)
    }
}
