//! `viewer --open DATA`: the whole pipeline on this machine for one
//! dataset, with no scene file to write. The viewer does not link MPI; it
//! runs the same programs a user would, found beside its own executable:
//! an NRRD or NIfTI volume is the dataset as it is (the ranks render its voxels;
//! `--as-sparse-grid` converts it instead), and `sgrid prepare` turns any
//! other DATA sgrid reads into a grid file;
//! `render-node check --dataset` makes the scene from it as the ranks will
//! (errors are printed once, here, before any rank starts), then `mpirun`
//! starts the relay (`--dataset`: no scene file) and the render ranks.
//!
//! The viewer owns the job ([`OwnedJob`]): stopping it, or dropping it,
//! ends the job the way the relay ends it (SIGTERM to the relay: every
//! rank finalizes) and removes its folder. If the viewer dies without
//! doing so (a crash, SIGKILL), the relay notices: its standard input is
//! a pipe whose only writing end the viewer holds (`relay --watch-stdin`),
//! and it then ends the job and removes the folder itself. mpirun runs in
//! a process group of its own, so a terminal's Ctrl+C or hang-up reaches
//! the viewer alone, which stops the job cleanly. A job that dies on its
//! own is started again, up to `--restarts` times; [`JobWatch`] tells the
//! window and the headless client where its relay is now, or why it ended.
//! A job that ended for good waits for [`JobRestarter::restart`] (the
//! window's "Start the job again"), which starts it with its restarts anew.

use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// What to open.
#[derive(Clone, Debug)]
pub struct OpenOptions {
    /// A grid file, volume, SG++ pair (grid and coefficients) or Tasmanian
    /// file: whatever `sgrid prepare` takes.
    pub data: Vec<PathBuf>,
    /// More `sgrid prepare` arguments (a raw volume's dims and type).
    pub prepare_args: Vec<String>,
    /// Converts an NRRD or NIfTI volume to a sparse grid too, instead of rendering
    /// its voxels.
    pub as_sparse_grid: bool,
    pub ranks: u32,
    /// How many times a job that died is started again.
    pub restarts: u32,
}

/// Where a running job's relay listens, and its token.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Endpoint {
    pub address: String,
    pub token: String,
}

/// What became of the job.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum JobState {
    /// Its relay serves here (a new address and token after a restart).
    Running(Endpoint),
    /// It died (`reason`: the last error of its log); start `restart` of
    /// the `of` allowed is under way.
    Restarting {
        reason: String,
        restart: u32,
        of: u32,
    },
    /// It ended for good: why. [`JobRestarter::restart`] starts it again.
    Ended { reason: String },
    /// Started again after it ended for good, as the user asked.
    Starting,
    /// Not started yet: what is under way (converting the data, checking
    /// the scene, starting the ranks), for a window that opened at once.
    Preparing(String),
}

impl JobState {
    /// What the viewer says of a job that is not running.
    pub fn describe(&self) -> Option<String> {
        match self {
            JobState::Running(_) => None,
            JobState::Restarting {
                reason,
                restart,
                of,
            } => Some(format!(
                "the job ended ({reason}); restarting it ({restart} of {of})"
            )),
            JobState::Ended { reason } => Some(format!("the job ended: {reason}")),
            JobState::Starting => Some("starting the job again, as asked".into()),
            JobState::Preparing(step) => Some(step.clone()),
        }
    }
}

/// The job's state as it changes, for the clients.
pub type JobWatch = tokio::sync::watch::Receiver<JobState>;

/// What [`current_relay`] does once the job ended for good.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AtTheEnd {
    /// Returns `None` (a client that cannot start it again).
    GiveUp,
    /// Waits until the user starts it again (the window).
    WaitForARestart,
}

