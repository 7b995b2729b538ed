//! The current epoch's frame as the relay holds it: per render rank, the RGBA
//! of its rays so far, in slot order. A rank's rays arrive in order (MPI does
//! not overtake between one pair of ranks), so each rank's share is a
//! growing prefix, and a viewer's progress is one cursor per rank. That makes
//! coalescing free: however slow a viewer is, it just reads further along the
//! same buffers, and the relay's memory is one frame, not one per viewer.

use protocol::order::{Selector, Slots};
use protocol::{FrameDone, FrameStart, Message, PixelBatch, Progress, Rendering, View};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};
use tokio::sync::watch;

#[derive(Debug)]
pub struct FrameState {
    pub epoch: u64,
    pub view: View,
    pub rendering: Rendering,
    pub slots: Slots,
    /// `rank_rgba[r]` holds rank r's first rays, in the view's pixel format.
    rank_rgba: Vec<Vec<u8>>,
    pub done: u64,
    started: Instant,
    /// When the first batch came in: rays/s counts from here, so that the
    /// first frame's rate does not include the job's start-up.
    first_batch: Option<Instant>,
    pub elapsed: Option<Duration>,
}

impl FrameState {
    /// An empty frame; `slots` is its assignment, already resolved (this
    /// runs on the MPI thread, which must not stall).
    fn new(epoch: u64, view: View, rendering: Rendering, slots: Slots) -> Self {
        Self {
            epoch,
            view,
            rendering,
            rank_rgba: vec![Vec::new(); slots.ranks as usize],
            slots,
            done: 0,
            started: Instant::now(),
            first_batch: None,
            elapsed: None,
        }
    }

    pub fn frame_start(&self) -> FrameStart {
        FrameStart {
            epoch: self.epoch,
            view: self.view,
            rendering: self.rendering.clone(),
            render_ranks: self.slots.ranks,
            selector: self.slots.selector,
        }
    }

    /// Progress as told to a client that has been sent `sent` pixels.
    pub fn progress(&self, sent: u64) -> Progress {
        let first = self.first_batch.unwrap_or(self.started);
        let end = self.elapsed.map_or_else(Instant::now, |e| self.started + e);
        let seconds = end.saturating_duration_since(first).as_secs_f64();
        Progress {
            epoch: self.epoch,
            done: sent,
            total: self.slots.pixels,
            rank_done: (0..self.rank_rgba.len()).map(|r| self.rays_of(r)).collect(),
            rays_per_second: if seconds > 0.0 {
                self.done as f64 / seconds
            } else {
                0.0
            },
        }
    }

    pub fn rays_of(&self, rank: usize) -> u64 {
        (self.rank_rgba[rank].len() / self.view.pixel_format.bytes_per_pixel()) as u64
    }

    pub fn is_complete(&self) -> bool {
        self.done == self.slots.pixels
    }

    /// Stores a batch of render rank `rank`. A batch of another epoch is
    /// stale and dropped (`Ok(false)`); one that does not continue the rank's
    /// prefix or overruns its share is a protocol violation.
    pub fn accept(&mut self, rank: u32, batch: &PixelBatch) -> Result<bool, String> {
        if batch.epoch != self.epoch {
            return Ok(false);
        }
        let r = rank as usize;
        if batch.format != self.view.pixel_format {
            return Err(format!(
                "rank {rank} sent {:?} pixels for a {:?} frame",
                batch.format, self.view.pixel_format
            ));
        }
        if batch.rank != rank || r >= self.rank_rgba.len() {
            return Err(format!(
                "rank {rank} sent a batch labelled rank {}",
                batch.rank
            ));
        }
        let have = self.rays_of(r);
        if batch.first_slot as u64 != have {
            return Err(format!(
                "rank {rank} sent slot {} but {} rays were expected first",
                batch.first_slot, have
            ));
        }
        if have + batch.count() as u64 > self.slots.rays_of(rank) {
            return Err(format!(
                "rank {rank} sent more than its {} rays",
                self.slots.rays_of(rank)
            ));
        }
        self.first_batch.get_or_insert_with(Instant::now);
        self.rank_rgba[r].extend_from_slice(&batch.rgba);
        self.done += batch.count() as u64;
        if self.is_complete() {
            self.elapsed = Some(self.started.elapsed());
        }
        Ok(true)
    }
}

/// The shared frame plus a change counter that wakes the client writers.
pub struct FrameStore {
    state: Mutex<FrameState>,
    changed: watch::Sender<u64>,
}

