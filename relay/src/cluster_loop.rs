//! The relay's MPI thread: takes in the render ranks' pixels and hands view
//! changes to them. It polls rather than blocks, so that it can also watch
//! the channel from the async side, and sleeps briefly when idle, because
//! OpenMPI's blocking calls spin a core that the render ranks need.

use crate::frame_store::FrameStore;
use crate::requests::{Requests, ToCluster, ViewRequest};
use anyhow::{bail, Result};
use cluster::{Command, CommandSender, Job, Report};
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

/// How long the render ranks have to say goodbye once told to stop; a
/// rank renders one ray between looks at its commands.
const SHUTDOWN_LIMIT: Duration = Duration::from_secs(20);

/// Runs until a shutdown request (or a render rank leaving on its own),
/// then stops every render rank.
pub fn run(job: &Job, store: &FrameStore, requests: &Requests, first_epoch: u64) -> Result<()> {
    let mut epoch = first_epoch;
    let mut last_report = Instant::now();
    let mut commands = CommandSender::new(job);
    'serving: loop {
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
                // It was signalled and waited in vain for the relay's word:
                // the job is ending, and frames can no longer complete.
                Report::Goodbye { from } => {
                    tracing::warn!("render rank {from} left the job; stopping the others");
                    commands.rank_left(from);
                    break 'serving;
                }
            }
        }
        commands.progress();
        match requests.take() {
            Some(ToCluster::ViewChange(ViewRequest {
                view,
                rendering,
                slots,
            })) => {
                busy = true;
                epoch += 1;
                let selector = slots.selector;
                store.begin(epoch, view, rendering.clone(), slots);
                let command = Command::Render {
                    epoch,
                    view,
                    rendering,
                    selector,
                };
                commands.send_to_all(&command);
            }
            Some(ToCluster::Shutdown) => break,
            None => {}
        }
        if busy {
            last_report = Instant::now();
        } else if last_report.elapsed() < STREAMING_WINDOW {
            std::thread::yield_now();
        } else {
            std::thread::sleep(IDLE_SLEEP);
        }
    }
    shut_down(job, commands)
}

/// Tells every render rank to stop, and takes in (and drops) whatever they
/// still send until each has said goodbye: a rank waiting for its last
/// batch to be taken sees the command only after that, and MPI_Finalize
/// waits for every rank.
fn shut_down(job: &Job, mut commands: CommandSender) -> Result<()> {
    commands.send_to_all(&Command::Shutdown);
    let deadline = Instant::now() + SHUTDOWN_LIMIT;
    loop {
        while let Some(report) = job.poll_report()? {
            if let Report::Goodbye { from } = report {
                commands.rank_left(from);
            }
        }
        let delivered = commands.progress();
        let staying = commands.staying();
        if delivered && staying.is_empty() {
            return Ok(());
        }
        if Instant::now() > deadline {
            bail!("render ranks {staying:?} did not stop within {SHUTDOWN_LIMIT:?}");
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}