/// The relay to connect to now: waits while the job restarts, telling
/// `note` of each state the viewer should say meanwhile; `None` once the
/// job has ended for good (`note` was told why) and `at_the_end` gives up,
/// or once the viewer is ending.
pub async fn current_relay(
    job: &mut JobWatch,
    at_the_end: AtTheEnd,
    mut note: impl FnMut(&JobState),
) -> Option<Endpoint> {
    loop {
        let state = job.borrow_and_update().clone();
        match state {
            JobState::Running(endpoint) => return Some(endpoint),
            JobState::Ended { .. } if at_the_end == AtTheEnd::GiveUp => {
                note(&state);
                return None;
            }
            _ => note(&state),
        }
        // The sender is gone only once the viewer is ending.
        if job.changed().await.is_err() {
            return None;
        }
    }
}

/// How long the relay may take to listen (the ranks read and prepare the
/// grid first).
const START_LIMIT: Duration = Duration::from_secs(600);

/// How often the owner looks whether the job is still running.
const MONITOR_PERIOD: Duration = Duration::from_millis(50);

/// Asks an [`OwnedJob`] that ended for good to start again (cloned into
/// the window; [`Default`] for one with no job behind it, as in tests).
#[derive(Clone, Debug, Default)]
pub struct JobRestarter(Arc<AtomicBool>);

impl JobRestarter {
    /// Starts the job again if it ended for good; otherwise nothing.
    pub fn restart(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    /// Whether a restart was asked for since the last call (the owner's
    /// side; public for the window's tests).
    pub fn take_request(&self) -> bool {
        self.0.swap(false, Ordering::SeqCst)
    }
}

/// The job `viewer --open` owns, restarted when it dies (see the module's
/// text). Dropping it stops it.
pub struct OwnedJob {
    inner: Arc<Owner>,
    watch: JobWatch,
    monitor: Option<std::thread::JoinHandle<()>>,
}

/// What the viewer, its monitor thread and its signal handler share.
struct Owner {
    /// The run of the job now, if any.
    job: Mutex<Option<LocalJob>>,
    /// Set once the viewer ends the job: nothing starts it again.
    stopping: AtomicBool,
    state: tokio::sync::watch::Sender<JobState>,
    restarter: JobRestarter,
}

impl OwnedJob {
    /// Prepares the data, checks the scene and starts the job; returns once
    /// its relay listens (an error, before anything runs, if it cannot).
    pub fn start(options: &OpenOptions) -> Result<Self> {
        if options.ranks == 0 {
            bail!("--ranks must be at least 1");
        }
        let prepared = Prepared::new(options, |_| {})?;
        let stopping = AtomicBool::new(false);
        let job = LocalJob::launch(&prepared, options.ranks, &stopping)?;
        let (state, watch) = tokio::sync::watch::channel(JobState::Running(job.endpoint.clone()));
        let owned = Self::owning(state, watch, Some(job), stopping);
        let (inner, options) = (owned.inner.clone(), options.clone());
        owned.watching(move || inner.monitor(&prepared, options.ranks, options.restarts))
    }

    /// [`OwnedJob::start`] on a thread of its own, for a window that opens
    /// at once: returns at once, its state [`JobState::Preparing`] while
    /// the data are converted, the scene checked and the ranks started. A
    /// failure ends it, with the reason (the tool's own words); "Start the
    /// job again" then tries once more from the data.
    pub fn start_in_background(options: &OpenOptions) -> Result<Self> {
        if options.ranks == 0 {
            bail!("--ranks must be at least 1");
        }
        let first = JobState::Preparing("preparing the data".into());
        let (state, watch) = tokio::sync::watch::channel(first);
        let owned = Self::owning(state, watch, None, AtomicBool::new(false));
        let (inner, options) = (owned.inner.clone(), options.clone());
        owned.watching(move || inner.prepare_and_monitor(&options))
    }

    fn owning(
        state: tokio::sync::watch::Sender<JobState>,
        watch: JobWatch,
        job: Option<LocalJob>,
        stopping: AtomicBool,
    ) -> Self {
        let inner = Arc::new(Owner {
            job: Mutex::new(job),
            stopping,
            state,
            restarter: JobRestarter::default(),
        });
        Self {
            inner,
            watch,
            monitor: None,
        }
    }

