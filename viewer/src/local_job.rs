//! `viewer --open DATA`: the whole pipeline on this machine for one
//! dataset, with no scene file to write. The viewer does not link MPI; it
//! runs the same programs a user would, found beside its own executable:
//! `sgrid prepare` turns DATA (any kind sgrid reads) into a grid file,
//! `render-node check --dataset` makes the scene from it as the ranks will
//! (errors are printed once, here, before any rank starts), then `mpirun`
//! starts the relay (`--dataset`: no scene file) and the render ranks. Dropping the [`LocalJob`] ends the job the way the
//! relay ends it (SIGTERM to the relay: every rank finalizes) and removes
//! its files.

use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// What to open.
#[derive(Clone, Debug)]
pub struct OpenOptions {
    /// A grid file, volume, SG++ pair (grid and coefficients) or Tasmanian
    /// file: whatever `sgrid prepare` takes.
    pub data: Vec<PathBuf>,
    /// More `sgrid prepare` arguments (a raw volume's dims and type).
    pub prepare_args: Vec<String>,
    pub ranks: u32,
}

/// A running local job: the relay's address and token, and the job to end.
pub struct LocalJob {
    pub address: String,
    pub token: String,
    mpirun: Child,
    state: PathBuf,
}

/// How long the relay may take to listen (the ranks read and prepare the
/// grid first).
const START_LIMIT: Duration = Duration::from_secs(600);

impl LocalJob {
    pub fn start(options: &OpenOptions) -> Result<Self> {
        if options.ranks == 0 {
            bail!("--ranks must be at least 1");
        }
        let bin = binaries()?;
        let state = private_dir()?;
        let job = Self::start_in(options, &bin, &state);
        if job.is_err() {
            let _ = std::fs::remove_dir_all(&state);
        }
        job
    }

    fn start_in(options: &OpenOptions, bin: &Path, state: &Path) -> Result<Self> {
        let dataset = prepare(bin, options)?;
        let scene = state.join("scene.toml");
        let dataset_text = dataset
            .to_str()
            .with_context(|| format!("{} is not a UTF-8 path", dataset.display()))?;
        // A JSON string is a valid TOML basic string.
        let line = format!("dataset = {}\n", serde_json::to_string(dataset_text)?);
        std::fs::write(&scene, line).with_context(|| format!("writing {}", scene.display()))?;
        run_checked(
            Command::new(bin.join("render-node"))
                .arg("check")
                .arg(&scene),
        )?;

        let log = std::fs::File::create(state.join("job.log")).context("creating the job log")?;
        let mpirun = Command::new("mpirun")
            .args(["-n", "1"])
            .arg(bin.join("relay"))
            .arg("--state-dir")
            .arg(state)
            .arg("--dataset")
            .arg(&dataset)
            .args([":", "-n", &options.ranks.to_string()])
            .arg(bin.join("render-node"))
            // A workstation may have fewer cores than ranks; as root (a
            // container) OpenMPI refuses to start without being told.
            .env("OMPI_MCA_rmaps_base_oversubscribe", "1")
            .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
            .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
            .stdin(Stdio::null())
            .stdout(log.try_clone()?)
            .stderr(log)
            .spawn()
            .context("starting mpirun: is OpenMPI installed? (apt-get install openmpi-bin)")?;
        let mut job = Self {
            address: String::new(),
            token: String::new(),
            mpirun,
            state: state.to_path_buf(),
        };
        job.wait_for_relay()?;
        Ok(job)
    }

    /// Waits for the relay's endpoint file (written last, once it listens).
    fn wait_for_relay(&mut self) -> Result<()> {
        let started = Instant::now();
        let endpoint = self.state.join("endpoint");
        while !endpoint.exists() {
            if let Some(status) = self.mpirun.try_wait()? {
                bail!(
                    "the MPI job ended ({status}) before the relay listened:\n{}",
                    self.log()
                );
            }
            if started.elapsed() > START_LIMIT {
                bail!(
                    "the relay did not listen within {} s:\n{}",
                    START_LIMIT.as_secs(),
                    self.log()
                );
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        self.address = std::fs::read_to_string(&endpoint)?.trim().to_string();
        self.token = std::fs::read_to_string(self.state.join("token"))?
            .trim()
            .to_string();
        Ok(())
    }

    /// The job's output so far (relay and ranks).
    pub fn log(&self) -> String {
        std::fs::read_to_string(self.state.join("job.log")).unwrap_or_default()
    }
}

impl Drop for LocalJob {
    fn drop(&mut self) {
        // SIGTERM to the relay ends the job cleanly (every rank finalizes,
        // mpirun exits 0); mpirun itself only if that does not happen.
        if let Ok(pid) = std::fs::read_to_string(self.state.join("relay.pid")) {
            let _ = Command::new("kill").args(["-TERM", pid.trim()]).status();
        }
        let deadline = Instant::now() + Duration::from_secs(15);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.mpirun.try_wait() {
                break;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        if let Ok(None) = self.mpirun.try_wait() {
            let _ = self.mpirun.kill();
            let _ = self.mpirun.wait();
        }
        let _ = std::fs::remove_dir_all(&self.state);
    }
}

/// `sgrid prepare`: DATA as a grid file (converted once, then cached).
fn prepare(bin: &Path, options: &OpenOptions) -> Result<PathBuf> {
    let output = run_checked(
        Command::new(bin.join("sgrid"))
            .arg("prepare")
            .args(&options.data)
            .args(&options.prepare_args),
    )?;
    let path = output.lines().last().unwrap_or_default().trim();
    if path.is_empty() {
        bail!("sgrid prepare printed no grid file");
    }
    Ok(PathBuf::from(path))
}

/// Runs a tool to its end; its standard error is shown as it comes (a
/// conversion's progress bar), its error status becomes an error.
fn run_checked(command: &mut Command) -> Result<String> {
    let program = command.get_program().to_string_lossy().into_owned();
    let output = command
        .stderr(Stdio::inherit())
        .output()
        .with_context(|| format!("running {program}"))?;
    if !output.status.success() {
        bail!("{program} failed ({})", output.status);
    }
    Ok(String::from_utf8_lossy(&output.stdout).into_owned())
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

/// A fresh folder only this user can read, for the job's scene, token and
/// endpoint.
fn private_dir() -> Result<PathBuf> {
    use std::os::unix::fs::DirBuilderExt;
    let base = std::env::temp_dir();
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