impl FrameStore {
    /// The store of the first frame, whose assignment it resolves (the
    /// relay does so before it serves anyone).
    pub fn new(epoch: u64, view: View, rendering: Rendering, render_ranks: u32) -> Self {
        let slots = Slots::new(view.width, view.height, render_ranks, Selector::Best);
        Self {
            state: Mutex::new(FrameState::new(epoch, view, rendering, slots)),
            changed: watch::Sender::new(0),
        }
    }

    pub fn lock(&self) -> MutexGuard<'_, FrameState> {
        // A poisoned lock means a panic elsewhere, which aborts the process
        // (panic = "abort"); there is nothing to recover.
        self.state.lock().expect("frame store lock")
    }

    fn notify(&self) {
        self.changed.send_modify(|version| *version += 1);
    }

    /// Starts a new epoch: every pixel of the old one is forgotten at once.
    /// `slots` comes resolved (see `Shared::resolve_slots`), so neither the
    /// MPI thread nor the writers are held up by it.
    pub fn begin(&self, epoch: u64, view: View, rendering: Rendering, slots: Slots) {
        let next = FrameState::new(epoch, view, rendering, slots);
        let old = std::mem::replace(&mut *self.lock(), next);
        self.notify();
        // The old frame's buffers are freed outside the lock.
        drop(old);
    }

    pub fn accept(&self, rank: u32, batch: &PixelBatch) -> Result<bool, String> {
        let stored = self.lock().accept(rank, batch)?;
        if stored {
            self.notify();
        }
        Ok(stored)
    }

    pub fn subscribe(&self) -> watch::Receiver<u64> {
        self.changed.subscribe()
    }

    /// Wakes every writer so that it notices the shutdown.
    pub fn close(&self) {
        self.notify();
    }
}

/// Progress messages to one viewer are at least this far apart: per write
/// they would cost a tenth of a byte per pixel (more with many ranks, whose
/// per-rank counts they carry), and the viewer counts pixels itself anyway;
/// four a second is enough for the percentage and the rank figures.
pub const PROGRESS_INTERVAL: Duration = Duration::from_millis(250);

/// How far one viewer has been sent the current frame.
#[derive(Debug, Default)]
pub struct ClientCursor {
    epoch: Option<u64>,
    sent: Vec<u64>,
    done_sent: bool,
    last_progress: Option<Instant>,
}

impl ClientCursor {
    /// Appends to `out` what this viewer has not seen yet, at most about
    /// `budget` bytes of pixels; returns true if more is pending.
    pub fn collect(&mut self, state: &FrameState, budget: usize, out: &mut Vec<Message>) -> bool {
        if self.epoch != Some(state.epoch) {
            self.epoch = Some(state.epoch);
            self.sent = vec![0; state.slots.ranks as usize];
            self.done_sent = false;
            out.push(Message::FrameStart(state.frame_start()));
        }
        let format = state.view.pixel_format;
        let size = format.bytes_per_pixel();
        let mut room = budget / size;
        let mut sent_any = false;
        for rank in 0..self.sent.len() {
            let have = state.rays_of(rank);
            while self.sent[rank] < have && room > 0 {
                let count = (have - self.sent[rank])
                    .min(room as u64)
                    .min(protocol::frame::max_batch_pixels(format) as u64);
                let from = self.sent[rank] as usize * size;
                out.push(Message::Pixels(PixelBatch {
                    epoch: state.epoch,
                    rank: rank as u32,
                    first_slot: self.sent[rank] as u32,
                    format,
                    rgba: state.rank_rgba[rank][from..from + count as usize * size].to_vec(),
                }));
                self.sent[rank] += count;
                room -= count as usize;
                sent_any = true;
            }
        }
        let sent: u64 = self.sent.iter().sum();
        let progress_due = self
            .last_progress
            .is_none_or(|at| at.elapsed() >= PROGRESS_INTERVAL);
        // The last progress of a frame always goes out: it says "all sent".
        if sent_any && (progress_due || sent == state.slots.pixels) {
            self.last_progress = Some(Instant::now());
            out.push(Message::Progress(state.progress(sent)));
        }
        if sent == state.slots.pixels && !self.done_sent {
            self.done_sent = true;
            out.push(Message::FrameDone(FrameDone {
                epoch: state.epoch,
                pixels: sent,
                elapsed_ms: state.elapsed.map_or(0, |e| e.as_millis() as u64),
            }));
        }
        sent < state.done
    }
}

#[cfg(test)]
mod tests;
