//! The viewer: the desktop window (eframe) and the headless client that
//! scripts and tests use. Both connect to a relay, show a frame as its
//! pixels arrive, and send view changes.
//!
//! This crate owns the client side of a connection ([`client`]), the camera
//! navigation ([`navigation`]), the window's frame status (`status`: progress,
//! rays/s, time left, a bar per render rank), the preview worker that keeps
//! reconstruction off the UI thread (`preview_worker`), the render settings
//! panel (`settings`, with the transfer-function editor `transfer_editor`
//! and, for data of more than three axes, the Dimensions section
//! `dimensions` and its slice player [`player`]),
//! the image size that follows the window ([`viewport`]), the help overlay
//! (`help`), the colour legend over the image (`legend`), the box outline
//! and axes drawn over a frame ([`overlay`]), saved and opened views as
//! scene files and the names of saved files ([`view_file`]), and the two
//! front ends ([`app`], [`headless`]). It speaks only `protocol` and never links
//! MPI: a workstation has none. With `--open` it starts a job on this
//! machine by running the other programs ([`local_job`]), still without
//! linking MPI.

/// `println!` that never panics. A closed standard output (`viewer ... |
/// head -1`) is noted ([`stdout_closed`]) and no further line is tried:
/// the lines just stop, and the program goes on with its work (the
/// headless viewer still writes its `-o` files, then exits as usual,
/// stopping a job it started). Restoring SIGPIPE's default instead would
/// kill it on the spot, losing the file and leaving the job, and would let
/// a closed socket kill it too.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if !$crate::stdout_closed() && writeln!(std::io::stdout(), $($arg)*).is_err() {
            $crate::STDOUT_CLOSED.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    }};
}

/// Set once a line could not be written to standard output.
pub static STDOUT_CLOSED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Whether standard output has gone (its reader closed it).
pub fn stdout_closed() -> bool {
    STDOUT_CLOSED.load(std::sync::atomic::Ordering::Relaxed)
}

/// Most bytes of one text a relay sent (an error, a version, a name) that
/// the viewer repeats: what a relay sends at most
/// ([`protocol::ErrorMessage::MAX_LEN`]).
pub const MAX_RELAY_TEXT: usize = protocol::ErrorMessage::MAX_LEN;

/// Most bytes of an error the viewer prints or shows in all.
pub const MAX_PRINTED: usize = 8 * 1024;

/// Text a relay sent, fit to repeat on a terminal or in the window: one
/// line, at most [`MAX_RELAY_TEXT`] bytes, every control character
/// (escape sequences, carriage returns, bells, newlines) and every
/// invisible reordering mark written out as `\u{..}`, so that a hostile
/// relay can neither flood the output nor drive the terminal.
pub fn relay_text(text: &str) -> String {
    cleaned(text, MAX_RELAY_TEXT, false)
}

/// An error message as printed or shown: [`relay_text`]'s cleaning with
/// line breaks kept, at most [`MAX_PRINTED`] bytes. The last stop for any
/// relay-sent text that reached an error without [`relay_text`].
pub fn printable(text: &str) -> String {
    cleaned(text, MAX_PRINTED, true)
}

fn cleaned(text: &str, max: usize, keep_newlines: bool) -> String {
    let mut out = String::new();
    for (at, c) in text.char_indices() {
        if out.len() >= max {
            let _ = std::fmt::Write::write_fmt(
                &mut out,
                format_args!("... ({} bytes more)", text.len() - at),
            );
            break;
        }
        // Bidirectional overrides and zero-width marks reorder or hide
        // what a terminal shows.
        let invisible = matches!(c, '\u{200b}'..='\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}');
        match c {
            '\n' if keep_newlines => out.push(c),
            _ if c.is_control() || invisible => out.extend(c.escape_unicode()),
            _ => out.push(c),
        }
    }
    out
}

pub mod app;
pub mod client;
mod dimensions;
pub mod headless;
mod help;
pub mod latency;
mod legend;
pub mod local_job;
pub mod navigation;
pub mod overlay;
pub mod player;
mod preview_worker;
pub mod remote_job;
mod settings;
mod status;
mod transfer_editor;
pub mod view_file;
pub mod viewport;
pub mod window_gone;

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
    // A token is a line of text; a file of more is not a token file.
    let bytes = protocol::small_file::read(path, 4096)
        .with_context(|| format!("reading token file {}", path.display()))?;
    let token = String::from_utf8(bytes)
        .ok()
        .with_context(|| format!("token file {} is not UTF-8 text", path.display()))?;
    Ok(token.trim().to_string())
}
