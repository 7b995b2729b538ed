//! Harness for sparsecast's end-to-end tests: starts the real MPI job
//! (relay + render ranks under `mpirun`, wrapped in `timeout -k`), runs the
//! real viewer binary, and reads frames back. Everything runs on loopback and
//! is cleaned up on drop, even when a test fails.
//!
//! The binaries come from the same target directory as the tests
//! (`cargo build --release --workspace` first; the test script does), or
//! from `SPARSECAST_BIN_DIR`.

pub mod slurm;
pub mod ssh;

use anyhow::{bail, Context, Result};
use std::collections::BTreeMap;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Condvar, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// Hard limit for one MPI job of a test, enforced by `timeout -k`.
pub const JOB_LIMIT_SECS: u32 = 120;

/// Whether a test holds the one job slot of this test process.
static JOB_SLOT_TAKEN: Mutex<bool> = Mutex::new(false);
static JOB_SLOT_FREED: Condvar = Condvar::new();

/// The right to run a whole job (relay, ranks, viewers) with this test
/// process's cores to itself, held until dropped; see [`one_job_at_a_time`].
#[must_use = "the slot is free again as soon as the guard is dropped"]
pub struct JobSlot(());

/// Waits until no other test of this process holds the job slot, then
/// holds it until the returned guard is dropped.
///
/// Tests that run a job and check wall-clock bounds must not run side by
/// side on a machine of few cores: they starve each other (the slow-client
/// test of `relay_stress.rs` took 11 s on CI instead of 0.8 s). Take the
/// slot first thing in such a test, for as long as the test lives:
/// `let _alone = sparsecast_tests::one_job_at_a_time();`.
///
/// It works the same in `#[test]` and `#[tokio::test]` functions: each test
/// runs on its own thread (an async one on its own runtime), so waiting
/// here blocks only that test. The guard is no lock guard (it may be held
/// across `.await`), and a test that fails while holding it frees it.
/// Cargo runs test binaries one after another, so one process is the
/// whole world here.
pub fn one_job_at_a_time() -> JobSlot {
    // A test that panicked holding the mutex (it never does: the mutex is
    // held only to flip the flag) would poison it; the flag is still right.
    let mut taken = JOB_SLOT_TAKEN.lock().unwrap_or_else(|e| e.into_inner());
    while *taken {
        taken = JOB_SLOT_FREED
            .wait(taken)
            .unwrap_or_else(|e| e.into_inner());
    }
    *taken = true;
    JobSlot(())
}

impl Drop for JobSlot {
    fn drop(&mut self) {
        *JOB_SLOT_TAKEN.lock().unwrap_or_else(|e| e.into_inner()) = false;
        JOB_SLOT_FREED.notify_one();
    }
}

pub fn bin_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("SPARSECAST_BIN_DIR") {
        return dir.into();
    }
    // target/<profile>/deps/<test binary> -> target/<profile>
    let exe = std::env::current_exe().expect("test executable path");
    exe.parent()
        .and_then(Path::parent)
        .expect("target dir")
        .to_path_buf()
}

/// The path of the workspace's binary `name`, refused (a panic that says
/// what to rebuild) when it is older than a source it is built from: a test
/// must never pass or fail on the code of an earlier build.
///
/// With `SPARSECAST_BIN_DIR` set the binaries are taken as they are (how
/// old binaries are tested on purpose), with a line on stderr saying so.
pub fn bin(name: &str) -> PathBuf {
    let path = bin_dir().join(name);
    assert!(
        path.exists(),
        "{} is missing: run `cargo build --release --workspace` first",
        path.display()
    );
    if let Some(dir) = std::env::var_os("SPARSECAST_BIN_DIR") {
        static SAID: std::sync::Once = std::sync::Once::new();
        SAID.call_once(|| {
            eprintln!(
                "SPARSECAST_BIN_DIR={}: its binaries are used as they are, not checked \
                 against the sources",
                Path::new(&dir).display()
            )
        });
        return path;
    }
    // Checked once per binary and test process.
    static CHECKED: Mutex<BTreeMap<PathBuf, Option<String>>> = Mutex::new(BTreeMap::new());
    let mut checked = CHECKED.lock().unwrap_or_else(|e| e.into_inner());
    let refusal = checked
        .entry(path.clone())
        .or_insert_with(|| staleness(&path, &sources_of(&path), workspace_root()));
    if let Some(refusal) = refusal {
        panic!("{refusal}");
    }
    path
}

