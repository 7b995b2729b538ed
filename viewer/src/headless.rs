//! The headless client: connect, optionally ask for a view, wait until the
//! frame is complete (or a given percentage), write it out. It prints one
//! progress line per tenth of the frame, for people and for test logs.

use crate::client::{self, Reception, Update};
use crate::local_job::AtTheEnd;
use anyhow::Result;
use protocol::{PixelFormat, ProtocolError, Rendering, View, ViewChange};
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
    /// Ask for this rendering first (with `view`, or the relay's current
    /// view), and wait for a frame of it.
    pub rendering: Option<Rendering>,
    /// Ask for the float pixel format (of `view`, or of the relay's current
    /// view): EXR outputs then hold the renderer's floats.
    pub float: bool,
    /// Ask for the value format (see `--values`): X-ray and MIP pixels
    /// travel as values, mapped to colour here.
    pub values: bool,
    pub until: Until,
    /// A frame written before it is complete (`until` a percentage) keeps
    /// its holes (`--received-only`); else they are filled as the window's
    /// preview fills them (see [`write_stopped`]).
    pub received_only: bool,
    pub outputs: Vec<PathBuf>,
    /// Replace output files that exist (else they are refused before
    /// anything is written).
    pub force: bool,
    /// Give up when no complete frame came within this long in all: a
    /// relay that keeps sending (frame starts, pixels of frames it never
    /// completes) does not keep the viewer waiting past it.
    pub timeout: Duration,
    /// The largest frame taken, in pixels (`--max-pixels`).
    pub max_pixels: u64,
    /// Read no faster than this many bytes per second (a slow network, for
    /// tests and benchmarks of the relay); None reads as fast as it can.
    pub max_read_rate: Option<f64>,
    /// The job `--open` started: its relay's endpoint replaces `address`
    /// and `token` after a restart, and a job that ended for good ends the
    /// wait, saying why.
    pub job: Option<crate::local_job::JobWatch>,
}

/// The frame as written.
pub struct Captured {
    pub view: View,
    pub epoch: u64,
    /// The picture written: of a frame stopped early, preview-filled
    /// unless [`Options::received_only`].
    pub rgba: Vec<u8>,
    /// The float pixels, with the float pixel format (or the values of a
    /// value frame).
    pub float: Option<Vec<[f32; 4]>>,
    pub done: u64,
    pub total: u64,
}

pub fn run(options: &Options) -> Result<Captured> {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?
        .block_on(receive(options))
}

/// How one connection ended without the frame.
enum Failure {
    /// The connection could not be made or was lost (relay restarting, ssh
    /// tunnel re-opened): worth another try.
    Lost(anyhow::Error),
    /// The relay refused us or sent something wrong: another try would end
    /// the same way.
    Fatal(anyhow::Error),
}

/// Connects, and reconnects with backoff while connections are lost, until
/// the frame is captured or the overall timeout passes. A reconnecting
/// client gets the relay's current frame from its start, so nothing
/// received before the loss is needed afterwards.
async fn receive(options: &Options) -> Result<Captured> {
    let deadline = Instant::now() + options.timeout;
    let mut backoff = Duration::from_millis(100);
    let mut job = options.job.clone();
    loop {
        let endpoint = match &mut job {
            None => crate::local_job::Endpoint {
                address: options.address.clone(),
                token: options.token.clone(),
            },
            Some(job) => {
                let mut said = String::new();
                let relay = tokio::time::timeout_at(
                    deadline.into(),
                    crate::local_job::current_relay(job, AtTheEnd::GiveUp, |state| {
                        said = state.describe().unwrap_or_default();
                        crate::say!("{said}");
                    }),
                )
                .await
                .map_err(|_| anyhow::anyhow!("timed out after {:?}: {said}", options.timeout))?;
                relay.ok_or_else(|| anyhow::anyhow!("{said}"))?
            }
        };
        match session(options, &endpoint, deadline).await {
            Ok(captured) => return Ok(captured),
            Err(Failure::Fatal(error)) => return Err(error),
            Err(Failure::Lost(error)) => {
                if Instant::now() + backoff >= deadline {
                    return Err(error.context(format!(
                        "gave up after {:?} without a complete frame",
                        options.timeout
                    )));
                }
                // A relay's refusal is its own text: printed clean.
                let said = crate::printable(&format!("{error:#}"));
                match error.is::<client::Refused>() {
                    // A busy relay: the connection never was.
                    true => crate::say!("{said}; retrying in {backoff:?}"),
                    false => crate::say!("connection lost: {said}; reconnecting in {backoff:?}"),
                }
                // A job that restarts has a new relay: no need to wait.
                match &mut job {
                    Some(job) => {
                        let _ = tokio::time::timeout(backoff, job.changed()).await;
                    }
                    None => tokio::time::sleep(backoff).await,
                }
                backoff = (backoff * 2).min(Duration::from_secs(2));
            }
        }
    }
}