    /// Runs `monitor` on the thread that watches the job.
    fn watching(mut self, monitor: impl FnOnce() + Send + 'static) -> Result<Self> {
        let thread = std::thread::Builder::new()
            .name("viewer-job".into())
            .spawn(monitor)
            .context("starting the thread that watches the job")?;
        self.monitor = Some(thread);
        Ok(self)
    }

    /// The job's state as it changes.
    pub fn watch(&self) -> JobWatch {
        self.watch.clone()
    }

    /// Where the relay listens now (if it runs).
    pub fn endpoint(&self) -> Option<Endpoint> {
        match &*self.watch.borrow() {
            JobState::Running(endpoint) => Some(endpoint.clone()),
            _ => None,
        }
    }

    /// A handle that starts the job again once it ended for good.
    pub fn restarter(&self) -> JobRestarter {
        self.inner.restarter.clone()
    }

    /// A handle that ends the job from anywhere (a signal handler, a panic
    /// hook), once.
    pub fn stopper(&self) -> JobStopper {
        JobStopper(self.inner.clone())
    }
}

impl Drop for OwnedJob {
    fn drop(&mut self) {
        self.inner.stop();
        if let Some(monitor) = self.monitor.take() {
            let _ = monitor.join();
        }
    }
}

/// Ends an [`OwnedJob`]'s job: see [`OwnedJob::stopper`].
#[derive(Clone)]
pub struct JobStopper(Arc<Owner>);

impl JobStopper {
    /// Stops the job cleanly and removes its folder; nothing restarts it.
    /// Waits for a stop already under way on another thread.
    pub fn stop(&self) {
        self.0.stop();
    }

    /// [`Self::stop`] unless another thread holds the job (a panic hook
    /// must not wait for a lock its own thread may hold); then the relay's
    /// watch of its standard input ends the job once this process is gone.
    pub fn stop_unless_busy(&self) {
        self.0.stopping.store(true, Ordering::SeqCst);
        if let Ok(mut job) = self.0.job.try_lock() {
            drop(job.take());
        }
    }
}

impl Owner {
    fn stop(&self) {
        self.stopping.store(true, Ordering::SeqCst);
        // A poisoned lock still holds the job to end.
        let job = self.job.lock().unwrap_or_else(|e| e.into_inner()).take();
        drop(job);
    }

    /// [`OwnedJob::start_in_background`]'s thread: the data prepared and
    /// the job started (saying each step), then watched as
    /// [`Owner::monitor`] does; a failure to get there ends it, and a
    /// restart request tries again from the data.
    fn prepare_and_monitor(&self, options: &OpenOptions) {
        loop {
            let say = |step: &str| self.say(JobState::Preparing(step.to_string()));
            let started = Prepared::new(options, say).and_then(|prepared| {
                say(&format!(
                    "starting the job: the relay and {} render ranks",
                    options.ranks
                ));
                let job = LocalJob::launch(&prepared, options.ranks, &self.stopping)?;
                Ok((prepared, job))
            });
            match started {
                Ok((prepared, job)) => {
                    let mut slot = self.job.lock().unwrap_or_else(|e| e.into_inner());
                    if self.stopping.load(Ordering::SeqCst) {
                        return;
                    }
                    let _ = self.state.send(JobState::Running(job.endpoint.clone()));
                    *slot = Some(job);
                    drop(slot);
                    return self.monitor(&prepared, options.ranks, options.restarts);
                }
                Err(_) if self.stopping.load(Ordering::SeqCst) => return,
                Err(error) => {
                    self.restarter.take_request();
                    self.say(JobState::Ended {
                        reason: error_text(&error),
                    });
                    if !self.wait_for_a_restart_request() {
                        return;
                    }
                }
            }
        }
    }

