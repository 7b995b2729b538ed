//! `viewer --job-state FILE`: the state of a job a launcher runs
//! elsewhere (`deploy/ssh/sparsecast-remote`), as the same [`JobWatch`]
//! that `--open` gives, so the window and the headless client treat a
//! remote job as their own: they say that it died and why, follow its
//! restarts and ask the new relay for the view shown before.
//!
//! The launcher writes FILE whole (a temporary file renamed over it):
//!
//! ```text
//! running                 its relay serves at --connect, with the token
//!                         now in --token-file (re-read on every start)
//! restarting R OF         it died and restart R of OF is under way
//! ended                   it ended for good
//! starting                started again after it ended, as asked
//! ```
//!
//! with the reason (the job log's last error) on the lines after
//! `restarting` and `ended`. The window's "Start the job again" creates
//! `FILE.restart`, which the launcher removes as it starts the job again.
//! The file is untrusted text: it is read bounded, and anything else in it
//! is refused by name in the terminal, never acted on.

use crate::local_job::{Endpoint, JobRestarter, JobState, JobWatch};
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// How often the file is looked at.
const POLL_PERIOD: Duration = Duration::from_millis(100);

/// The most bytes of the file read (its reason is bounded further).
const MAX_STATE_BYTES: u64 = 16 * 1024;

/// Watches `file` on a thread of its own, until every receiver is gone.
/// The relay is at `address`; its token is read from `token_file` whenever
/// the job (re)starts. Returns the job's state as it changes and the
/// handle that asks the launcher for a new start once it ended.
pub fn watch(file: &Path, address: &str, token_file: &Path) -> Result<(JobWatch, JobRestarter)> {
    let first = read_state(file, address, token_file)?;
    let (sender, watch) = tokio::sync::watch::channel(first);
    let restarter = JobRestarter::default();
    let (file, address, token_file) = (
        file.to_path_buf(),
        address.to_string(),
        token_file.to_path_buf(),
    );
    let asked = restarter.clone();
    std::thread::Builder::new()
        .name("viewer-remote-job".into())
        .spawn(move || follow(&file, &address, &token_file, &sender, &asked))
        .context("starting the thread that watches the remote job")?;
    Ok((watch, restarter))
}

fn follow(
    file: &Path,
    address: &str,
    token_file: &Path,
    sender: &tokio::sync::watch::Sender<JobState>,
    asked: &JobRestarter,
) {
    let mut said_error = None;
    while !sender.is_closed() {
        std::thread::sleep(POLL_PERIOD);
        if asked.take_request() {
            if let Err(error) = std::fs::write(restart_request(file), "") {
                crate::say!("viewer: asking the launcher to start the job again: {error}");
            }
        }
        match read_state(file, address, token_file) {
            Ok(state) => {
                said_error = None;
                sender.send_if_modified(|shown| {
                    let changed = *shown != state;
                    *shown = state;
                    changed
                });
            }
            // A launcher between writes, or a bad file: said once.
            Err(error) => {
                let text = format!("{error:#}");
                if said_error.as_ref() != Some(&text) {
                    crate::say!("viewer: {}", crate::printable(&text));
                    said_error = Some(text);
                }
            }
        }
    }
}

/// Where the window asks for a new start.
fn restart_request(file: &Path) -> PathBuf {
    let mut name = file.as_os_str().to_owned();
    name.push(".restart");
    PathBuf::from(name)
}

fn read_state(file: &Path, address: &str, token_file: &Path) -> Result<JobState> {
    let bytes = protocol::small_file::read(file, MAX_STATE_BYTES)
        .with_context(|| format!("reading the job state {}", file.display()))?;
    let text = String::from_utf8_lossy(&bytes);
    let token = || crate::resolve_token(None, Some(token_file));
    parse(&text, || {
        Ok(Endpoint {
            address: address.to_string(),
            token: token()?,
        })
    })
    .with_context(|| format!("the job state {}", file.display()))
}

/// The state `text` says; `running` takes the relay from `endpoint`.
fn parse(text: &str, endpoint: impl FnOnce() -> Result<Endpoint>) -> Result<JobState> {
    let (first, rest) = text.split_once('\n').unwrap_or((text, ""));
    let reason = || {
        crate::printable(rest.trim())
            .chars()
            .take(300)
            .collect::<String>()
    };
    let words: Vec<&str> = first.split_whitespace().collect();
    Ok(match words.as_slice() {
        ["running"] => JobState::Running(endpoint()?),
        ["starting"] => JobState::Starting,
        ["ended"] => JobState::Ended { reason: reason() },
        ["restarting", restart, of] => JobState::Restarting {
            reason: reason(),
            restart: restart.parse().context("its restart number")?,
            of: of.parse().context("its number of restarts")?,
        },
        _ => bail!(
            "its first line is not running, restarting R OF, ended or starting: {:?}",
            crate::printable(first).chars().take(80).collect::<String>()
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn endpoint() -> Result<Endpoint> {
        Ok(Endpoint {
            address: "unix:/tmp/x".into(),
            token: "t".into(),
        })
    }

    #[test]
    fn each_state_the_launcher_writes_is_read() {
        assert_eq!(
            parse("running\n", endpoint).unwrap(),
            JobState::Running(endpoint().unwrap())
        );
        assert_eq!(parse("starting", endpoint).unwrap(), JobState::Starting);
        assert_eq!(
            parse(
                "ended\nmpirun noticed that process rank 1 exited on signal 9\n",
                endpoint
            )
            .unwrap(),
            JobState::Ended {
                reason: "mpirun noticed that process rank 1 exited on signal 9".into()
            }
        );
        assert_eq!(
            parse("restarting 1 2\nkilled\n", endpoint).unwrap(),
            JobState::Restarting {
                reason: "killed".into(),
                restart: 1,
                of: 2
            }
        );
    }

    #[test]
    fn anything_else_is_refused_by_name_and_reasons_are_clean_and_bounded() {
        for bad in [
            "",
            "runnin",
            "restarting x 2",
            "restarting 1",
            "ended now\n",
        ] {
            let error = parse(bad, endpoint).unwrap_err();
            assert!(
                format!("{error:#}").contains("restart")
                    || format!("{error:#}").contains("first line"),
                "{bad:?}: {error:#}"
            );
        }
        let hostile = format!("ended\n\x1b[2J{}", "x".repeat(100_000));
        let JobState::Ended { reason } = parse(&hostile, endpoint).unwrap() else {
            panic!("not ended")
        };
        assert!(
            reason.chars().count() <= 300 && !reason.contains('\x1b'),
            "{reason:?}"
        );
    }

    #[test]
    fn the_window_asks_for_a_new_start_beside_the_file() {
        assert_eq!(
            restart_request(Path::new("/w/job-state")),
            Path::new("/w/job-state.restart")
        );
    }
}