async fn session(
    options: &Options,
    endpoint: &crate::local_job::Endpoint,
    deadline: Instant,
) -> Result<Captured, Failure> {
    let left = deadline.saturating_duration_since(Instant::now());
    let mut connection = client::connect(&endpoint.address, &endpoint.token, left)
        .await
        .map_err(|error| {
            // A full relay is worth a retry; a wrong token is not.
            let refused = error.downcast_ref::<client::Refused>();
            match refused {
                Some(r) if !r.may_pass_later() => {
                    Failure::Fatal(anyhow::anyhow!("{r}: {}", r.advice()))
                }
                _ if error.is::<client::BadMessage>() => Failure::Fatal(error),
                _ => Failure::Lost(error),
            }
        })?;
    crate::say!(
        "connected to {} (relay {}, {} render ranks)",
        endpoint.address,
        connection.welcome.relay_version,
        connection.welcome.render_ranks
    );
    let mut reception = Reception::new(&connection.welcome).with_max_pixels(options.max_pixels);
    let mut asked = false;
    let connected = Instant::now();
    let mut next_report = 0.0;
    // Bytes read when the current frame's start arrived: a frame's wire
    // cost excludes what came before it (handshake, an earlier epoch).
    let mut frame_bytes_start = 0;
    let timed_out = || {
        Failure::Fatal(anyhow::anyhow!(
            "timed out after {:?} without a complete frame",
            options.timeout
        ))
    };
    loop {
        // Checked between messages too: `timeout` polls the read first, and
        // a relay that never stops sending always has one ready.
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err(timed_out());
        }
        let message = match tokio::time::timeout(left, connection.reader.read_message()).await {
            Err(_) => return Err(timed_out()),
            // A cut connection (tunnel dropped, relay gone) is worth a retry;
            // a malformed stream is not.
            Ok(Err(error @ (ProtocolError::Io(_) | ProtocolError::Truncated))) => {
                return Err(Failure::Lost(error.into()))
            }
            Ok(Err(error)) => return Err(Failure::Fatal(error.into())),
            Ok(Ok(None)) => {
                return Err(Failure::Lost(anyhow::anyhow!(
                    "the relay closed the connection before the frame was complete"
                )))
            }
            Ok(Ok(Some(message))) => message,
        };
        if let Some(rate) = options.max_read_rate {
            let due = Duration::from_secs_f64(connection.reader.bytes_read() as f64 / rate);
            tokio::time::sleep(due.saturating_sub(connected.elapsed())).await;
        }
        let update = reception.apply(message).map_err(Failure::Fatal)?;
        let Some(frame) = &reception.frame else {
            continue;
        };
        // Ask for the view only if the relay is not already on it: a view
        // change restarts the frame, and a reconnect must not.
        let wanted = wanted_view(options, frame.start.view);
        let wanted_rendering = options.rendering.as_ref();
        if frame.start.view != wanted
            || wanted_rendering.is_some_and(|r| *r != frame.start.rendering)
        {
            if !asked {
                let change = ViewChange {
                    view: wanted,
                    rendering: options.rendering.clone(),
                };
                connection
                    .send_change(change)
                    .await
                    .map_err(Failure::Lost)?;
                asked = true;
            }
            continue;
        }
        if update == Update::NewFrame {
            next_report = 0.0;
            frame_bytes_start = connection.reader.bytes_consumed();
        }
        let percent = 100.0 * frame.fraction_done();
        // Reported at the relay's progress messages, which follow the
        // pixels they count, so the rank figures are current.
        let reportable = matches!(update, Update::Progress | Update::NewFrame);
        if reportable && percent >= next_report {
            crate::say!(
                "progress {percent:5.1}% ({}/{} pixels, epoch {}){}",
                frame.done,
                frame.total(),
                frame.epoch(),
                reception
                    .progress
                    .as_ref()
                    .map_or(String::new(), |p| ranks_summary(p, frame))
            );
            next_report = (percent / 10.0).floor() * 10.0 + 10.0;
        }
        let reached = match options.until {
            Until::Done => matches!(update, Update::Done(_)),
            Until::Percent(p) => percent >= p,
        };
        if reached {
            if let Update::Done(done) = &update {
                let bytes = connection.reader.bytes_consumed() - frame_bytes_start;
                crate::say!(
                    "frame complete: {} pixels in {} ms (epoch {}); {bytes} bytes received for it, {:.3} bytes/pixel",
                    done.pixels,
                    done.elapsed_ms,
                    done.epoch,
                    bytes as f64 / done.pixels as f64
                );
            }
            let view = frame.start.view;
            let filled = (!frame.is_complete() && !options.received_only)
                .then(|| frame.preview_rgba(protocol::preview::Fill::PullPush));
            for path in &options.outputs {
                // Checked before the job too (`viewer` refuses such -o at
                // once); a file that appeared while the frame rendered is
                // not replaced either.
                if !options.force && path.exists() {
                    return Err(Failure::Fatal(anyhow::anyhow!(
                        "-o {}: the file exists (appeared while the frame rendered); not replaced without --force",
                        path.display()
                    )));
                }
                write_stopped(path, frame, filled.as_deref())
                    .map_err(|error| Failure::Fatal(error.into()))?;
                crate::say!("wrote {}", path.display());
            }
            return Ok(Captured {
                view,
                epoch: frame.epoch(),
                rgba: filled.unwrap_or_else(|| frame.rgba.clone()),
                float: frame.float_pixels(),
                done: frame.done,
                total: frame.total(),
            });
        }
    }
}

