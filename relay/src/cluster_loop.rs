//! The relay's MPI thread: takes in the render ranks' pixels and hands view
//! changes to them. It polls rather than blocks, so that it can also watch
//! the channel from the async side, and sleeps briefly when idle, because
//! OpenMPI's blocking calls spin a core that the render ranks need.

use crate::frame_store::FrameStore;
use crate::ToCluster;
use anyhow::{bail, Result};
use cluster::{Command, Job, Report};
use std::sync::mpsc::{Receiver, TryRecvError};
use std::time::{Duration, Instant};

/// How long the loop sleeps when there was nothing to do: bounds the added
/// latency of a view change and of each batch.
const IDLE_SLEEP: Duration = Duration::from_micros(500);

/// After a batch, the loop only yields (no sleep) for this long: while
/// batches stream in, a sleep would let the ranks' shared-memory queues
/// fill up, and then they spin in MPI until the relay wakes. Ranks that
/// render real rays send a batch every few milliseconds, so the loop still
/// sleeps between them.
const STREAMING_WINDOW: Duration = Duration::from_micros(200);

/// Runs until a shutdown request, then tells every render rank to stop.
pub fn run(
    job: &Job,
    store: &FrameStore,
    requests: Receiver<ToCluster>,
    first_epoch: u64,
) -> Result<()> {
    let mut epoch = first_epoch;
    let mut last_report = Instant::now();
    loop {
        let mut busy = false;
        while let Some(report) = job.poll_report()? {
            busy = true;
            match report {
                Report::Pixels { from, batch } => {
                    if let Err(violation) = store.accept((from - 1) as u32, &batch) {
                        bail!("render rank broke the batch contract: {violation}");
                    }
                }
                Report::SceneInfo(_) => bail!("a second scene info arrived"),
            }
        }
        match requests.try_recv() {
            Ok(ToCluster::ViewChange {
                view,
                rendering: new_rendering,
            }) => {
                busy = true;
                epoch += 1;
                // No rendering: keep the current frame's.
                let rendering = new_rendering.unwrap_or_else(|| store.lock().rendering.clone());
                store.begin(epoch, view, rendering.clone());
                let command = Command::Render {
                    epoch,
                    view,
                    rendering,
                };
                for rank in 1..job.size {
                    job.send_command(rank, &command);
                }
            }
            Ok(ToCluster::Shutdown) | Err(TryRecvError::Disconnected) => break,
            Err(TryRecvError::Empty) => {}
        }
        if busy {
            last_report = Instant::now();
        } else if last_report.elapsed() < STREAMING_WINDOW {
            std::thread::yield_now();
        } else {
            std::thread::sleep(IDLE_SLEEP);
        }
    }
    for rank in 1..job.size {
        job.send_command(rank, &Command::Shutdown);
    }
    Ok(())
}