    /// Watches the job until the viewer stops it; starts it again when it
    /// dies, `restarts` times at most, and says what became of it. Once it
    /// ended for good, waits for a restart request, which starts it with
    /// its `restarts` anew.
    fn monitor(&self, prepared: &Prepared, ranks: u32, restarts: u32) {
        let mut restarted = 0;
        while let Some(mut reason) = self.next_death() {
            loop {
                if restarted < restarts {
                    restarted += 1;
                    self.say(JobState::Restarting {
                        reason,
                        restart: restarted,
                        of: restarts,
                    });
                } else {
                    // A click while it still ran meant that run.
                    self.restarter.take_request();
                    self.say(JobState::Ended { reason });
                    if !self.wait_for_a_restart_request() {
                        return;
                    }
                    restarted = 0;
                    self.say(JobState::Starting);
                }
                match LocalJob::launch(prepared, ranks, &self.stopping) {
                    Ok(job) => {
                        let mut slot = self.job.lock().unwrap_or_else(|e| e.into_inner());
                        if self.stopping.load(Ordering::SeqCst) {
                            return;
                        }
                        let _ = self.state.send(JobState::Running(job.endpoint.clone()));
                        *slot = Some(job);
                        break;
                    }
                    Err(_) if self.stopping.load(Ordering::SeqCst) => return,
                    Err(error) => reason = format!("starting it again failed: {error:#}"),
                }
            }
        }
    }

    /// Waits until the job's run ends on its own (then: the reason, from
    /// its log) or the viewer stops it (then: `None`).
    fn next_death(&self) -> Option<String> {
        while !self.stopping.load(Ordering::SeqCst) {
            std::thread::sleep(MONITOR_PERIOD);
            let mut slot = self.job.lock().unwrap_or_else(|e| e.into_inner());
            let Some(status) = slot.as_mut().and_then(LocalJob::ended) else {
                continue;
            };
            let reason = slot
                .as_ref()
                .map(|job| job.reason(status))
                .unwrap_or_default();
            // Its files go with it; nothing of it runs any more.
            *slot = None;
            return Some(reason);
        }
        None
    }

    /// Whether a restart was asked for before the viewer stopped the job.
    fn wait_for_a_restart_request(&self) -> bool {
        while !self.stopping.load(Ordering::SeqCst) {
            if self.restarter.take_request() {
                return true;
            }
            std::thread::sleep(MONITOR_PERIOD);
        }
        false
    }

    /// Tells the clients, and the terminal, what became of the job.
    fn say(&self, state: JobState) {
        if let Some(text) = state.describe() {
            eprintln!("viewer: {text}");
        }
        let _ = self.state.send(state);
    }
}

/// What every start of the job renders: the data as a grid file, its scene
/// checked once (a restart goes straight to mpirun).
struct Prepared {
    bin: PathBuf,
    dataset: PathBuf,
}

impl Prepared {
    /// The data as the ranks will read them, and their scene checked;
    /// `say` is told each step as it begins.
    fn new(options: &OpenOptions, say: impl Fn(&str) + Sync) -> Result<Self> {
        let bin = binaries()?;
        let named = options
            .data
            .iter()
            .map(|path| path.display().to_string())
            .collect::<Vec<_>>()
            .join(" and ");
        let dataset = match voxels(options) {
            Some(volume) => volume,
            None => {
                let converting = format!("converting {named} (sgrid prepare; once, then cached)");
                say(&converting);
                // The conversion's own progress (an adaptive build's rounds).
                prepare(&bin, options, &|progress| {
                    say(&format!("{converting}: {progress}"))
                })?
            }
        };
        say(&format!("reading {named} and checking its scene"));
        // The scene exactly as the relay's `--dataset` makes it.
        run_checked(
            Command::new(bin.join("render-node"))
                .arg("check")
                .arg("--dataset")
                .arg(&dataset),
            &|_| {},
        )?;
        Ok(Self { bin, dataset })
    }
}

/// One run of the MPI job: its relay's endpoint, mpirun, the pipe that
/// keeps it alive and its private folder. Dropping it ends the job.
struct LocalJob {
    endpoint: Endpoint,
    mpirun: Child,
    /// The writing end of the relay's standard input (`--watch-stdin`):
    /// when this process ends, however, the job ends.
    lifeline: Option<ChildStdin>,
    state: PathBuf,
}

impl LocalJob {
    /// Starts the job in a new private folder and waits until its relay
    /// listens (or `stopping` is set).
    fn launch(prepared: &Prepared, ranks: u32, stopping: &AtomicBool) -> Result<Self> {
        let state = private_dir()?;
        let job = Self::launch_in(prepared, ranks, &state, stopping);
        if job.is_err() {
            let _ = std::fs::remove_dir_all(&state);
        }
        job
    }

