//! `viewer --latency N`: how long a camera change takes to show. Sends `N`
//! view changes, alternating between two nearby views, and times each from
//! the send to the first pixel batch of its epoch, as a user dragging the
//! camera would feel it (through whatever tunnel lies between).

use crate::client::{self, Connection};
use anyhow::{bail, Context, Result};
use protocol::{Message, View};
use std::time::{Duration, Instant};

/// The latencies, in send order.
pub fn measure(
    address: &str,
    token: &str,
    rounds: u32,
    timeout: Duration,
) -> Result<Vec<Duration>> {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?
        .block_on(async {
            let mut connection = client::connect(address, token, timeout).await?;
            let base = first_view(&mut connection, timeout).await?;
            let mut nudged = base;
            nudged.camera.eye[0] += 1e-3;
            let mut latencies = Vec::with_capacity(rounds as usize);
            for round in 0..rounds {
                let view = if round % 2 == 0 { nudged } else { base };
                let sent = Instant::now();
                connection.send_view(view).await?;
                first_pixels_of(&mut connection, view, timeout).await?;
                latencies.push(sent.elapsed());
            }
            Ok(latencies)
        })
}

async fn next_message(connection: &mut Connection, timeout: Duration) -> Result<Message> {
    tokio::time::timeout(timeout, connection.reader.read_message())
        .await
        .context("timed out waiting for the relay")??
        .context("the relay closed the connection")
}

/// The view of the frame the relay is on.
async fn first_view(connection: &mut Connection, timeout: Duration) -> Result<View> {
    loop {
        if let Message::FrameStart(start) = next_message(connection, timeout).await? {
            return Ok(start.view);
        }
    }
}

/// Waits for the frame of `view` to start and its first pixels to arrive.
async fn first_pixels_of(connection: &mut Connection, view: View, timeout: Duration) -> Result<()> {
    let mut epoch = None;
    loop {
        match next_message(connection, timeout).await? {
            Message::FrameStart(start) if start.view == view => epoch = Some(start.epoch),
            Message::FrameStart(_) => epoch = None,
            Message::Pixels(batch) if Some(batch.epoch) == epoch => return Ok(()),
            Message::Error(error) => bail!("relay error: {}", error.message),
            _ => {}
        }
    }
}

/// `(median, p99, max)` of `latencies` (nearest rank).
pub fn summary(latencies: &[Duration]) -> (Duration, Duration, Duration) {
    let mut sorted = latencies.to_vec();
    sorted.sort_unstable();
    let rank =
        |q: f64| sorted[((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1];
    (
        rank(0.5),
        rank(0.99),
        *sorted.last().expect("at least one round"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_takes_nearest_ranks() {
        let ms = |v: u64| Duration::from_millis(v);
        let latencies: Vec<Duration> = (1..=100).rev().map(ms).collect();
        assert_eq!(summary(&latencies), (ms(50), ms(99), ms(100)));
        assert_eq!(summary(&[ms(7)]), (ms(7), ms(7), ms(7)));
    }
}
