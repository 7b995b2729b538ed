//! `viewer --open` owns its job, through the real programs (sgrid, mpirun,
//! relay, render ranks, the viewer headless and in a window under Xvfb):
//! SIGTERM, SIGHUP, SIGINT, a closed window and a killed viewer each end
//! the job and remove its folder; a render rank killed during a frame makes
//! the job start again and the frame complete with no user action, or,
//! with `--restarts 0`, the viewer say that the job ended and why.
//!
//! Every process the viewer starts is followed through /proc, so that one
//! left behind is named (and killed) whatever process group it is in.

use sparsecast_tests::{bin, Scratch};
use std::collections::BTreeMap;
use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// `/proc/PID/stat`: parent, state and start time (in clock ticks), and
/// the program's name.
fn stat(pid: u32) -> Option<(u32, char, u64, String)> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let (name, rest) = text.split_at(text.rfind(')')?);
    let name = name.split_once('(')?.1.to_string();
    let fields: Vec<&str> = rest[1..].split_whitespace().collect();
    let state = fields.first()?.chars().next()?;
    Some((
        fields.get(1)?.parse().ok()?,
        state,
        fields.get(19)?.parse().ok()?,
        name,
    ))
}

/// Every process below `root` now.
fn descendants(root: u32) -> Vec<u32> {
    let mut children: BTreeMap<u32, Vec<u32>> = BTreeMap::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        if let Some(pid) = entry.file_name().to_str().and_then(|n| n.parse().ok()) {
            if let Some((parent, ..)) = stat(pid) {
                children.entry(parent).or_default().push(pid);
            }
        }
    }
    let mut found = Vec::new();
    let mut queue = vec![root];
    while let Some(pid) = queue.pop() {
        for &child in children.get(&pid).into_iter().flatten() {
            found.push(child);
            queue.push(child);
        }
    }
    found
}

/// Follows the processes below a root as they come (sampled every 20 ms):
/// which of them are still alive later, even once the root has gone and
/// they were handed to init. Kills the survivors when dropped.
struct ProcessWatch {
    /// Each process seen: its start time (a reused pid is another one)
    /// and name.
    seen: Arc<Mutex<BTreeMap<u32, (u64, String)>>>,
    done: Arc<AtomicBool>,
}

impl ProcessWatch {
    fn start(root: u32) -> Self {
        let seen = Arc::new(Mutex::new(BTreeMap::new()));
        let done = Arc::new(AtomicBool::new(false));
        let (seen_, done_) = (seen.clone(), done.clone());
        std::thread::spawn(move || {
            // The root's own processes; once it has gone, theirs.
            let mut roots = vec![root];
            while !done_.load(Ordering::Relaxed) {
                let mut found = Vec::new();
                for &r in &roots {
                    found.extend(descendants(r));
                }
                let mut seen = seen_.lock().unwrap();
                for pid in found {
                    // The newest name: a child is first seen as its
                    // parent, before it runs its own program.
                    if let Some((_, _, start, name)) = stat(pid) {
                        seen.insert(pid, (start, name));
                    }
                }
                roots = std::iter::once(root).chain(seen.keys().copied()).collect();
                drop(seen);
                std::thread::sleep(Duration::from_millis(20));
            }
        });
        Self { seen, done }
    }

    /// The processes seen that still run (zombies count as gone).
    fn alive(&self) -> Vec<(u32, String)> {
        let seen = self.seen.lock().unwrap();
        seen.iter()
            .filter(|(&pid, (start, _))| {
                stat(pid).is_some_and(|(_, state, s, _)| s == *start && state != 'Z')
            })
            .map(|(&pid, (_, name))| (pid, name.clone()))
            .collect()
    }

    /// The pids of the processes called `name` that run now.
    fn running(&self, name: &str) -> Vec<u32> {
        self.alive()
            .into_iter()
            .filter(|(_, n)| n == name)
            .map(|(pid, _)| pid)
            .collect()
    }