    fn launch_in(
        prepared: &Prepared,
        ranks: u32,
        state: &Path,
        stopping: &AtomicBool,
    ) -> Result<Self> {
        use std::os::unix::process::CommandExt;
        let log = std::fs::File::create(state.join("job.log")).context("creating the job log")?;
        // Shared-memory segments go into the job's folder, so that they go
        // with it even when a rank was killed (left in /dev/shm otherwise).
        let segments = state.join("shm");
        std::fs::create_dir(&segments).context("creating the job's shared-memory folder")?;
        let mut mpirun = Command::new("mpirun")
            .args(["-n", "1"])
            .arg(prepared.bin.join("relay"))
            .arg("--watch-stdin")
            .arg("--state-dir")
            .arg(state)
            .arg("--dataset")
            .arg(&prepared.dataset)
            .args([":", "-n", &ranks.to_string()])
            .arg(prepared.bin.join("render-node"))
            // A workstation may have fewer cores than ranks; as root (a
            // container) OpenMPI refuses to start without being told.
            .env("OMPI_MCA_rmaps_base_oversubscribe", "1")
            .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
            .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
            .env("OMPI_MCA_btl_vader_backing_directory", &segments)
            .stdin(Stdio::piped())
            .stdout(log.try_clone()?)
            .stderr(log)
            // Signals from the terminal are the viewer's to handle.
            .process_group(0)
            .spawn()
            .context("starting mpirun: is OpenMPI installed? (apt-get install openmpi-bin)")?;
        eprintln!(
            "viewer: started the job (mpirun {}), its log and state in {}",
            mpirun.id(),
            state.display()
        );
        let mut job = Self {
            endpoint: Endpoint {
                address: String::new(),
                token: String::new(),
            },
            lifeline: mpirun.stdin.take(),
            mpirun,
            state: state.to_path_buf(),
        };
        job.wait_for_relay(stopping)?;
        Ok(job)
    }

