//! `viewer --latency N`: how long a camera change takes to show. Sends `N`
//! view changes, alternating between two nearby views, and times each from
//! the send to the first pixel batch of its epoch, as a user dragging the
//! camera would feel it (through whatever tunnel lies between). With
//! `--latency-of slice`, the changes move the first sliced axis of data of
//! more than three axes between 0.3 and 0.7 instead: every rank reduces its
//! grid anew before the first pixel.

use crate::client::{self, Connection};
use anyhow::{bail, Context, Result};
use protocol::rendering::AxisUse;
use protocol::{Message, Reduction, Rendering, View, ViewChange};
use std::time::{Duration, Instant};

/// What a latency round changes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Change {
    /// The camera, by a thousandth of the box.
    Camera,
    /// The first sliced axis of the data (more than three axes).
    Slice,
}

/// The latencies, in send order.
pub fn measure(
    address: &str,
    token: &str,
    rounds: u32,
    change: Change,
    timeout: Duration,
) -> Result<Vec<Duration>> {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?
        .block_on(async {
            let mut connection = client::connect(address, token, timeout).await?;
            let dimensions = connection
                .welcome
                .dataset
                .as_ref()
                .map_or(3, |d| d.dimensions);
            let (base, rendering) = first_frame(&mut connection, Instant::now() + timeout).await?;
            let changes = match change {
                Change::Camera => {
                    let mut nudged = base;
                    nudged.camera.eye[0] += 1e-3;
                    [(nudged, None), (base, None)]
                }
                Change::Slice => {
                    let [a, b] = slices(&rendering, dimensions as usize)?;
                    [(base, Some(a)), (base, Some(b))]
                }
            };
            let mut latencies = Vec::with_capacity(rounds as usize);
            for round in 0..rounds {
                let (view, rendering) = changes[round as usize % 2].clone();
                let sent = Instant::now();
                connection
                    .send_change(ViewChange {
                        view,
                        rendering: rendering.clone(),
                    })
                    .await?;
                let deadline = sent + timeout;
                first_pixels_of(&mut connection, view, rendering.as_ref(), deadline).await?;
                latencies.push(sent.elapsed());
            }
            Ok(latencies)
        })
}

/// `rendering` with its first sliced axis at 0.3, and at 0.7.
fn slices(rendering: &Rendering, dimensions: usize) -> Result<[Rendering; 2]> {
    let reduction =
        (rendering.reduction.clone()).unwrap_or_else(|| Reduction::first_three(dimensions, 0.5));
    let Some(axis) = (reduction.axes.iter()).position(|a| matches!(a, AxisUse::Slice(_))) else {
        bail!("--latency-of slice needs data of more than three axes with a sliced axis");
    };
    let at = |value: f64| {
        let mut moved = reduction.clone();
        moved.axes[axis] = AxisUse::Slice(value);
        Rendering {
            reduction: Some(moved),
            ..rendering.clone()
        }
    };
    Ok([at(0.3), at(0.7)])
}

/// The next message, if it comes before `deadline`: the deadline bounds
/// what is waited for in all (a relay that keeps sending other messages
/// does not extend it), not the gaps between messages.
async fn next_message(connection: &mut Connection, deadline: Instant) -> Result<Message> {
    let left = deadline.saturating_duration_since(Instant::now());
    if left.is_zero() {
        bail!("timed out waiting for the relay");
    }
    tokio::time::timeout(left, connection.reader.read_message())
        .await
        .context("timed out waiting for the relay")??
        .context("the relay closed the connection")
}

/// The view and rendering of the frame the relay is on.
async fn first_frame(connection: &mut Connection, deadline: Instant) -> Result<(View, Rendering)> {
    loop {
        if let Message::FrameStart(start) = next_message(connection, deadline).await? {
            return Ok((start.view, start.rendering));
        }
    }
}

/// Waits for the frame of `view` (and `rendering`, if given) to start and
/// its first pixels to arrive.
async fn first_pixels_of(
    connection: &mut Connection,
    view: View,
    rendering: Option<&Rendering>,
    deadline: Instant,
) -> Result<()> {
    let mut epoch = None;
    loop {
        match next_message(connection, deadline).await? {
            Message::FrameStart(start)
                if start.view == view && rendering.is_none_or(|r| *r == start.rendering) =>
            {
                epoch = Some(start.epoch)
            }
            Message::FrameStart(_) => epoch = None,
            Message::Pixels(batch) if Some(batch.epoch) == epoch => return Ok(()),
            Message::Error(error) => bail!("relay error: {}", crate::relay_text(&error.message)),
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