/// The workspace's root directory (this crate is `tests/` in it).
fn workspace_root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

/// The workspace crates whose binaries the tests run.
const SOURCE_CRATES: &[&str] = &[
    "sparse-grid",
    "protocol",
    "cluster",
    "render-node",
    "relay",
    "viewer",
];

/// The source files `binary` is built from: those cargo listed in its
/// dep-info file beside it (`relay.d` for `relay`: every source file of
/// the workspace crates it is made of, files they `include_str!` too, and
/// nothing of the crates it does not depend on, whose changes do not
/// rebuild it). Without that file: every `*.rs` under the crates' `src`,
/// their `Cargo.toml`s, the workspace's `Cargo.toml` and `Cargo.lock`,
/// found once.
fn sources_of(binary: &Path) -> Vec<PathBuf> {
    if let Ok(text) = std::fs::read_to_string(binary.with_extension("d")) {
        let sources = dep_info_sources(&text, binary);
        if !sources.is_empty() {
            return sources;
        }
    }
    static WORKSPACE: OnceLock<Vec<PathBuf>> = OnceLock::new();
    WORKSPACE
        .get_or_init(|| workspace_sources(workspace_root()))
        .clone()
}

/// The prerequisites of `target` in a Makefile-style dep-info file as
/// cargo writes it (`target: a.rs b\ c.rs`, a backslash before a space in
/// a name).
fn dep_info_sources(text: &str, target: &Path) -> Vec<PathBuf> {
    let target = target.to_string_lossy();
    for line in text.lines() {
        let mut words = split_dep_info_words(line).into_iter();
        let Some(first) = words.next() else {
            continue;
        };
        if first.strip_suffix(':') == Some(target.as_ref()) {
            return words.map(PathBuf::from).collect();
        }
    }
    Vec::new()
}

fn split_dep_info_words(line: &str) -> Vec<String> {
    let mut words = Vec::new();
    let mut word = String::new();
    let mut chars = line.chars();
    while let Some(c) = chars.next() {
        match c {
            '\\' => word.extend(chars.next()),
            ' ' => {
                if !word.is_empty() {
                    words.push(std::mem::take(&mut word));
                }
            }
            c => word.push(c),
        }
    }
    if !word.is_empty() {
        words.push(word);
    }
    words
}

/// Every `*.rs` under `<crate>/src` of [`SOURCE_CRATES`] in `root`, their
/// `Cargo.toml`s, and `root`'s `Cargo.toml` and `Cargo.lock`.
fn workspace_sources(root: &Path) -> Vec<PathBuf> {
    fn rust_files(dir: &Path, found: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                rust_files(&path, found);
            } else if path.extension().is_some_and(|e| e == "rs") {
                found.push(path);
            }
        }
    }
    let mut found = vec![root.join("Cargo.toml"), root.join("Cargo.lock")];
    for name in SOURCE_CRATES {
        found.push(root.join(name).join("Cargo.toml"));
        rust_files(&root.join(name).join("src"), &mut found);
    }
    found
}

/// Why `binary` must not be run: it is missing, or older than the newest
/// of `sources` that exist (paths shown relative to `root`). None when it
/// is current.
fn staleness(binary: &Path, sources: &[PathBuf], root: &Path) -> Option<String> {
    let shown = |path: &Path| -> String {
        let root = root.canonicalize().unwrap_or_else(|_| root.to_path_buf());
        let path = path.canonicalize().unwrap_or_else(|_| path.to_path_buf());
        path.strip_prefix(&root)
            .unwrap_or(&path)
            .display()
            .to_string()
    };
    let modified = |path: &Path| std::fs::metadata(path).and_then(|m| m.modified()).ok();
    let Some(built) = modified(binary) else {
        return Some(format!(
            "{} is missing: run cargo build --release --workspace",
            shown(binary)
        ));
    };
    let (newest, changed) = sources
        .iter()
        .filter_map(|source| Some((source, modified(source)?)))
        .max_by_key(|(_, changed)| *changed)?;
    (changed > built).then(|| {
        format!(
            "{} is older than {}: run cargo build --release --workspace",
            shown(binary),
            shown(newest)
        )
    })
}