    /// Waits for the relay's endpoint file (written last, once it listens).
    fn wait_for_relay(&mut self, stopping: &AtomicBool) -> Result<()> {
        let started = Instant::now();
        let endpoint = self.state.join("endpoint");
        while !endpoint.exists() {
            if let Some(status) = self.ended() {
                bail!(
                    "the MPI job ended ({status}) before the relay listened:\n{}",
                    self.log()
                );
            }
            if stopping.load(Ordering::SeqCst) {
                bail!("the job was stopped before its relay listened");
            }
            if started.elapsed() > START_LIMIT {
                bail!(
                    "the relay did not listen within {} s:\n{}",
                    START_LIMIT.as_secs(),
                    self.log()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        self.endpoint = Endpoint {
            address: std::fs::read_to_string(&endpoint)?.trim().to_string(),
            token: std::fs::read_to_string(self.state.join("token"))?
                .trim()
                .to_string(),
        };
        Ok(())
    }

    /// How mpirun ended, once it has.
    fn ended(&mut self) -> Option<ExitStatus> {
        self.mpirun.try_wait().ok().flatten()
    }

    /// The job's output so far (relay and ranks).
    fn log(&self) -> String {
        std::fs::read_to_string(self.state.join("job.log")).unwrap_or_default()
    }

    /// Why a job that ended with `status` ended, in a line: the last error
    /// its log names.
    fn reason(&self, status: ExitStatus) -> String {
        let status = match status.code() {
            Some(code) => format!("mpirun exited with status {code}"),
            None => format!("mpirun ended: {status}"),
        };
        match last_error_line(&self.log()) {
            Some(line) => format!("{status}: {line}"),
            None => status,
        }
    }
}

impl Drop for LocalJob {
    fn drop(&mut self) {
        if self.ended().is_none() {
            // SIGTERM to the relay ends the job cleanly (every rank
            // finalizes, mpirun exits 0); a relay still starting sees its
            // standard input end once it listens, and stops then.
            self.lifeline = None;
            if let Ok(pid) = std::fs::read_to_string(self.state.join("relay.pid")) {
                let _ = Command::new("kill").args(["-TERM", pid.trim()]).status();
            }
            let deadline = Instant::now() + Duration::from_secs(15);
            while Instant::now() < deadline && self.ended().is_none() {
                std::thread::sleep(Duration::from_millis(20));
            }
            // mpirun itself only if that did not happen.
            if self.ended().is_none() {
                let _ = self.mpirun.kill();
                let _ = self.mpirun.wait();
            }
        }
        let _ = std::fs::remove_dir_all(&self.state);
    }
}

/// The line of a job log that says best why the job ended: the last one
/// that names an error, a failure, a signal or a killed process; control
/// characters dropped, at most 300 characters.
fn last_error_line(log: &str) -> Option<String> {
    const WORDS: [&str; 7] = [
        "error", "fail", "panic", "abort", "signal", "killed", "noticed",
    ];
    let line = log.lines().rev().find(|line| {
        let lower = line.to_ascii_lowercase();
        WORDS.iter().any(|word| lower.contains(word))
    })?;
    let clean: String = line.chars().filter(|c| !c.is_control()).take(300).collect();
    Some(clean.trim().to_string())
}

/// What an NRRD file starts with (`NRRD0001` to `NRRD0005`).
const NRRD_MAGIC: &[u8] = b"NRRD000";

/// How `sgrid` starts a progress line when `SGRID_PROGRESS_LINES` is set:
/// shown in the window while the data convert, not printed.
const PROGRESS_PREFIX: &str = "sgrid: progress: ";

/// The one NRRD or NIfTI volume DATA names, to render as its voxels (unless
/// `--as-sparse-grid`): told apart by its first bytes, as the ranks tell
/// it apart. Anything else, a path that is not a regular file included,
/// goes to `sgrid prepare`, which names what is wrong with it.
fn voxels(options: &OpenOptions) -> Option<PathBuf> {
    use std::io::Read;
    let [path] = options.data.as_slice() else {
        return None;
    };
    if options.as_sparse_grid || !options.prepare_args.is_empty() {
        return None;
    }
    // A FIFO would block the open: only a regular file is opened.
    if !std::fs::metadata(path).ok()?.is_file() {
        return None;
    }
    // A .nii.gz's header inflates from its first compressed bytes.
    let mut peek = Vec::new();
    let file = std::fs::File::open(path).ok()?;
    file.take(64 << 10).read_to_end(&mut peek).ok()?;
    let mut head = Vec::new();
    if peek.starts_with(&[0x1f, 0x8b]) {
        let inflated = flate2::read::MultiGzDecoder::new(&peek[..]).take(352);
        let _ = { inflated }.read_to_end(&mut head);
    } else {
        head = peek;
    }
    let nifti = |size: i32, at: std::ops::Range<usize>, magic: &[u8]| {
        let declared = head
            .get(..4)
            .map(|b| <[u8; 4]>::try_from(b).expect("4 bytes"));
        declared.is_some_and(|b| [i32::from_le_bytes(b), i32::from_be_bytes(b)].contains(&size))
            && head.get(at) == Some(magic)
    };
    let volume = head.starts_with(NRRD_MAGIC)
        || nifti(348, 344..348, b"n+1\0")
        || nifti(540, 4..8, b"n+2\0");
    volume.then(|| std::path::absolute(path).unwrap_or_else(|_| path.clone()))
}

/// `sgrid prepare`: DATA as a grid file (converted once, then cached);
/// `progress` is told each progress line it prints (`SGRID_PROGRESS_LINES`).
fn prepare(bin: &Path, options: &OpenOptions, progress: &(dyn Fn(&str) + Sync)) -> Result<PathBuf> {
    let output = run_checked(
        Command::new(bin.join("sgrid"))
            .arg("prepare")
            .args(&options.data)
            .args(&options.prepare_args)
            .env("SGRID_PROGRESS_LINES", "1"),
        &|line| {
            if let Some(said) = line.strip_prefix(PROGRESS_PREFIX) {
                progress(said);
            }
        },
    )?;
    let path = output.lines().last().unwrap_or_default().trim();
    if path.is_empty() {
        bail!("sgrid prepare printed no grid file");
    }
    Ok(PathBuf::from(path))
}

/// A tool that failed ([`run_checked`]): its own last words, which were
/// shown as it said them, so the viewer adds nothing to them.
#[derive(Debug)]
pub struct ToolFailed {
    pub said: String,
}

impl std::fmt::Display for ToolFailed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.said)
    }
}

impl std::error::Error for ToolFailed {}

/// What the window says of a failed start: a tool's own words, or the
/// error's chain.
fn error_text(error: &anyhow::Error) -> String {
    match error.downcast_ref::<ToolFailed>() {
        Some(failed) => failed.said.clone(),
        None => format!("{error:#}"),
    }
}

/// Runs a tool to its end; its standard error is passed on line by line as
/// it comes (a conversion's progress), and an error status becomes a
/// [`ToolFailed`] holding its last line.
fn run_checked(command: &mut Command, each_line: &(dyn Fn(&str) + Sync)) -> Result<String> {
    use std::io::{BufRead, Read};
    let program = command.get_program().to_string_lossy().into_owned();
    let mut child = command
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| format!("running {program}"))?;
    let (stdout, stderr) = (child.stdout.take(), child.stderr.take());
    // The tool's stderr, passed on and each line told to `each_line`; its
    // last one kept (a progress line is no last word).
    let read_stderr = move || {
        let mut last = String::new();
        // Bounded: a line longer than 64 KiB is cut.
        let mut lines = std::io::BufReader::new(stderr?.take(1 << 26));
        let mut line = Vec::new();
        while lines.read_until(b'\n', &mut line).ok()? > 0 {
            line.truncate(1 << 16);
            let text = String::from_utf8_lossy(&line);
            let said = text.trim();
            if said.starts_with(PROGRESS_PREFIX) {
                each_line(said);
            } else {
                eprint!("{text}");
                each_line(said);
                if !said.is_empty() {
                    last = said.to_string();
                }
            }
            line.clear();
        }
        Some(last)
    };
    let (out, said) = std::thread::scope(|scope| {
        let last_line = scope.spawn(read_stderr);
        let mut out = Vec::new();
        let read = match stdout {
            Some(mut stdout) => stdout.read_to_end(&mut out).map(|_| ()),
            None => Ok(()),
        };
        let said = last_line.join().ok().flatten().unwrap_or_default();
        (read.map(|()| out), said)
    });
    let out = out.with_context(|| format!("reading {program}'s output"))?;
    let status = child.wait().with_context(|| format!("running {program}"))?;
    if !status.success() {
        let said = match said.is_empty() {
            true => format!("{program} failed ({status})"),
            false => said,
        };
        return Err(ToolFailed { said }.into());
    }
    Ok(String::from_utf8_lossy(&out).into_owned())
}

