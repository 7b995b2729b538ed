//! The headless client: connect, optionally ask for a view, wait until the
//! frame is complete (or a given percentage), write it out. It prints one
//! progress line per tenth of the frame, for people and for test logs.

use crate::client::{self, Reception, Update};
use anyhow::{bail, Context, Result};
use protocol::View;
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Until {
    Done,
    /// At least this percentage of the frame's pixels.
    Percent(f64),
}

impl std::str::FromStr for Until {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        if text == "done" {
            return Ok(Until::Done);
        }
        match text.trim_end_matches('%').parse::<f64>() {
            Ok(p) if (0.0..=100.0).contains(&p) => Ok(Until::Percent(p)),
            _ => Err(format!(
                "expected `done` or a percentage in [0, 100], got {text:?}"
            )),
        }
    }
}

#[derive(Clone, Debug)]
pub struct Options {
    pub address: String,
    pub token: String,
    /// Ask the relay for this view first, and wait for a frame of it.
    pub view: Option<View>,
    pub until: Until,
    pub outputs: Vec<PathBuf>,
    /// Give up after this long in all.
    pub timeout: Duration,
}

/// The frame as written.
pub struct Captured {
    pub view: View,
    pub epoch: u64,
    pub rgba: Vec<u8>,
    pub done: u64,
    pub total: u64,
}

pub fn run(options: &Options) -> Result<Captured> {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?
        .block_on(receive(options))
}

async fn receive(options: &Options) -> Result<Captured> {
    let deadline = Instant::now() + options.timeout;
    let mut connection = client::connect(&options.address, &options.token, options.timeout).await?;
    println!(
        "connected to {} (relay {}, {} render ranks)",
        options.address, connection.welcome.relay_version, connection.welcome.render_ranks
    );
    if let Some(view) = options.view {
        connection.send_view(view).await?;
    }
    let mut reception = Reception::default();
    let mut next_report = 0.0;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let message = tokio::time::timeout(left, connection.reader.read_message())
            .await
            .with_context(|| {
                format!(
                    "timed out after {:?} waiting for the frame",
                    options.timeout
                )
            })??;
        let Some(message) = message else {
            bail!("the relay closed the connection before the frame was complete");
        };
        let update = reception.apply(message)?;
        let Some(frame) = &reception.frame else {
            continue;
        };
        let wanted = options.view.is_none_or(|view| frame.start.view == view);
        if !wanted {
            continue;
        }
        if update == Update::NewFrame {
            next_report = 0.0;
        }
        let percent = 100.0 * frame.fraction_done();
        if percent >= next_report {
            println!(
                "progress {percent:5.1}% ({}/{} pixels, epoch {})",
                frame.done,
                frame.total(),
                frame.epoch()
            );
            next_report = (percent / 10.0).floor() * 10.0 + 10.0;
        }
        let reached = match options.until {
            Until::Done => matches!(update, Update::Done(_)),
            Until::Percent(p) => percent >= p,
        };
        if reached {
            if let Update::Done(done) = &update {
                let bytes = connection.reader.bytes_read();
                println!(
                    "frame complete: {} pixels in {} ms (epoch {}); {bytes} bytes received, {:.3} bytes/pixel",
                    done.pixels,
                    done.elapsed_ms,
                    done.epoch,
                    bytes as f64 / done.pixels as f64
                );
            }
            let view = frame.start.view;
            for path in &options.outputs {
                protocol::image_file::write(path, view.width, view.height, &frame.rgba)?;
                println!("wrote {}", path.display());
            }
            return Ok(Captured {
                view,
                epoch: frame.epoch(),
                rgba: frame.rgba.clone(),
                done: frame.done,
                total: frame.total(),
            });
        }
    }
}