/// A fresh private directory for one job's state files.
pub(crate) fn fresh_dir(label: &str) -> PathBuf {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let dir = std::env::temp_dir().join(format!(
        "sparsecast-test-{}-{}-{label}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("creating a test directory");
    dir
}

/// One running MPI job: relay rank 0 plus render ranks.
pub struct Job {
    child: Option<Child>,
    pub dir: PathBuf,
    pub address: String,
    pub token_file: PathBuf,
}

pub struct JobSpec<'a> {
    pub render_ranks: u32,
    pub render_args: &'a [&'a str],
    pub relay_args: &'a [&'a str],
}

impl Default for JobSpec<'_> {
    fn default() -> Self {
        Self {
            render_ranks: 3,
            render_args: &[],
            relay_args: &[],
        }
    }
}

fn mpirun_command(dir: &Path, spec: &JobSpec) -> Command {
    let mut command = Command::new("timeout");
    command
        .args([
            "-k",
            "5",
            &JOB_LIMIT_SECS.to_string(),
            "mpirun",
            "--oversubscribe",
            "--allow-run-as-root",
        ])
        // Loopback only.
        .args([
            "--mca",
            "btl_tcp_if_include",
            "lo",
            "--mca",
            "oob_tcp_if_include",
            "lo",
        ])
        // OpenMPI's shared-memory segments go in the job's directory, not
        // /dev/shm: a killed or aborted job leaves them behind (4 MiB per
        // process), and the job's directory is removed at the end.
        .arg("--mca")
        .arg("btl_vader_backing_directory")
        .arg(dir)
        .args(["-n", "1"])
        .arg(bin("relay"))
        .arg("--state-dir")
        .arg(dir)
        .args(spec.relay_args)
        .args([":", "-n", &spec.render_ranks.to_string()])
        .arg(bin("render-node"))
        .args(spec.render_args)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(dir.join("job.out")).unwrap())
        .stderr(std::fs::File::create(dir.join("job.err")).unwrap())
        // Own process group: the whole job can be signalled at once.
        .process_group(0);
    command
}

impl Job {
    /// Starts the job without waiting for the relay.
    pub fn spawn(spec: &JobSpec) -> Result<Job> {
        let dir = fresh_dir("job");
        let child = mpirun_command(&dir, spec)
            .spawn()
            .context("starting mpirun (is OpenMPI installed?)")?;
        Ok(Job {
            child: Some(child),
            token_file: dir.join("token"),
            address: String::new(),
            dir,
        })
    }