/// The folder of this executable, where `cargo build` and installs put
/// the other programs.
fn binaries() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("finding the viewer's own executable")?;
    let dir = exe
        .parent()
        .context("the viewer's executable has no folder")?;
    for program in ["sgrid", "render-node", "relay"] {
        if !dir.join(program).exists() {
            bail!(
                "--open needs {program} beside the viewer, in {} (build the whole workspace: cargo build --release --workspace)",
                dir.display()
            );
        }
    }
    Ok(dir.to_path_buf())
}

/// A fresh folder only this user can read, for the job's token, endpoint,
/// log and shared-memory segments: in memory (/dev/shm) where there is one.
fn private_dir() -> Result<PathBuf> {
    use std::os::unix::fs::DirBuilderExt;
    let shm = Path::new("/dev/shm");
    let base = match shm.is_dir() {
        true => shm.to_path_buf(),
        false => std::env::temp_dir(),
    };
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    for attempt in 0..100u32 {
        let dir = base.join(format!(
            "sparsecast-open-{}-{nanos:x}-{attempt}",
            std::process::id()
        ));
        match std::fs::DirBuilder::new().mode(0o700).create(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e).with_context(|| format!("creating {}", dir.display())),
        }
    }
    bail!("could not create a private folder in {}", base.display())
}