/// The view this client waits for, given the relay's current one.
fn wanted_view(options: &Options, current: View) -> View {
    let mut view = options.view.unwrap_or(current);
    if options.float {
        view.pixel_format = PixelFormat::Rgba8Float;
    } else if options.values {
        view.pixel_format = PixelFormat::Value;
    }
    view
}

/// PNG holds the display; EXR the float pixels when the frame has them,
/// else the display's 8-bit values as floats.
pub fn write_output(
    path: &std::path::Path,
    frame: &protocol::assemble::FrameAssembler,
) -> Result<(), protocol::image_file::ImageFileError> {
    use protocol::image_file::{self, Format};
    let view = frame.start.view;
    match (Format::of(path)?, frame.float_pixels()) {
        (Format::Exr, Some(float)) => {
            image_file::write_exr_colors(path, view.width, view.height, &float)
        }
        _ => image_file::write(path, view.width, view.height, &frame.rgba),
    }
}

/// What `viewer --headless` writes: [`write_output`] of the frame, but a
/// frame stopped early (`--until PERCENT`) as `filled`, the picture with
/// the pixels not yet received filled as the window shows it (pull-push),
/// when given (none with `--received-only`, or once the frame is complete:
/// then the output is as received). An EXR of the float pixels holds them
/// as received either way: a fill makes display colours, not the
/// renderer's values.
fn write_stopped(
    path: &std::path::Path,
    frame: &protocol::assemble::FrameAssembler,
    filled: Option<&[u8]>,
) -> Result<(), protocol::image_file::ImageFileError> {
    use protocol::image_file::{self, Format};
    let view = frame.start.view;
    match (filled, Format::of(path)?, frame.has_float_pixels()) {
        (Some(rgba), Format::Png, _) | (Some(rgba), Format::Exr, false) => {
            image_file::write(path, view.width, view.height, rgba)
        }
        _ => write_output(path, frame),
    }
}