    /// Starts the job and waits (at most 30 s) for the relay to listen.
    pub fn start(spec: &JobSpec) -> Result<Job> {
        let mut job = Self::spawn(spec)?;
        let endpoint = job.dir.join("endpoint");
        let deadline = Instant::now() + Duration::from_secs(30);
        while !endpoint.exists() {
            if let Some(status) = job.child.as_mut().unwrap().try_wait()? {
                bail!(
                    "the MPI job exited with {status} before listening:\n{}",
                    job.stderr()
                );
            }
            if Instant::now() > deadline {
                bail!(
                    "the relay did not report an endpoint within 30 s:\n{}",
                    job.stderr()
                );
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        job.address = std::fs::read_to_string(&endpoint)?.trim().to_string();
        Ok(job)
    }

    pub fn stderr(&self) -> String {
        std::fs::read_to_string(self.dir.join("job.err")).unwrap_or_default()
    }

    pub fn stdout(&self) -> String {
        std::fs::read_to_string(self.dir.join("job.out")).unwrap_or_default()
    }

    pub fn token(&self) -> String {
        std::fs::read_to_string(&self.token_file)
            .expect("token file")
            .trim()
            .to_string()
    }

    /// Signals the relay process, which then ends the job: every rank leaves
    /// through MPI_Finalize and mpirun exits 0. (Signalling mpirun instead
    /// makes it exit 1 and kill the ranks after its own grace period.)
    fn signal_relay(&self, signal: &str) {
        let pid = std::fs::read_to_string(self.dir.join("relay.pid")).unwrap_or_default();
        let _ = Command::new("kill").args([signal, pid.trim()]).status();
    }

    /// Waits up to `limit` for the job to end by itself.
    pub fn wait_for_exit(&mut self, limit: Duration) -> Result<ExitStatus> {
        let deadline = Instant::now() + limit;
        loop {
            if let Some(status) = self.child.as_mut().unwrap().try_wait()? {
                self.child = None;
                return Ok(status);
            }
            if Instant::now() > deadline {
                bail!("the MPI job still runs after {limit:?}");
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// SIGTERM to the relay; returns the exit status once every rank has
    /// finalized (at most 20 s).
    pub fn stop(&mut self) -> Result<ExitStatus> {
        self.stop_with("-TERM")
    }

    /// [`Job::stop`] with another signal for the relay, e.g. "-INT".
    pub fn stop_with(&mut self, signal: &str) -> Result<ExitStatus> {
        self.signal_relay(signal);
        self.wait_for_exit(Duration::from_secs(20))
    }
}

/// SIGKILL to the process group `child` leads (it was spawned with
/// `process_group(0)`), then reaps it: how every harness process ends.
pub fn kill_group(child: &mut Child) {
    let _ = Command::new("kill")
        .args(["-KILL", "--", &format!("-{}", child.id())])
        .status();
    let _ = child.wait();
}

impl Drop for Job {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            kill_group(&mut child);
        }
        if std::thread::panicking() {
            // Keep the logs of a failed test, not its shared memory.
            remove_shared_memory_segments(&self.dir);
        } else {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

fn remove_shared_memory_segments(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        if entry
            .file_name()
            .to_string_lossy()
            .starts_with("vader_segment.")
        {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// The headless viewer on `job` with `extra` arguments, writing `output`,
/// bounded by `timeout -k` after `limit_secs`.
pub fn headless_command(job: &Job, extra: &[&str], output: &Path, limit_secs: u32) -> Command {
    let mut command = Command::new("timeout");
    command
        .args(["-k", "5", &limit_secs.to_string()])
        .arg(bin("viewer"))
        .args(["--headless", "--connect", &job.address, "--token-file"])
        .arg(&job.token_file)
        .args(extra)
        .arg("-o")
        .arg(output)
        .stdin(Stdio::null());
    command
}

/// Runs the headless viewer against `job`, bounded by `timeout -k`.
pub fn headless(job: &Job, extra: &[&str], output: &Path) -> Result<Output> {
    Ok(headless_command(job, extra, output, 90).output()?)
}

/// A decoded RGBA8 image.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

pub fn read_png(path: &Path) -> Result<Image> {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path)?));
    let mut reader = decoder.read_info()?;
    let mut rgba = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut rgba)?;
    rgba.truncate(info.buffer_size());
    if info.color_type != png::ColorType::Rgba {
        bail!("{} is {:?}, not RGBA", path.display(), info.color_type);
    }
    Ok(Image {
        width: info.width,
        height: info.height,
        rgba,
    })
}

/// A reviewable text form of an image for insta snapshots: its size, an
/// FNV-1a hash of the exact bytes, and a coarse grey-level picture.
pub fn digest(image: &Image) -> String {
    let hash = image.rgba.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
    });
    let mut text = format!("{}x{} fnv1a64 {hash:016x}\n", image.width, image.height);
    const RAMP: &[u8] = b" .:-=+*#%@";
    let (columns, rows) = (48u32.min(image.width), 24u32.min(image.height));
    for row in 0..rows {
        for column in 0..columns {
            let (x0, x1) = (
                column * image.width / columns,
                (column + 1) * image.width / columns,
            );
            let (y0, y1) = (row * image.height / rows, (row + 1) * image.height / rows);
            let mut sum = 0u64;
            for y in y0..y1 {
                for x in x0..x1 {
                    let p = ((y * image.width + x) * 4) as usize;
                    sum += (image.rgba[p] as u64
                        + image.rgba[p + 1] as u64
                        + image.rgba[p + 2] as u64)
                        / 3;
                }
            }
            let mean = sum / ((x1 - x0) * (y1 - y0)) as u64;
            text.push(RAMP[(mean as usize * (RAMP.len() - 1) + 127) / 255] as char);
        }
        text.push_str("|\n");
    }
    text
}

/// A private scratch directory for a test's files, removed on drop (kept
/// when the test fails, for a look).
pub struct Scratch(PathBuf);

impl Scratch {
    pub fn new() -> Self {
        Scratch(fresh_dir("scratch"))
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Default for Scratch {
    fn default() -> Self {
        Self::new()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

const BLOBS: &str = include_str!("../../scenes/blobs.toml");

/// `render-node render` (the offline renderer) of the scene `text`, written
/// as `name.toml` in `scratch`, to `output` there (.png or .exr): its path.
/// Panics with the renderer's stderr if it fails.
pub fn render_offline(scratch: &Scratch, name: &str, text: &str, output: &str) -> PathBuf {
    let scene = scratch.path(&format!("{name}.toml"));
    std::fs::write(&scene, text).unwrap();
    let output = scratch.path(output);
    let out = Command::new("timeout")
        .args(["-k", "5", "120"])
        .arg(bin("render-node"))
        // --force: a test may render the same name twice (repeatability).
        .args(["render", "--force", "--scene"])
        .arg(&scene)
        .arg("-o")
        .arg(&output)
        .output()
        .expect("running render-node render");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    output
}

/// The built-in scene's blobs in each mode: X-ray is the built-in scene
/// itself; volume and iso-surfaces need a transfer function or surfaces,
/// which their scene files add.
pub fn mode_scene(mode: &str) -> String {
    match mode {
        "volume" => include_str!("../../scenes/blobs-volume.toml").into(),
        "iso" => include_str!("../../scenes/blobs-iso.toml").into(),
        _ => BLOBS.replace("mode = \"xray\"", &format!("mode = \"{mode}\"")),
    }
}

/// Runs `command`, which must succeed (else the test fails with its
/// stderr): its stdout.
pub fn stdout_of(command: &mut Command) -> String {
    let output = command.output().unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// Runs `sgrid ARGS --force` (bounded to 120 s), which must succeed: its
/// stdout. `--force`: tests build fixtures again into the same names;
/// refusing to replace a file is `hostile_files.rs`'s to test.
pub fn sgrid(args: &[&str]) -> String {
    stdout_of(
        Command::new("timeout")
            .args(["-k", "5", "120"])
            .arg(bin("sgrid"))
            .args(args)
            .arg("--force"),
    )
}

/// `g.sgrid` in `scratch`: the Genz Gaussian at `level`, made by `sgrid
/// build`.
pub fn genz_gaussian_grid(scratch: &Scratch, level: u32) -> PathBuf {
    let grid = scratch.path("g.sgrid");
    let (level, path) = (level.to_string(), grid.to_str().unwrap());
    sgrid(&[
        "build",
        "--function",
        "genz_gaussian",
        "--level",
        &level,
        "-o",
        path,
    ]);
    grid
}

/// The blobs' regular grid file of `level`, `name` in `scratch` (made by
/// `sgrid build`): a small real grid for tests that need any.
pub fn blobs_grid(scratch: &Scratch, name: &str, level: u32) -> PathBuf {
    let grid = scratch.path(name);
    let level = level.to_string();
    let path = grid.to_str().expect("a UTF-8 scratch path");
    sgrid(&[
        "build",
        "--function",
        "blobs",
        "--level",
        &level,
        "-o",
        path,
    ]);
    grid
}

/// A 5D grid file of the moving Gaussian (a fifth axis widening it) at
/// `level`, linearBoundary, made by `sgrid build --dim 5` in `scratch`.
pub fn five_dimensional_grid(scratch: &Scratch, level: u32) -> PathBuf {
    let grid = scratch.path(&format!("moving-5d-{level}.sgrid"));
    let level = level.to_string();
    sgrid(&[
        "build",
        "--function",
        "moving_gaussian",
        "--dim",
        "5",
        "--level",
        &level,
        "--basis",
        "linearBoundary",
        "-o",
        grid.to_str().unwrap(),
    ]);
    grid
}

/// Whether two float images are equal bit for bit.
pub fn same_bits(a: &[[f32; 4]], b: &[[f32; 4]]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(a, b)| a.map(f32::to_bits) == b.map(f32::to_bits))
}

/// The first layer of an EXR file as RGBA floats, row-major.
pub fn read_exr(path: &std::path::Path) -> (usize, Vec<[f32; 4]>) {
    let image = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |resolution, _| {
            (
                resolution.width(),
                vec![[0f32; 4]; resolution.width() * resolution.height()],
            )
        },
        |(width, pixels), position, (r, g, b, a): (f32, f32, f32, f32)| {
            pixels[position.y() * *width + position.x()] = [r, g, b, a]
        },
    )
    .unwrap();
    image.layer_data.channel_data.pixels
}

/// A single-file NIfTI-1 volume (little-endian, `vox_offset` 352): `dims`
/// voxels of `datatype` (`bitpix` bits each) whose voxel centres lie at
/// `sform · (i, j, k, 1)` (sform_code 1), followed by `data` (which may
/// be empty: a header alone).
pub fn nifti1(
    dims: [i16; 3],
    datatype: i16,
    bitpix: i16,
    sform: [[f32; 4]; 3],
    data: &[u8],
) -> Vec<u8> {
    let mut header = vec![0u8; 352];
    let mut put = |at: usize, bytes: &[u8]| header[at..at + bytes.len()].copy_from_slice(bytes);
    put(0, &348i32.to_le_bytes());
    for (i, d) in [3, dims[0], dims[1], dims[2], 1, 1, 1, 1]
        .iter()
        .enumerate()
    {
        put(40 + 2 * i, &d.to_le_bytes());
    }
    put(70, &datatype.to_le_bytes());
    put(72, &bitpix.to_le_bytes());
    for i in 0..8 {
        put(76 + 4 * i, &1f32.to_le_bytes());
    }
    put(108, &352f32.to_le_bytes());
    put(254, &1i16.to_le_bytes());
    for (r, row) in sform.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            put(280 + 16 * r + 4 * c, &v.to_le_bytes());
        }
    }
    put(344, b"n+1\0");
    [&header[..], data].concat()
}

/// The milliseconds of the last "frame complete: PIXELS pixels in MS ms"
/// line a headless viewer printed in `output` ("?" if none).
pub fn last_frame_ms(output: &str, pixels: u64) -> &str {
    let prefix = format!("frame complete: {pixels} pixels in ");
    output
        .lines()
        .rev()
        .filter_map(|l| l.strip_prefix(prefix.as_str()))
        .find_map(|rest| rest.split(' ').next())
        .unwrap_or("?")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::SystemTime;

    /// Sets `path`'s modification time to `seconds` after the epoch.
    fn touch(path: &Path, seconds: u64) {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).unwrap();
        }
        if !path.exists() {
            std::fs::write(path, "").unwrap();
        }
        let at = SystemTime::UNIX_EPOCH + Duration::from_secs(seconds);
        std::fs::File::options()
            .write(true)
            .open(path)
            .unwrap()
            .set_modified(at)
            .unwrap();
    }

    #[test]
    fn a_binary_older_than_its_newest_source_is_refused_by_name() {
        let root = fresh_dir("staleness");
        let relay = root.join("target/release/relay");
        let server = root.join("relay/src/server.rs");
        let main = root.join("relay/src/main.rs");
        touch(&main, 1_000);
        touch(&server, 2_000);
        touch(&relay, 1_500);
        let sources = [main.clone(), server.clone(), root.join("relay/src/gone.rs")];
        assert_eq!(
            staleness(&relay, &sources, &root).as_deref(),
            Some("target/release/relay is older than relay/src/server.rs: run cargo build --release --workspace")
        );
        // Built after every source (a deleted one does not count): current.
        touch(&relay, 2_000);
        assert_eq!(staleness(&relay, &sources, &root), None);
        touch(&relay, 2_001);
        assert_eq!(staleness(&relay, &sources, &root), None);
        // A source changed after the build.
        touch(&main, 2_002);
        assert_eq!(
            staleness(&relay, &sources, &root).as_deref(),
            Some("target/release/relay is older than relay/src/main.rs: run cargo build --release --workspace")
        );
        let missing = root.join("target/release/viewer");
        assert_eq!(
            staleness(&missing, &sources, &root).as_deref(),
            Some("target/release/viewer is missing: run cargo build --release --workspace")
        );
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn the_workspace_sources_are_every_crates_rust_files_and_manifests() {
        let root = fresh_dir("sources");
        for file in [
            "Cargo.toml",
            "Cargo.lock",
            "relay/Cargo.toml",
            "relay/src/main.rs",
            "relay/src/client/tests.rs",
            "relay/src/notes.txt",
            "relay/benches/b.rs",
            "protocol/src/lib.rs",
            "tests/src/lib.rs",
            "target/release/build/x/out/generated.rs",
        ] {
            touch(&root.join(file), 1_000);
        }
        let mut found: Vec<String> = workspace_sources(&root)
            .iter()
            .filter(|path| path.exists())
            .map(|path| path.strip_prefix(&root).unwrap().display().to_string())
            .collect();
        found.sort();
        assert_eq!(
            found,
            [
                "Cargo.lock",
                "Cargo.toml",
                "protocol/src/lib.rs",
                "relay/Cargo.toml",
                "relay/src/client/tests.rs",
                "relay/src/main.rs",
            ]
        );
        // The newest of them decides.
        touch(&root.join("target/release/relay"), 1_500);
        let sources = workspace_sources(&root);
        assert_eq!(
            staleness(&root.join("target/release/relay"), &sources, &root),
            None
        );
        touch(&root.join("protocol/src/lib.rs"), 1_600);
        assert_eq!(
            staleness(&root.join("target/release/relay"), &sources, &root).as_deref(),
            Some("target/release/relay is older than protocol/src/lib.rs: run cargo build --release --workspace")
        );
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn dep_info_lists_the_prerequisites_of_its_target() {
        // Cargo writes one line per target.
        let text = "/w/target/release/relay: /w/relay/src/main.rs /w/cluster/src/lib.rs \
                    /w/scenes/my\\ scene.toml\n\n/w/relay/src/main.rs:\n";
        let sources = dep_info_sources(text, Path::new("/w/target/release/relay"));
        assert_eq!(
            sources,
            [
                PathBuf::from("/w/relay/src/main.rs"),
                PathBuf::from("/w/cluster/src/lib.rs"),
                PathBuf::from("/w/scenes/my scene.toml"),
            ]
        );
        assert!(dep_info_sources(text, Path::new("/w/target/release/viewer")).is_empty());
    }

    #[test]
    fn the_job_slot_is_held_by_one_test_at_a_time() {
        let inside = std::sync::Arc::new(AtomicU32::new(0));
        let most = std::sync::Arc::new(AtomicU32::new(0));
        let threads: Vec<_> = (0..4)
            .map(|_| {
                let (inside, most) = (inside.clone(), most.clone());
                std::thread::spawn(move || {
                    for _ in 0..5 {
                        let _slot = one_job_at_a_time();
                        let now = inside.fetch_add(1, Ordering::SeqCst) + 1;
                        most.fetch_max(now, Ordering::SeqCst);
                        std::thread::sleep(Duration::from_millis(2));
                        inside.fetch_sub(1, Ordering::SeqCst);
                    }
                })
            })
            .collect();
        for thread in threads {
            thread.join().unwrap();
        }
        assert_eq!(most.load(Ordering::SeqCst), 1);
        // And it is free again.
        drop(one_job_at_a_time());
    }
}