#[cfg(test)]
mod voxels_tests {
    use super::*;

    /// NRRD and NIfTI (.nii, .nii.gz: nibabel's fixtures) go to the ranks as
    /// voxels; anything else (a gzip of text, a grid file) to `sgrid prepare`.
    #[test]
    fn volumes_are_told_by_their_first_bytes() {
        let fixtures =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../sparse-grid/tests/fixtures/nifti");
        let folder = std::env::temp_dir().join(format!("viewer-voxels-{}", std::process::id()));
        std::fs::create_dir_all(&folder).unwrap();
        let nrrd = folder.join("v.nrrd");
        std::fs::write(&nrrd, b"NRRD0004\ntype: uchar\n").unwrap();
        let text = folder.join("notes.gz");
        std::fs::write(&text, [0x1f, 0x8b, 8, 0, 0, 0, 0, 0, 0, 3]).unwrap();
        let options = |path: PathBuf| OpenOptions {
            data: vec![path],
            prepare_args: Vec::new(),
            as_sparse_grid: false,
            ranks: 1,
            restarts: 0,
        };
        for name in ["ras-f32.nii", "lps-i16-scaled.nii.gz", "qform-u16.nii"] {
            assert!(voxels(&options(fixtures.join(name))).is_some(), "{name}");
        }
        assert!(voxels(&options(nrrd)).is_some());
        assert!(voxels(&options(text)).is_none());
        let mut converted = options(fixtures.join("ras-f32.nii"));
        converted.as_sparse_grid = true;
        assert!(voxels(&converted).is_none());
        std::fs::remove_dir_all(&folder).unwrap();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tool's progress lines go to the window as they come, and are not
    /// its last words: a failure says the last line that is not one.
    #[test]
    fn a_tools_progress_lines_are_told_as_they_come_and_are_no_last_words() {
        let script = "echo 'sgrid: progress: round 1' >&2; echo 'converting' >&2; \
                      echo 'sgrid: progress: round 2' >&2; echo /tmp/out.sgrid; exit $0";
        let run = |status: &str| {
            let told = std::sync::Mutex::new(Vec::new());
            let result = run_checked(Command::new("sh").args(["-c", script, status]), &|line| {
                told.lock().unwrap().push(line.to_string())
            });
            (result, told.into_inner().unwrap())
        };
        let (output, told) = run("0");
        assert_eq!(output.unwrap(), "/tmp/out.sgrid\n");
        assert_eq!(
            told,
            [
                "sgrid: progress: round 1",
                "converting",
                "sgrid: progress: round 2"
            ]
        );
        let (failed, _) = run("3");
        let error = failed.unwrap_err();
        let failed = error
            .downcast_ref::<ToolFailed>()
            .expect("a tool's failure");
        assert_eq!(failed.said, "converting");
    }
}
