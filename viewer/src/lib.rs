//! The viewer: the desktop window (eframe) and the headless client that
//! scripts and tests use. Both connect to a relay, show a frame as its
//! pixels arrive, and send view changes.
//!
//! This crate owns the client side of a connection ([`client`]), the camera
//! navigation ([`navigation`]), the window's frame status (`status`: progress,
//! rays/s, time left, a bar per render rank), the preview worker that keeps
//! reconstruction off the UI thread (`preview_worker`), the render settings
//! panel (`settings`, with the transfer-function editor `transfer_editor`)
//! and the two front ends ([`app`], [`headless`]). It speaks only `protocol` and never links
//! MPI: a workstation has none. With `--open` it starts a job on this
//! machine by running the other programs ([`local_job`]), still without
//! linking MPI.

/// `println!` that never fails: a closed standard output (`viewer ... |
/// head`) must not end the viewer, which may hold a job to stop
/// (`--open`) or a frame to write. (Restoring SIGPIPE instead would let a
/// closed socket kill it.)
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

pub mod app;
pub mod client;
pub mod headless;
pub mod latency;
pub mod local_job;
pub mod navigation;
mod preview_worker;
mod settings;
mod status;
mod transfer_editor;

/// Where the token comes from: `--token`, `SPARSECAST_TOKEN`, or a file.
pub fn resolve_token(
    token: Option<String>,
    token_file: Option<&std::path::Path>,
) -> anyhow::Result<String> {
    use anyhow::Context;
    if let Some(token) = token.or_else(|| std::env::var("SPARSECAST_TOKEN").ok()) {
        return Ok(token.trim().to_string());
    }
    let path =
        token_file.context("no token: pass --token, --token-file or set SPARSECAST_TOKEN")?;
    let token = std::fs::read_to_string(path)
        .with_context(|| format!("reading token file {}", path.display()))?;
    Ok(token.trim().to_string())
}