/// `; 1.2 M rays/s, ranks 38-42 % done` from the relay's latest progress:
/// the spread between the slowest and the fastest rank is the live load
/// balance.
fn ranks_summary(
    progress: &protocol::Progress,
    frame: &protocol::assemble::FrameAssembler,
) -> String {
    let slots = frame.slots();
    let fractions = progress
        .rank_done
        .iter()
        .enumerate()
        .map(|(r, &done)| done as f64 / slots.rays_of(r as u32).max(1) as f64);
    let (low, high) = fractions.fold((f64::MAX, f64::MIN), |(lo, hi), f| (lo.min(f), hi.max(f)));
    if progress.rank_done.is_empty() {
        return String::new();
    }
    format!(
        "; {:.2} M rays/s, ranks {:.0}-{:.0} % done",
        progress.rays_per_second / 1e6,
        100.0 * low,
        100.0 * high
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::client::tests::{fake_relay, start, welcome};
    use protocol::Message;

    /// A bad message from the relay ends the headless client at once (no
    /// retries until the timeout) with an error naming the message and
    /// the field: what `viewer --headless` prints before it exits 1.
    /// The options of a headless run against `address` that the tests
    /// vary a field or two of.
    fn test_options(address: String) -> Options {
        Options {
            address,
            token: "token".into(),
            view: None,
            rendering: None,
            float: false,
            values: false,
            until: Until::Done,
            received_only: false,
            outputs: Vec::new(),
            force: false,
            timeout: Duration::from_secs(30),
            max_pixels: crate::viewport::MAX_PIXELS,
            max_read_rate: None,
            job: None,
        }
    }

    #[test]
    fn a_bad_message_from_the_relay_ends_the_headless_client_by_name() {
        let huge = protocol::FrameStart {
            view: View {
                width: u32::MAX,
                height: u32::MAX,
                ..start(1).view
            },
            ..start(1)
        };
        let crowded = protocol::Progress {
            epoch: 1,
            done: 0,
            total: start(1).view.pixels(),
            rank_done: vec![0; 400_000],
            rays_per_second: 0.0,
        };
        let cases = [
            (
                vec![Message::Welcome(welcome(0))],
                "welcome: render_ranks is 0",
            ),
            (
                vec![Message::Welcome(welcome(2)), Message::FrameStart(huge)],
                "frame start: view: image size 4294967295x4294967295",
            ),
            (
                vec![
                    Message::Welcome(welcome(2)),
                    Message::FrameStart(start(1)),
                    Message::Progress(crowded),
                ],
                "progress: rank_done has 400000 entries but the frame has 2 render ranks",
            ),
        ];
        for (messages, named) in cases {
            let options = test_options(fake_relay(messages));
            let began = Instant::now();
            let error = match run(&options) {
                Ok(_) => panic!("a frame from a bad relay"),
                Err(error) => format!("{error:#}"),
            };
            assert!(error.contains("the relay sent a bad message"), "{error}");
            assert!(error.contains(named), "{error:?} lacks {named:?}");
            assert!(
                began.elapsed() < Duration::from_secs(10),
                "retried a bad relay: {error}"
            );
        }
    }

    /// `--until 40` of a frame half received writes the picture the window
    /// shows, the holes filled by pull-push; `--received-only` writes the
    /// pixels received and holes; a complete frame is written as received.
    #[test]
    fn a_frame_stopped_early_is_written_preview_filled_unless_received_only() {
        use protocol::assemble::FrameAssembler;
        use protocol::order::{PixelOrder, Slots};
        use protocol::{PixelBatch, Progress};
        let start = start(1);
        let view = start.view;
        let order = PixelOrder::new(view.width, view.height);
        let slots = Slots::with_order(&order, start.render_ranks, start.selector);
        // Each rank's first half of its rays, a ramp over the image.
        let batches: Vec<PixelBatch> = (0..start.render_ranks)
            .map(|rank| {
                let rays = slots.rays_of(rank) / 2;
                let rgba = (0..rays)
                    .flat_map(|slot| {
                        let pixel = order.pixel(slots.position(rank, slot).unwrap());
                        let (x, y) = (pixel % view.width, pixel / view.width);
                        [(x * 20) as u8, (y * 30) as u8, 100, 255]
                    })
                    .collect();
                PixelBatch {
                    epoch: 1,
                    rank,
                    first_slot: 0,
                    format: PixelFormat::Rgba8,
                    rgba,
                }
            })
            .collect();
        let mut expected = FrameAssembler::new(start.clone());
        for batch in &batches {
            expected.apply(batch).unwrap();
        }
        let rank_done: Vec<u64> = batches.iter().map(|b| b.count() as u64).collect();
        let mut messages = vec![
            Message::Welcome(welcome(2)),
            Message::FrameStart(start.clone()),
        ];
        messages.extend(batches.iter().cloned().map(Message::Pixels));
        messages.push(Message::Progress(Progress {
            epoch: 1,
            done: rank_done.iter().sum(),
            total: view.pixels(),
            rank_done,
            rays_per_second: 1e6,
        }));
        let folder = std::env::temp_dir().join(format!("sparsecast-until-{}", std::process::id()));
        std::fs::create_dir_all(&folder).unwrap();
        let write = |name: &str, received_only: bool| {
            let path = folder.join(name);
            let _ = std::fs::remove_file(&path);
            let captured = run(&Options {
                until: Until::Percent(40.0),
                received_only,
                outputs: vec![path.clone()],
                ..test_options(fake_relay(messages.clone()))
            })
            .unwrap();
            (std::fs::read(&path).unwrap(), captured.rgba)
        };
        let png_of = |name: &str, rgba: &[u8]| {
            let path = folder.join(name);
            protocol::image_file::write(&path, view.width, view.height, rgba).unwrap();
            std::fs::read(&path).unwrap()
        };
        let preview = expected.preview_rgba(protocol::preview::Fill::PullPush);
        assert!(
            expected.rgba.chunks(4).any(|p| p[3] == 0),
            "the frame has holes"
        );
        assert!(
            preview.chunks(4).all(|p| p[3] == 255),
            "the preview has none"
        );
        let (written, rgba) = write("filled.png", false);
        assert_eq!(rgba, preview);
        assert!(
            written == png_of("expected-filled.png", &preview),
            "the preview-filled picture"
        );
        let (written, rgba) = write("received.png", true);
        assert_eq!(rgba, expected.rgba);
        assert!(
            written == png_of("expected-received.png", &expected.rgba),
            "the holes"
        );
        let _ = std::fs::remove_dir_all(&folder);
    }

    /// With standard output closed (`viewer --headless -o F | head -1`: a
    /// line failed to write), the run goes on and writes its file; the
    /// progress lines just stop.
    #[test]
    fn a_closed_stdout_still_gets_the_frame_written() {
        use crate::client::tests::every_pixel_of;
        let start = start(1);
        let mut messages = vec![
            Message::Welcome(welcome(2)),
            Message::FrameStart(start.clone()),
        ];
        messages.extend(every_pixel_of(&start));
        let folder = std::env::temp_dir().join(format!("sparsecast-closed-{}", std::process::id()));
        std::fs::create_dir_all(&folder).unwrap();
        let path = folder.join("frame.png");
        let _ = std::fs::remove_file(&path);
        // As `say!` notes a failed line (only lines go unwritten while it
        // is set, in this test process too).
        crate::STDOUT_CLOSED.store(true, std::sync::atomic::Ordering::Relaxed);
        let result = run(&Options {
            outputs: vec![path.clone()],
            ..test_options(fake_relay(messages))
        });
        crate::STDOUT_CLOSED.store(false, std::sync::atomic::Ordering::Relaxed);
        let captured = result.expect("the frame, stdout closed or not");
        assert_eq!(captured.done, captured.total);
        assert!(path.exists(), "{} was not written", path.display());
        let _ = std::fs::remove_dir_all(&folder);
    }
}