    /// Waits up to `limit` for every process seen to end; those left.
    fn wait_all_gone(&self, limit: Duration) -> Vec<(u32, String)> {
        let deadline = Instant::now() + limit;
        loop {
            let alive = self.alive();
            if alive.is_empty() || Instant::now() > deadline {
                return alive;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for ProcessWatch {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Relaxed);
        for (pid, _) in self.alive() {
            let _ = Command::new("kill")
                .args(["-KILL", &pid.to_string()])
                .status();
        }
    }
}

/// The relay's state folder, from its command line (`--state-dir DIR`).
fn state_dir_of(relay: u32) -> Option<PathBuf> {
    let line = std::fs::read(format!("/proc/{relay}/cmdline")).ok()?;
    let args: Vec<&[u8]> = line.split(|&b| b == 0).collect();
    let at = args.iter().position(|&a| a == b"--state-dir")?;
    let dir = std::str::from_utf8(args.get(at + 1)?).ok()?;
    Some(PathBuf::from(dir))
}

/// Waits up to `limit` for `condition`.
fn wait_for(limit: Duration, mut condition: impl FnMut() -> bool) -> bool {
    let deadline = Instant::now() + limit;
    while Instant::now() < deadline {
        if condition() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    condition()
}

/// A viewer run: its process (under `timeout -k`), the processes it
/// starts, and its output lines as they come, each with when it came.
struct Run {
    child: Child,
    watch: ProcessWatch,
    lines: Arc<Mutex<Vec<(Instant, String)>>>,
}

impl Run {
    /// `command`, bounded by `timeout -k 5 LIMIT`, with stdout and
    /// stderr read line by line.
    fn start(limit_secs: u32, program: &Path, args: &[String], env: &[(&str, &Path)]) -> Run {
        let mut command = Command::new("timeout");
        command
            .args(["-k", "5", &limit_secs.to_string()])
            .arg(program)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        for (name, value) in env {
            command.env(name, value);
        }
        let mut child = command.spawn().expect("starting the viewer");
        let watch = ProcessWatch::start(child.id());
        let lines = Arc::new(Mutex::new(Vec::new()));
        let out: Box<dyn std::io::Read + Send> = Box::new(child.stdout.take().unwrap());
        let err: Box<dyn std::io::Read + Send> = Box::new(child.stderr.take().unwrap());
        for stream in [out, err] {
            let lines = lines.clone();
            std::thread::spawn(move || {
                for line in std::io::BufReader::new(stream)
                    .lines()
                    .map_while(Result::ok)
                {
                    lines.lock().unwrap().push((Instant::now(), line));
                }
            });
        }
        Run {
            child,
            watch,
            lines,
        }
    }

    /// When the first line containing `text` came, waiting up to `limit`.
    fn line(&self, text: &str, limit: Duration) -> Option<Instant> {
        self.line_where(limit, |line| line.contains(text))
    }

    /// When the first line that `wanted` came, waiting up to `limit`.
    fn line_where(&self, limit: Duration, wanted: impl Fn(&str) -> bool) -> Option<Instant> {
        let mut when = None;
        wait_for(limit, || {
            let lines = self.lines.lock().unwrap();
            when = lines.iter().find(|(_, l)| wanted(l)).map(|(t, _)| *t);
            when.is_some()
        });
        when
    }

    fn find(&self, text: &str) -> Option<Instant> {
        self.line_where(Duration::ZERO, |line| line.contains(text))
    }

    fn output(&self) -> String {
        let lines = self.lines.lock().unwrap();
        lines.iter().map(|(_, l)| format!("{l}\n")).collect()
    }

    /// The viewer itself (the child of `timeout`).
    fn viewer(&self) -> u32 {
        let mut pid = None;
        wait_for(Duration::from_secs(10), || {
            pid = self.watch.running("viewer").first().copied();
            pid.is_some()
        });
        pid.unwrap_or_else(|| panic!("no viewer process: {}", self.output()))
    }

    /// The job's relay, once its relay listens, and its state folder.
    fn relay(&self, limit: Duration) -> (u32, PathBuf) {
        let mut found = None;
        wait_for(limit, || {
            found = self.watch.running("relay").into_iter().find_map(|pid| {
                let dir = state_dir_of(pid)?;
                dir.join("endpoint").exists().then_some((pid, dir))
            });
            found.is_some()
        });
        found.unwrap_or_else(|| panic!("no relay listened: {}", self.output()))
    }

    /// Waits up to `limit` for the viewer (and `timeout`) to exit.
    fn wait(&mut self, limit: Duration) -> Option<std::process::ExitStatus> {
        let deadline = Instant::now() + limit;
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                return Some(status);
            }
            if Instant::now() > deadline {
                return None;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Run {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A grid whose frames take some seconds with [`SLOW_RENDERING`], and a
/// cache of its own.
fn slow_data(scratch: &Scratch) -> PathBuf {
    let grid = sparsecast_tests::genz_gaussian_grid(scratch, 6);
    std::fs::create_dir_all(scratch.path("cache")).unwrap();
    grid
}

/// Sampled MIP with a fine step: a 256² frame of [`slow_data`] takes
/// seconds, so that there is time to act during it.
const SLOW_RENDERING: &str = r#"{"shading": {"mode": "mip", "method": "sampled", "step": 0.001, "exposure": 2.0}, "tolerance": 0}"#;

/// `viewer --open` of [`slow_data`], headless, waiting for the whole slow
/// frame, with `extra` arguments.
fn headless_open(scratch: &Scratch, extra: &[&str]) -> Run {
    let grid = slow_data(scratch);
    let rendering = scratch.path("slow.json");
    std::fs::write(&rendering, SLOW_RENDERING).unwrap();
    let mut args: Vec<String> = vec!["--open".into(), grid.display().to_string()];
    args.extend(["--headless", "--timeout", "150", "--rendering"].map(String::from));
    args.push(rendering.display().to_string());
    args.extend(extra.iter().map(|s| s.to_string()));
    args.extend(["-o".into(), scratch.path("out.png").display().to_string()]);
    let cache = scratch.path("cache");
    Run::start(170, &bin("viewer"), &args, &[("XDG_CACHE_HOME", &cache)])
}

/// Asserts that every process of the run has ended within `limit` and the
/// job's state folder is gone.
fn assert_job_gone(run: &Run, state: &Path, limit: Duration) {
    let left = run.watch.wait_all_gone(limit);
    assert!(left.is_empty(), "left running: {left:?}\n{}", run.output());
    assert!(
        wait_for(Duration::from_secs(2), || !state.exists()),
        "the job's folder {} is still there\n{}",
        state.display(),
        run.output()
    );
}

fn signal(pid: u32, name: &str) {
    let status = Command::new("kill")
        .args([&format!("-{name}"), &pid.to_string()])
        .status()
        .unwrap();
    assert!(status.success(), "kill -{name} {pid}");
}

/// SIGTERM, SIGHUP and SIGINT to the viewer alone, mid-frame: each ends
/// the job cleanly (no process left, the folder and its token gone) and
/// the viewer exits by it.
#[test]
fn sigterm_sighup_and_sigint_to_viewer_open_end_its_job_and_remove_its_folder() {
    let _alone = sparsecast_tests::one_job_at_a_time();
    for name in ["TERM", "HUP", "INT"] {
        let scratch = Scratch::new();
        let mut run = headless_open(&scratch, &[]);
        let (_, state) = run.relay(Duration::from_secs(60));
        run.line("connected to", Duration::from_secs(30));
        signal(run.viewer(), name);
        let status = run.wait(Duration::from_secs(20));
        assert!(
            status.is_some(),
            "SIG{name}: the viewer did not exit\n{}",
            run.output()
        );
        assert_job_gone(&run, &state, Duration::from_secs(20));
        assert!(
            run.find("ending the job").is_some(),
            "SIG{name}: {}",
            run.output()
        );
    }
}

/// SIGKILL to the viewer: the relay sees its standard input end and ends
/// the job, which leaves nothing: no process, no folder, no segment.
#[test]
fn a_killed_viewer_leaves_no_job_and_no_folder() {
    let _alone = sparsecast_tests::one_job_at_a_time();
    let scratch = Scratch::new();
    let run = headless_open(&scratch, &[]);
    let (_, state) = run.relay(Duration::from_secs(60));
    run.line("connected to", Duration::from_secs(30));
    let killed = Instant::now();
    signal(run.viewer(), "KILL");
    assert_job_gone(&run, &state, Duration::from_secs(10));
    println!(
        "job gone {:.2} s after the viewer was killed",
        killed.elapsed().as_secs_f64()
    );
}

/// Kills one render rank once a tenth of the frame is done, or more.
fn kill_a_render_rank_mid_frame(run: &Run) -> Instant {
    let begun = |line: &str| line.starts_with("progress ") && !line.starts_with("progress   0.");
    run.line_where(Duration::from_secs(90), begun)
        .unwrap_or_else(|| panic!("the frame did not progress: {}", run.output()));
    let ranks = run.watch.running("render-node");
    assert!(!ranks.is_empty(), "no render rank: {}", run.output());
    let killed = Instant::now();
    signal(ranks[0], "KILL");
    killed
}

/// kill -9 of a render rank during a frame: the job starts again on its
/// own, the viewer reconnects to the new relay (new address, new token)
/// and the same view completes, with no user action. Prints the seconds
/// from the kill to the complete frame (BENCHMARKS.md).
#[test]
fn a_killed_render_rank_restarts_the_job_and_the_same_frame_completes() {
    let _alone = sparsecast_tests::one_job_at_a_time();
    let scratch = Scratch::new();
    // Two restarts by default.
    let mut run = headless_open(&scratch, &[]);
    let (first_relay, first_state) = run.relay(Duration::from_secs(60));
    let killed = kill_a_render_rank_mid_frame(&run);
    let complete = run
        .line("frame complete", Duration::from_secs(120))
        .unwrap_or_else(|| panic!("no complete frame after the restart: {}", run.output()));
    let status = run.wait(Duration::from_secs(30));
    assert!(status.is_some_and(|s| s.success()), "{}", run.output());
    let output = run.output();
    assert!(output.contains("restarting it (1 of 2)"), "{output}");
    assert!(complete > killed);
    // Of it, the new job's start and the frame's own rendering.
    let relay_again = run
        .lines
        .lock()
        .unwrap()
        .iter()
        .find(|(t, l)| *t > killed && l.starts_with("connected to"))
        .map_or(f64::NAN, |(t, _)| (*t - killed).as_secs_f64());
    let frame_ms = sparsecast_tests::last_frame_ms(&output, 65536);
    println!(
        "kill -9 of a render rank mid-frame to the same view complete again: {:.2} s \
         (connected to the new relay after {relay_again:.2} s; the frame itself {frame_ms} ms)",
        (complete - killed).as_secs_f64()
    );
    // A new relay served it; the old job's folder is gone, and so is all.
    let relays: Vec<u32> = run
        .watch
        .seen
        .lock()
        .unwrap()
        .iter()
        .filter(|(_, (_, name))| name == "relay")
        .map(|(&pid, _)| pid)
        .collect();
    assert!(
        relays.len() >= 2 && relays.contains(&first_relay),
        "{relays:?}"
    );
    assert_job_gone(&run, &first_state, Duration::from_secs(20));
    assert!(scratch.path("out.png").exists());
}

/// With `--restarts 0` the killed rank ends the job for good: the viewer
/// says so with the reason from the job's log and ends, instead of
/// retrying an unreachable relay until its timeout.
#[test]
fn with_no_restarts_a_killed_render_rank_ends_the_job_and_the_viewer_says_why() {
    let _alone = sparsecast_tests::one_job_at_a_time();
    let scratch = Scratch::new();
    let mut run = headless_open(&scratch, &["--restarts", "0"]);
    let (_, state) = run.relay(Duration::from_secs(60));
    let killed = kill_a_render_rank_mid_frame(&run);
    let status = run.wait(Duration::from_secs(30));
    let output = run.output();
    assert!(status.is_some_and(|s| !s.success()), "{output}");
    assert!(killed.elapsed() < Duration::from_secs(30), "{output}");
    assert!(output.contains("the job ended: mpirun"), "{output}");
    // mpirun's own words on the killed rank.
    assert!(output.contains("signal 9"), "{output}");
    assert!(!output.contains("restarting"), "{output}");
    assert_job_gone(&run, &state, Duration::from_secs(10));
}

/// The viewer's window under Xvfb on `--open` of [`slow_data`] with
/// `flags`, while `script` runs ($VIEWER starts it, in the background).
fn window_open(scratch: &Scratch, flags: &str, script: &str) -> Run {
    let grid = slow_data(scratch);
    let runtime = scratch.path("xdg");
    std::fs::create_dir_all(&runtime).unwrap();
    std::fs::set_permissions(
        &runtime,
        std::os::unix::fs::PermissionsExt::from_mode(0o700),
    )
    .unwrap();
    let viewer = format!(
        "{} --open {} {flags}",
        bin("viewer").display(),
        grid.display()
    );
    let script = format!(
        "export VIEWER='{viewer}' WINIT_X11_SCALE_FACTOR=1; unset WAYLAND_DISPLAY; {script}"
    );
    let args = ["-a", "-s", "-screen 0 1280x800x24", "bash", "-c", &script].map(String::from);
    let cache = scratch.path("cache");
    Run::start(
        150,
        Path::new("xvfb-run"),
        &args,
        &[("XDG_CACHE_HOME", &cache), ("XDG_RUNTIME_DIR", &runtime)],
    )
}

/// `xdotool windowclose` destroys the window under the viewer: the job
/// still ends, its folder goes, and the viewer says what happened rather
/// than winit's panic.
#[test]
fn a_destroyed_window_ends_its_job_and_removes_its_folder() {
    let _alone = sparsecast_tests::one_job_at_a_time();
    let scratch = Scratch::new();
    let script = "$VIEWER & viewer=$!; \
        window=$(xdotool search --sync --name '^sparsecast( |$)' | head -1); \
        while [ ! -e \"$DONE\" ]; do sleep 0.1; done; \
        xdotool windowclose \"$window\"; wait $viewer; echo \"viewer exited: $?\"";
    let done = scratch.path("close-now");
    let script = format!("DONE={}; {script}", done.display());
    let mut run = window_open(&scratch, "", &script);
    let (_, state) = run.relay(Duration::from_secs(60));
    std::fs::write(&done, "").unwrap();
    let exited = run.line("viewer exited", Duration::from_secs(30));
    assert!(exited.is_some(), "{}", run.output());
    assert_job_gone(&run, &state, Duration::from_secs(20));
    assert!(run.wait(Duration::from_secs(20)).is_some());
    // winit's panic on the gone window is said as what happened, once.
    let output = run.output();
    assert!(
        output.contains("viewer: the window was destroyed by another program"),
        "{output}"
    );
    assert!(output.contains("viewer exited: 1"), "{output}");
    assert!(!output.contains("panicked"), "{output}");
}

/// A window whose job dies (a render rank killed, `--restarts 0`) says
/// that the job ended and why (the panel itself: `app/job_state.rs`);
/// F5 ("Start the job again") then starts a new job, whose relay the
/// window connects to, and closing the window ends that one too.
#[test]
fn a_window_whose_job_dies_says_why_and_starts_it_again_when_asked() {
    let _alone = sparsecast_tests::one_job_at_a_time();
    let scratch = Scratch::new();
    let script = "$VIEWER & viewer=$!; \
        window=$(xdotool search --sync --name '^sparsecast( |$)' | head -1); \
        while [ ! -e \"$RESTART\" ]; do sleep 0.1; done; \
        xdotool mousemove 300 400; sleep 0.3; xdotool windowfocus \"$window\"; sleep 0.3; \
        xdotool key F5; \
        while [ ! -e \"$DONE\" ]; do sleep 0.1; done; \
        kill -TERM $viewer; wait $viewer; echo \"viewer exited: $?\"";
    let (restart, done) = (scratch.path("restart-now"), scratch.path("close-now"));
    let script = format!(
        "RESTART={} DONE={}; {script}",
        restart.display(),
        done.display()
    );
    let mut run = window_open(&scratch, "--restarts 0", &script);
    let (first_relay, first_state) = run.relay(Duration::from_secs(60));
    // The window connects and the slow frame starts.
    std::thread::sleep(Duration::from_secs(2));
    let ranks = run.watch.running("render-node");
    assert!(!ranks.is_empty(), "no render rank: {}", run.output());
    signal(ranks[0], "KILL");
    let said = run.line("window: the job ended: mpirun", Duration::from_secs(30));
    assert!(said.is_some(), "{}", run.output());
    let gone = wait_for(Duration::from_secs(20), || !first_state.exists());
    assert!(gone, "{} is left: {}", first_state.display(), run.output());
    std::fs::write(&restart, "").unwrap();
    let asked = run.line(
        "window: asked to start the job again",
        Duration::from_secs(30),
    );
    assert!(asked.is_some(), "{}", run.output());
    let relays = || -> Vec<u32> {
        let seen = run.watch.seen.lock().unwrap();
        let relays = seen.iter().filter(|(_, (_, name))| name == "relay");
        relays.map(|(&pid, _)| pid).collect()
    };
    let started_again = wait_for(Duration::from_secs(60), || {
        relays()
            .iter()
            .any(|&pid| pid != first_relay && state_dir_of(pid).is_some())
    });
    assert!(started_again, "no new relay: {}", run.output());
    let second = *relays().iter().find(|&&pid| pid != first_relay).unwrap();
    let second_state = state_dir_of(second).expect("the new job's folder");
    // The window follows it: the new relay logs the viewer's connection.
    let connected = wait_for(Duration::from_secs(60), || {
        std::fs::read_to_string(second_state.join("job.log"))
            .is_ok_and(|log| log.contains("viewer connected"))
    });
    std::fs::write(&done, "").unwrap();
    assert!(connected, "the window did not connect: {}", run.output());
    let asked = asked.unwrap();
    println!(
        "F5 to the window connected to the new job: {:.2} s\n{}",
        asked.elapsed().as_secs_f64(),
        run.output()
    );
    assert!(
        run.line("viewer exited", Duration::from_secs(30)).is_some(),
        "{}",
        run.output()
    );
    assert_job_gone(&run, &second_state, Duration::from_secs(20));
    assert!(run.wait(Duration::from_secs(20)).is_some());
}

/// `scripts/demo.sh --scene` of [`slow_data`]'s slow frame in a window
/// under Xvfb, with the binaries the tests run.
fn demo(scratch: &Scratch) -> Run {
    let grid = slow_data(scratch);
    let scene = scratch.path("slow.toml");
    std::fs::write(
        &scene,
        format!(
            "dataset = {:?}\ntolerance = 0.0\n[shading]\nmode = \"mip\"\nmethod = \"sampled\"\nstep = 0.001\nexposure = 2.0\n",
            grid.display().to_string()
        ),
    )
    .unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/demo.sh");
    // The display outlives the script, as a user's does (xvfb-run ends
    // Xvfb when its command ends, and a viewer without a display exits).
    let command = format!(
        "bash {} --ranks 2 --scene {}; sleep 60",
        script.display(),
        scene.display()
    );
    let args = ["-a", "-s", "-screen 0 1280x800x24", "bash", "-c", &command].map(String::from);
    let bin_dir = sparsecast_tests::bin_dir();
    let work = scratch.path("");
    Run::start(
        170,
        Path::new("xvfb-run"),
        &args,
        &[
            ("SPARSECAST_SKIP_BUILD", Path::new("1")),
            ("SPARSECAST_BIN_DIR", &bin_dir),
            ("TMPDIR", &work),
            ("WINIT_X11_SCALE_FACTOR", Path::new("1")),
        ],
    )
}

/// Whether process `pid`'s command line has an argument ending in `tail`.
fn runs(pid: u32, tail: &str) -> bool {
    std::fs::read(format!("/proc/{pid}/cmdline")).is_ok_and(|line| {
        line.split(|&b| b == 0)
            .any(|arg| arg.ends_with(tail.as_bytes()))
    })
}

/// demo.sh owns its job and its viewer window: SIGTERM, SIGHUP and SIGINT
/// to the script mid-frame end both and remove the job's folder; SIGKILL
/// to the script (no trap runs) still ends both within seconds: the relay
/// and the viewer each read a pipe only the script held (a viewer on
/// `--connect` alone retried its relay forever).
#[test]
fn demo_sh_ends_its_job_and_viewer_on_a_signal_even_when_killed() {
    let _alone = sparsecast_tests::one_job_at_a_time();
    for name in ["TERM", "HUP", "INT", "KILL"] {
        let scratch = Scratch::new();
        let run = demo(&scratch);
        let (_, state) = run.relay(Duration::from_secs(90));
        // The window's viewer, connected (it prints nothing when it is).
        run.viewer();
        std::thread::sleep(Duration::from_secs(2));
        let script = run
            .watch
            .running("bash")
            .into_iter()
            .find(|&pid| runs(pid, "scripts/demo.sh"))
            .unwrap_or_else(|| panic!("no demo.sh: {}", run.output()));
        signal(script, name);
        let job = ["viewer", "mpirun", "relay", "render-node"];
        let gone = wait_for(Duration::from_secs(20), || {
            job.iter().all(|name| run.watch.running(name).is_empty())
        });
        assert!(
            gone,
            "SIG{name}: left running: {:?}\n{}",
            run.watch.alive(),
            run.output()
        );
        // After SIGKILL no trap ran: mktemp's folder stays (under TMPDIR).
        if name != "KILL" {
            assert!(
                !state.exists(),
                "SIG{name}: {} is still there",
                state.display()
            );
        }
    }
}
