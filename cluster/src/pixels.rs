//! A render rank's pixel batches on their way to the relay.

use crate::in_flight::InFlight;
use crate::{tag, Job, RELAY_RANK};
use protocol::PixelBatch;

/// Sends batches without waiting for the relay to take each one: a
/// blocking send above MPI's eager limit would hold the rank until the
/// relay's next receive, while it could be rendering the next batch. One
/// batch is in flight at most (a batch takes milliseconds to render, so the
/// previous one is long gone by then), and MPI keeps them in order.
pub struct PixelSender<'j> {
    job: &'j Job,
    in_flight: Option<InFlight>,
}

impl<'j> PixelSender<'j> {
    pub fn new(job: &'j Job) -> Self {
        Self {
            job,
            in_flight: None,
        }
    }

    /// Hands `batch` to MPI, once the previous batch has gone.
    pub fn send(&mut self, batch: &PixelBatch) {
        self.finish();
        let mut body = bytes::BytesMut::with_capacity(batch.rgba.len() + 32);
        protocol::frame::encode_pixels_body(batch, &mut body);
        self.in_flight = Some(InFlight::start(
            self.job,
            RELAY_RANK,
            tag::PIXELS,
            body.into(),
        ));
    }

    /// The rank's last message: waits until the relay has taken the last
    /// batch (it always takes batches, also while it shuts down), then says
    /// goodbye. No send may be pending at MPI_Finalize.
    pub fn say_goodbye(mut self) {
        self.finish();
        self.job.say_goodbye();
    }

    fn finish(&mut self) {
        if let Some(in_flight) = self.in_flight.take() {
            in_flight.wait();
        }
    }
}
