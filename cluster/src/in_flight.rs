//! One message on its way, sent without blocking.

use crate::Job;
use mpi::request::{Request, StaticScope};
use mpi::traits::*;
use mpi::Tag;

/// Bytes on their way to a rank. MPI needs them until the send completes,
/// so they live in a leaked `'static` buffer, freed on drop if MPI is done
/// with them. Dropping never blocks: a send still pending then (its rank
/// has left, or the job is failing) keeps its buffer for good.
pub(crate) struct InFlight {
    request: Option<Request<'static, [u8], StaticScope>>,
    bytes: *mut [u8],
}

impl InFlight {
    pub(crate) fn start(job: &Job, rank: i32, tag: Tag, bytes: Vec<u8>) -> Self {
        let bytes = Box::into_raw(bytes.into_boxed_slice());
        // SAFETY: `bytes` stays allocated until the request has completed
        // (see `drop`); nothing writes to it meanwhile.
        let shared: &'static [u8] = unsafe { &*bytes };
        let request =
            job.world
                .process_at_rank(rank)
                .immediate_send_with_tag(StaticScope, shared, tag);
        Self {
            request: Some(request),
            bytes,
        }
    }

    /// Whether MPI is done with the bytes. Never blocks.
    pub(crate) fn is_done(&mut self) -> bool {
        match self.request.take().map(Request::test) {
            None | Some(Ok(_)) => true,
            Some(Err(pending)) => {
                self.request = Some(pending);
                false
            }
        }
    }

    /// Blocks until MPI is done with the bytes.
    pub(crate) fn wait(mut self) {
        if let Some(request) = self.request.take() {
            request.wait_without_status();
        }
    }
}

impl Drop for InFlight {
    fn drop(&mut self) {
        if !self.is_done() {
            std::mem::forget(self.request.take());
            return;
        }
        // SAFETY: the request has completed, so MPI no longer reads the
        // buffer, and `bytes` came from `Box::into_raw`.
        drop(unsafe { Box::from_raw(self.bytes) });
    }
}
