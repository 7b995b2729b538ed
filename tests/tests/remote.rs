//! deploy/ssh/sparsecast-remote against a real OpenSSH server on loopback:
//! the launcher starts the MPI job through ssh, the tunnel carries the
//! stream, a tunnel dropped mid-frame is re-opened, and nothing of the job
//! is left behind, also when it fails.

mod common;

use common::{slow_scene, view, view_file};
use sparsecast_tests::slurm::SlurmCluster;
use sparsecast_tests::ssh::{SshServer, VirtualHosts};
use sparsecast_tests::{bin, digest, headless, read_png, Job, JobSpec, Scratch};
use std::io::{BufRead, BufReader};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{self, Receiver};
use std::time::{Duration, Instant};

fn launcher_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/ssh/sparsecast-remote")
}

/// A front-end install of sparsecast: links to the real binaries, in a
/// directory of its own, so that the processes of this test's job can be
/// told apart from every other test's.
fn install(scratch: &Scratch, name: &str) -> PathBuf {
    let dir = scratch.path(name);
    std::fs::create_dir_all(&dir).unwrap();
    for program in ["relay", "render-node"] {
        std::os::unix::fs::symlink(bin(program), dir.join(program)).unwrap();
    }
    dir
}

/// A program that never reports and never ends; the shell stays, so that
/// its command line names the install.
const SILENT: &str = "while :; do sleep 1; done";

/// An install whose programs are shell scripts.
fn fake_install(scratch: &Scratch, name: &str, relay: &str, render_node: &str) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let dir = scratch.path(name);
    std::fs::create_dir_all(&dir).unwrap();
    for (program, body) in [("relay", relay), ("render-node", render_node)] {
        let path = dir.join(program);
        std::fs::write(&path, format!("#!/bin/sh\n{body}\n")).unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    dir
}

/// Processes whose command line mentions `dir`.
fn processes_of(dir: &Path) -> String {
    let out = Command::new("pgrep")
        .args(["-a", "-f"])
        .arg(dir)
        .output()
        .unwrap();
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// No process mentions any of `paths`: the job's install on the "front
/// end", the ssh config on the "workstation" (every ssh the launcher starts
/// names it).
fn assert_nothing_left(paths: &[&Path]) {
    let start = Instant::now();
    loop {
        let left: String = paths.iter().map(|path| processes_of(path)).collect();
        if left.is_empty() {
            return;
        }
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "processes of the job are still running:\n{left}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Nothing left running, and the job's directory removed.
fn assert_cleaned_up(launcher: &Launcher, paths: &[&Path]) {
    assert_nothing_left(paths);
    let job_dir = launcher
        .job_dir()
        .expect("the launcher names the job directory");
    assert!(!job_dir.exists(), "{} was left behind", job_dir.display());
}

/// The launcher, running, with its output lines (stdout and stderr) as
/// they come.
struct Launcher {
    child: Option<Child>,
    lines: Receiver<String>,
    seen: Vec<String>,
}

impl Launcher {
    fn start(server: &SshServer, host: &str, args: &[&str], viewer: &[&str]) -> Launcher {
        Launcher::start_at(Path::new("."), server, host, args, viewer)
    }

    /// As [`Launcher::start`], in the working directory `cwd`.
    fn start_at(
        cwd: &Path,
        server: &SshServer,
        host: &str,
        args: &[&str],
        viewer: &[&str],
    ) -> Launcher {
        // Loopback only for OpenMPI, as in every test job.
        let mut loopback = mpirun_args(&["--mca", "btl_tcp_if_include", "lo"]);
        loopback.extend(mpirun_args(&["--mca", "oob_tcp_if_include", "lo"]));
        let args: Vec<&str> = loopback
            .iter()
            .map(String::as_str)
            .chain(args.iter().copied())
            .collect();
        Launcher::start_in(cwd, &server.client_config, host, &args, viewer)
    }

    fn start_with(ssh_config: &Path, host: &str, args: &[&str], viewer: &[&str]) -> Launcher {
        Launcher::start_in(Path::new("."), ssh_config, host, args, viewer)
    }

    /// As [`Launcher::start_with`], in the working directory `cwd`.
    fn start_in(
        cwd: &Path,
        ssh_config: &Path,
        host: &str,
        args: &[&str],
        viewer: &[&str],
    ) -> Launcher {
        let mut child = Command::new("timeout")
            .args(["-k", "5", "240"])
            .arg(launcher_path())
            .arg("-F")
            .arg(ssh_config)
            .args(["--connect-timeout", "5"])
            .arg("--viewer")
            .arg(bin("viewer"))
            .args(args)
            .arg(host)
            .arg("--")
            .args(viewer)
            .current_dir(cwd)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .process_group(0)
            .spawn()
            .expect("starting the launcher");
        let (send, lines) = mpsc::channel();
        for stream in [
            Box::new(child.stdout.take().unwrap()) as Box<dyn std::io::Read + Send>,
            Box::new(child.stderr.take().unwrap()),
        ] {
            let send = send.clone();
            std::thread::spawn(move || {
                for line in BufReader::new(stream).lines().map_while(Result::ok) {
                    if send.send(line).is_err() {
                        break;
                    }
                }
            });
        }
        Launcher {
            child: Some(child),
            lines,
            seen: Vec::new(),
        }
    }

    /// The next line, or None once the launcher's output has ended.
    fn next_line(&mut self) -> Option<String> {
        let line = self.lines.recv_timeout(Duration::from_secs(120)).ok()?;
        self.seen.push(line.clone());
        Some(line)
    }

    /// Waits for the exit, within `limit`; returns whether it succeeded.
    fn wait(&mut self, limit: Duration) -> bool {
        while self.next_line().is_some() {}
        let start = Instant::now();
        let child = self.child.as_mut().unwrap();
        loop {
            if let Some(status) = child.try_wait().unwrap() {
                self.child = None;
                return status.success();
            }
            assert!(start.elapsed() < limit, "the launcher did not exit in time");
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn output(&self) -> String {
        self.seen.join("\n")
    }

    /// The job directory the launcher reported, on the "front end".
    fn job_dir(&self) -> Option<PathBuf> {
        self.seen
            .iter()
            .find_map(|line| line.split("job directory ").nth(1))
            .map(|rest| PathBuf::from(rest.split_whitespace().next().unwrap()))
    }
}

impl Drop for Launcher {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            sparsecast_tests::kill_group(&mut child);
        }
    }
}

/// `kill -9` of one process of the render-node program `rank` (an
/// install's): the rank itself, whose command line starts with its program
/// (mpirun's and timeout's name it further on). Whether one was killed.
fn kill_a_render_rank(rank: &Path) -> bool {
    let ranks = Command::new("pgrep")
        .arg("-f")
        .arg(format!("^{}", rank.display()))
        .output()
        .unwrap();
    let ranks = String::from_utf8_lossy(&ranks.stdout).into_owned();
    ranks.split_whitespace().next().is_some_and(|pid| {
        let killed = Command::new("kill").args(["-KILL", pid]).status();
        killed.unwrap().success()
    })
}

/// `--mpirun-arg A` for each of `args`.
fn mpirun_args(args: &[&str]) -> Vec<String> {
    args.iter()
        .flat_map(|arg| ["--mpirun-arg".to_string(), arg.to_string()])
        .collect()
}

fn percent_of(line: &str) -> Option<f64> {
    line.strip_prefix("progress")?
        .trim()
        .split('%')
        .next()?
        .trim()
        .parse()
        .ok()
}

#[test]
fn through_ssh_the_frame_arrives_complete_even_when_the_tunnel_drops_mid_frame() {
    let server = SshServer::start().unwrap();
    let scratch = Scratch::new();
    // A frame of seconds that starts only when the viewer asks for its
    // view, so that the tunnel surely drops in the middle of it.
    let scene = slow_scene(&scratch, 10, 256);
    let view = view_file(&scratch, "view.json", &view([2.2, 1.4, 2.5], 256));
    let install = install(&scratch, "frontend-install");

    // The same without ssh: what the tunnel must deliver.
    let direct = {
        let job = Job::start(&JobSpec {
            render_ranks: 2,
            relay_args: &["--scene", &scene],
            ..JobSpec::default()
        })
        .unwrap();
        let out = scratch.path("direct.png");
        let result = headless(&job, &["--view", &view], &out).unwrap();
        assert!(result.status.success(), "{result:?}");
        read_png(&out).unwrap()
    };

    let out = scratch.path("remote.png");
    let mut launcher = Launcher::start(
        &server,
        "frontend",
        &[
            "--ranks",
            "2",
            "--bin-dir",
            install.to_str().unwrap(),
            "--scene",
            &scene,
        ],
        &["--headless", "--view", &view, "-o", out.to_str().unwrap()],
    );
    let mut master = None;
    let mut dropped_at = None;
    while let Some(line) = launcher.next_line() {
        if let Some(pid) = line.split("ssh master up (pid ").nth(1) {
            master = Some(pid.trim_end_matches(')').to_string());
        }
        if let (Some(percent), None) = (percent_of(&line), dropped_at) {
            assert!(
                percent < 90.0,
                "the frame was almost done before the tunnel could be dropped: make the scene slower\n{}",
                launcher.output()
            );
            // Drop the tunnel as a network failure would: the ssh master
            // dies without a word.
            let pid = master
                .as_deref()
                .expect("the launcher names its ssh master");
            assert!(Command::new("kill")
                .args(["-KILL", pid])
                .status()
                .unwrap()
                .success());
            dropped_at = Some(percent);
        }
        if line.starts_with("frame complete") {
            break;
        }
    }
    let succeeded = launcher.wait(Duration::from_secs(60));
    let output = launcher.output();
    assert!(succeeded, "the launcher failed:\n{output}");
    assert!(dropped_at.is_some(), "no progress was seen:\n{output}");
    assert!(output.contains("connection lost"), "{output}");
    assert!(output.contains("tunnel re-opened"), "{output}");
    let received = read_png(&out).unwrap();
    assert_eq!(received, direct, "the tunnel changed the frame");
    insta::assert_snapshot!("remote_level10_frame", digest(&received));

    assert_cleaned_up(&launcher, &[&install, &server.client_config]);
}

/// kill -9 of a render rank on the front end during a frame: the launcher
/// starts the job again (`--restarts 1`), the viewer re-reads the new
/// token, reconnects through the same tunnel and the same view completes,
/// the same image, with no user action. Prints the seconds from the kill
/// to the complete frame (BENCHMARKS.md).
#[test]
fn through_ssh_a_killed_render_rank_restarts_the_job_and_the_same_frame_completes() {
    let server = SshServer::start().unwrap();
    let scratch = Scratch::new();
    let scene = slow_scene(&scratch, 10, 256);
    let view = view_file(&scratch, "view.json", &view([2.2, 1.4, 2.5], 256));
    let install = install(&scratch, "frontend-install");
    let out = scratch.path("remote.png");
    let bin_dir = install.to_str().unwrap();
    let mut launcher = Launcher::start(
        &server,
        "frontend",
        &[
            "--ranks",
            "2",
            "--bin-dir",
            bin_dir,
            "--scene",
            &scene,
            "--restarts",
            "1",
        ],
        &["--headless", "--view", &view, "-o", out.to_str().unwrap()],
    );
    let rank = install.join("render-node");
    let (mut killed, mut complete) = (None, None);
    while let Some(line) = launcher.next_line() {
        let begun = percent_of(&line).filter(|&percent| percent > 0.0);
        if let (Some(percent), None) = (begun, killed) {
            assert!(
                percent < 90.0,
                "the frame was almost done: make the scene slower\n{}",
                launcher.output()
            );
            assert!(kill_a_render_rank(&rank), "no render rank to kill");
            killed = Some(Instant::now());
        }
        if line.starts_with("frame complete") {
            complete = Some(Instant::now());
            break;
        }
    }
    let succeeded = launcher.wait(Duration::from_secs(60));
    let output = launcher.output();
    assert!(succeeded, "the launcher failed:\n{output}");
    let (killed, complete) = (
        killed.expect("no progress seen"),
        complete.expect("no complete frame"),
    );
    assert!(output.contains("starting it again (1 of 1)"), "{output}");
    assert!(output.contains("connection lost"), "{output}");
    let frame_ms = sparsecast_tests::last_frame_ms(&output, 65536);
    println!(
        "through sparsecast-remote, kill -9 of a render rank mid-frame to the same view complete again: \
         {:.2} s (the frame itself {frame_ms} ms)\n{output}",
        (complete - killed).as_secs_f64()
    );
    insta::assert_snapshot!("remote_level10_frame", digest(&read_png(&out).unwrap()));
    assert_cleaned_up(&launcher, &[&install, &server.client_config]);
}

/// An X server of this test's own (Xvfb on a free display), ended when
/// dropped.
struct Display {
    server: Child,
    number: String,
}

impl Display {
    fn start() -> Display {
        let mut server = Command::new("Xvfb")
            .args([
                "-displayfd",
                "1",
                "-screen",
                "0",
                "1280x800x24",
                "-nolisten",
                "tcp",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("starting Xvfb (apt-get install xvfb)");
        let mut number = String::new();
        BufReader::new(server.stdout.take().unwrap())
            .read_line(&mut number)
            .unwrap();
        let number = format!(":{}", number.trim());
        Display { server, number }
    }

    /// `xdotool ARGS` on this display.
    fn xdotool(&self, args: &str) {
        let script = format!("DISPLAY={} xdotool {args}", self.number);
        let status = Command::new("timeout")
            .args(["-k", "2", "20", "sh", "-c", &script])
            .status()
            .unwrap();
        assert!(status.success(), "xdotool {args}");
    }
}

impl Drop for Display {
    fn drop(&mut self) {
        let _ = self.server.kill();
        let _ = self.server.wait();
    }
}

/// The window through the launcher (`--restarts 0`): a killed render rank
/// ends the job for good, the window says so (through `--job-state`) and
/// F5 asks the launcher, through the state file's `.restart`, to start it
/// again; the window connects to the new relay.
#[test]
fn through_ssh_the_window_starts_a_job_that_ended_again_when_asked() {
    use std::os::unix::fs::PermissionsExt;
    let server = SshServer::start().unwrap();
    let scratch = Scratch::new();
    let display = Display::start();
    // The viewer on this display, with the programs the launcher wants
    // beside it.
    let here = scratch.path("workstation");
    std::fs::create_dir_all(&here).unwrap();
    for program in ["render-node", "sgrid"] {
        std::os::unix::fs::symlink(bin(program), here.join(program)).unwrap();
    }
    let viewer = here.join("viewer");
    let wrapper = format!(
        "#!/bin/sh\nDISPLAY={} WINIT_X11_SCALE_FACTOR=1 WAYLAND_DISPLAY= exec {} \"$@\"\n",
        display.number,
        bin("viewer").display()
    );
    std::fs::write(&viewer, wrapper).unwrap();
    std::fs::set_permissions(&viewer, std::fs::Permissions::from_mode(0o755)).unwrap();
    let scene = slow_scene(&scratch, 10, 256);
    let install = install(&scratch, "frontend-install");
    let bin_dir = install.to_str().unwrap();
    let args = [
        "--ranks",
        "2",
        "--bin-dir",
        bin_dir,
        "--scene",
        &scene,
        "--restarts",
        "0",
        "--viewer",
        viewer.to_str().unwrap(),
    ];
    let mut launcher = Launcher::start(&server, "frontend", &args, &[]);
    let rank = install.join("render-node");
    let seen = |launcher: &mut Launcher, text: &str| {
        while let Some(line) = launcher.next_line() {
            if line.contains(text) {
                return;
            }
        }
        panic!("never said {text:?}:\n{}", launcher.output());
    };
    seen(&mut launcher, "sparsecast-remote: tunnel");
    // The window connects and the slow frame starts.
    std::thread::sleep(Duration::from_secs(3));
    let killed = kill_a_render_rank(&rank);
    assert!(killed, "no render rank to kill:\n{}", launcher.output());
    seen(&mut launcher, "window: the job ended: mpirun");
    display.xdotool("search --sync --name '^sparsecast( |$)' windowfocus --sync");
    display.xdotool("key F5");
    seen(&mut launcher, "starting the job again, as the viewer asked");
    seen(&mut launcher, "relay ready at");
    // The window follows it to the new relay: the job's log says so.
    let job_dir = launcher
        .job_dir()
        .expect("the launcher names the job directory");
    let connected = (0..300).any(|_| {
        std::thread::sleep(Duration::from_millis(100));
        std::fs::read_to_string(job_dir.join("job.log"))
            .is_ok_and(|log| log.contains("viewer connected"))
    });
    assert!(
        connected,
        "the window did not connect to the new relay:\n{}",
        launcher.output()
    );
    // SIGTERM to the launcher (through `timeout`) ends the window, the
    // new job and the tunnel.
    let pid = launcher.child.as_ref().unwrap().id().to_string();
    assert!(Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .unwrap()
        .success());
    let _ = launcher.wait(Duration::from_secs(60));
    assert_cleaned_up(&launcher, &[&install, &server.client_config]);
}

#[test]
fn ending_the_launcher_stops_the_job_and_closes_the_tunnel() {
    let server = SshServer::start().unwrap();
    let scratch = Scratch::new();
    let install = install(&scratch, "frontend-install");
    let scene = slow_scene(&scratch, 10, 256);
    let out = scratch.path("never.png");
    let mut launcher = Launcher::start(
        &server,
        "frontend",
        &[
            "--ranks",
            "1",
            "--bin-dir",
            install.to_str().unwrap(),
            "--scene",
            &scene,
        ],
        &["--headless", "-o", out.to_str().unwrap()],
    );
    while let Some(line) = launcher.next_line() {
        if line.starts_with("progress") {
            break;
        }
    }
    assert!(!processes_of(&install).is_empty(), "{}", launcher.output());
    let pid = launcher.child.as_ref().unwrap().id();
    // SIGTERM to the launcher script itself (inside `timeout`), as a user's
    // Ctrl-C or logout would.
    let script = Command::new("pgrep")
        .args(["-g", &pid.to_string(), "-f", "sparsecast-remote"])
        .output()
        .unwrap();
    let script = String::from_utf8_lossy(&script.stdout);
    let script = script
        .lines()
        .next()
        .expect("the launcher script runs")
        .to_string();
    assert!(Command::new("kill")
        .args(["-TERM", &script])
        .status()
        .unwrap()
        .success());
    let succeeded = launcher.wait(Duration::from_secs(30));
    let output = launcher.output();
    assert!(!succeeded, "{output}");
    assert!(output.contains("stopping the job"), "{output}");
    assert_cleaned_up(&launcher, &[&install, &server.client_config]);
    assert!(!out.exists());
}

/// Runs the launcher to its end; returns (success, output, seconds).
fn run_to_end(server: &SshServer, host: &str, args: &[&str]) -> (bool, String, f64, Launcher) {
    let start = Instant::now();
    let mut launcher = Launcher::start(server, host, args, &["--headless", "-o", "/dev/null.png"]);
    let succeeded = launcher.wait(Duration::from_secs(90));
    (
        succeeded,
        launcher.output(),
        start.elapsed().as_secs_f64(),
        launcher,
    )
}

#[test]
fn an_unreachable_front_end_is_reported_within_seconds() {
    let server = SshServer::start().unwrap();
    let (succeeded, output, seconds, _) = run_to_end(&server, "unreachable", &[]);
    assert!(!succeeded);
    assert!(
        output.contains("cannot reach unreachable over ssh"),
        "{output}"
    );
    assert!(seconds < 30.0, "took {seconds} s");
}

#[test]
fn a_job_that_fails_to_start_is_reported_with_its_log_and_cleaned_up() {
    let server = SshServer::start().unwrap();
    let scratch = Scratch::new();
    // A render rank that dies at once, as with a missing library.
    let install = fake_install(
        &scratch,
        "broken-install",
        &format!("exec {} \"$@\"", bin("relay").display()),
        "echo 'render-node: error while loading shared libraries' >&2; exit 3",
    );
    let (succeeded, output, seconds, launcher) = run_to_end(
        &server,
        "frontend",
        &["--ranks", "2", "--bin-dir", install.to_str().unwrap()],
    );
    assert!(!succeeded);
    assert!(
        output.contains("ended before the relay reported"),
        "{output}"
    );
    assert!(
        output.contains("error while loading shared libraries"),
        "{output}"
    );
    assert!(seconds < 60.0, "took {seconds} s");
    assert_cleaned_up(&launcher, &[&install, &server.client_config]);

    let missing = scratch.path("no-such-install");
    let (succeeded, output, _, _) = run_to_end(
        &server,
        "frontend",
        &["--bin-dir", missing.to_str().unwrap()],
    );
    assert!(!succeeded);
    assert!(output.contains("no relay binary"), "{output}");
}

#[test]
fn a_relay_that_never_reports_times_out_and_leaves_nothing_running() {
    let server = SshServer::start().unwrap();
    let scratch = Scratch::new();
    let install = fake_install(&scratch, "silent-install", SILENT, SILENT);
    let (succeeded, output, seconds, launcher) = run_to_end(
        &server,
        "frontend",
        &[
            "--start-timeout",
            "4",
            "--bin-dir",
            install.to_str().unwrap(),
        ],
    );
    assert!(!succeeded);
    assert!(
        output.contains("did not report its endpoint within 4 s"),
        "{output}"
    );
    assert!(seconds < 40.0, "took {seconds} s");
    assert_cleaned_up(&launcher, &[&install, &server.client_config]);
}

/// The snapshot of the default scene's final frame (pipeline.rs keeps it).
fn default_scene_snapshot() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/snapshots/pipeline__default_scene_final_frame.snap");
    let text = std::fs::read_to_string(path).unwrap();
    text.splitn(3, "---\n").nth(2).unwrap().to_string()
}

/// Three hosts on this machine, each a network namespace with its own sshd
/// and hostname: the front end runs the relay, OpenMPI's ssh launcher puts
/// one render rank on each of the other two, and this "workstation" reaches
/// the relay only through the tunnel.
#[test]
#[ignore = "needs root (sshd, network namespaces, Slurm): scripts/test.sh runs them as root"]
fn render_ranks_on_two_other_hosts_stream_through_the_front_end() {
    let hosts = VirtualHosts::start(&["fe", "h1", "h2"]).unwrap();
    let scratch = Scratch::new();
    let install = install(&scratch, "cluster-install");
    let hostfile = scratch.path("hostfile");
    let compute_nodes = format!(
        "# the compute nodes\n{} slots=1\n{} slots=1\n",
        hosts.addresses[1], hosts.addresses[2]
    );
    std::fs::write(&hostfile, compute_nodes).unwrap();
    let agent = format!("ssh -F {}", hosts.client_config.display());
    let mut args = mpirun_args(&["--mca", "plm_rsh_agent", &agent]);
    for interfaces in ["btl_tcp_if_include", "oob_tcp_if_include"] {
        args.extend(mpirun_args(&["--mca", interfaces, &hosts.network]));
    }
    let install_dir = install.to_str().unwrap();
    for arg in ["--ranks", "2", "--bin-dir", install_dir, "--hostfile"] {
        args.push(arg.to_string());
    }
    args.push(hostfile.to_str().unwrap().to_string());
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = scratch.path("frame.png");
    let mut launcher = Launcher::start_with(
        &hosts.client_config,
        &hosts.addresses[0],
        &args,
        &["--headless", "-o", out.to_str().unwrap()],
    );
    // Which host runs which of this job's programs, while the job runs.
    let programs_on = |host: &str| -> Vec<String> {
        hosts
            .pids(host)
            .iter()
            .filter_map(|pid| std::fs::read(format!("/proc/{pid}/cmdline")).ok())
            .map(|cmdline| String::from_utf8_lossy(&cmdline).replace('\0', " "))
            .filter(|cmdline| cmdline.starts_with(install_dir))
            .collect()
    };
    let mut placement = None;
    while let Some(line) = launcher.next_line() {
        if line.contains("relay ready at") {
            placement = Some([programs_on("fe"), programs_on("h1"), programs_on("h2")]);
        }
    }
    let succeeded = launcher.wait(Duration::from_secs(60));
    let output = launcher.output();
    assert!(succeeded, "the launcher failed:\n{output}");
    let [front_end, h1, h2] = placement.expect("the relay reported");
    let count = |processes: &[String], program: &str| {
        let suffix = format!("/{program} ");
        processes.iter().filter(|cmd| cmd.contains(&suffix)).count()
    };
    assert_eq!(
        (count(&front_end, "relay"), count(&front_end, "render-node")),
        (1, 0),
        "front end runs {front_end:?}"
    );
    assert_eq!(
        (count(&h1, "render-node"), count(&h2, "render-node")),
        (1, 1),
        "h1 runs {h1:?}, h2 runs {h2:?}\n{output}"
    );
    assert!(output.contains("connected to unix:"), "{output}");
    assert_eq!(digest(&read_png(&out).unwrap()), default_scene_snapshot());
    assert_nothing_left(&[&install, &hosts.client_config]);
}

/// `--slurm`: the job goes through a real (one-node) Slurm, sbatch from the
/// template in deploy/ssh; the relay listens on the node's address (here
/// loopback) and the tunnel forwards to it over TCP.
#[test]
#[ignore = "needs root (sshd, network namespaces, Slurm): scripts/test.sh runs them as root"]
fn through_slurm_the_frame_arrives_and_the_job_is_cancelled_at_the_end() {
    let slurm = SlurmCluster::start().unwrap();
    let server =
        SshServer::start_with(&format!("SetEnv SLURM_CONF={}\n", slurm.config.display())).unwrap();
    let scratch = Scratch::new();
    let install = install(&scratch, "slurm-install");
    let out = scratch.path("frame.png");
    let mut launcher = Launcher::start(
        &server,
        "frontend",
        &[
            "--slurm",
            "--relay-address",
            "127.0.0.1",
            "--ranks",
            "2",
            "--bin-dir",
            install.to_str().unwrap(),
        ],
        &["--headless", "-o", out.to_str().unwrap()],
    );
    let succeeded = launcher.wait(Duration::from_secs(120));
    let output = launcher.output();
    assert!(succeeded, "the launcher failed:\n{output}");
    assert!(output.contains("submitted the Slurm job"), "{output}");
    assert!(output.contains("-> 127.0.0.1:"), "{output}");
    assert_eq!(digest(&read_png(&out).unwrap()), default_scene_snapshot());
    assert_eq!(slurm.queue(), "", "the job is still queued");
    assert_cleaned_up(&launcher, &[&install, &server.client_config]);
}

/// `-J` and `-i` reach ssh: the connection hops through a jump host (the
/// same sshd, reached first) with an identity given on the command line.
#[test]
fn a_jump_host_and_an_identity_file_are_honoured() {
    let server = SshServer::start().unwrap();
    let scratch = Scratch::new();
    let install = install(&scratch, "jump-install");
    let out = scratch.path("frame.png");
    let identity = server.user_key();
    let mut launcher = Launcher::start(
        &server,
        "frontend",
        &[
            "-J",
            "frontend",
            "-i",
            identity.to_str().unwrap(),
            "--ranks",
            "1",
            "--bin-dir",
            install.to_str().unwrap(),
        ],
        &["--headless", "-o", out.to_str().unwrap()],
    );
    let succeeded = launcher.wait(Duration::from_secs(60));
    let output = launcher.output();
    assert!(succeeded, "the launcher failed:\n{output}");
    assert_eq!(digest(&read_png(&out).unwrap()), default_scene_snapshot());
    // Logins: the readiness probe, then the master connection's two, to
    // the jump host and through it to the destination (the job's commands
    // all share the master). Without the jump there would be two.
    let logins = server.log().matches("Accepted publickey").count();
    assert_eq!(logins, 3, "{}", server.log());
    assert_nothing_left(&[&install, &server.client_config]);
}

// However the launcher ends, its cleanup must run to the end: the job on the
// front end stopped and its directory removed, the ssh master closed, the
// launcher's private directory (control socket, tunnel socket, token)
// removed. Each test below ends it in one of the ways a user's session
// does, and a way that the launcher of before left things behind.

/// One cleanup case: its own sshd, whose sessions keep their job
/// directories in a directory of the test (`XDG_RUNTIME_DIR`, set by
/// sshd), and a launcher whose private directory goes to another
/// (`TMPDIR`), so that both can be checked for what is left. Drop ends
/// whatever a failed case left running.
struct CleanupCase {
    server: SshServer,
    install: PathBuf,
    scene: String,
    out: PathBuf,
    /// The launcher's TMPDIR.
    workstation_tmp: PathBuf,
    /// The front end's XDG_RUNTIME_DIR.
    front_end_runtime: PathBuf,
    _scratch: Scratch,
}

/// The launcher's hard limit, and how long its `timeout` grants it after a
/// signal: more than its cleanup ever needs.
const CASE_LIMIT: &str = "240";
const CASE_KILL_AFTER: &str = "60";

impl CleanupCase {
    fn new() -> CleanupCase {
        use std::os::unix::fs::PermissionsExt;
        let scratch = Scratch::new();
        let workstation_tmp = scratch.path("workstation-tmp");
        let front_end_runtime = scratch.path("front-end-runtime");
        for dir in [&workstation_tmp, &front_end_runtime] {
            std::fs::create_dir_all(dir).unwrap();
            std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700)).unwrap();
        }
        let server = SshServer::start_with(&format!(
            "SetEnv XDG_RUNTIME_DIR={}\n",
            front_end_runtime.display()
        ))
        .unwrap();
        CleanupCase {
            server,
            install: install(&scratch, "frontend-install"),
            // Seconds of rendering: the job is still running when the
            // launcher is ended.
            scene: slow_scene(&scratch, 10, 256),
            out: scratch.path("frame.png"),
            workstation_tmp,
            front_end_runtime,
            _scratch: scratch,
        }
    }

    /// `timeout ... sparsecast-remote ARGS`: one render rank, loopback only,
    /// the headless viewer.
    fn command_line(&self, timeout_options: &[&str]) -> Vec<String> {
        let mut line: Vec<String> = ["timeout"]
            .iter()
            .chain(timeout_options)
            .chain(&["-k", CASE_KILL_AFTER, CASE_LIMIT])
            .map(|word| word.to_string())
            .collect();
        line.push(launcher_path().display().to_string());
        let config = self.server.client_config.display().to_string();
        let viewer = bin("viewer").display().to_string();
        let install = self.install.display().to_string();
        let out = self.out.display().to_string();
        let args = [
            "-F",
            &config,
            "--connect-timeout",
            "5",
            "--viewer",
            &viewer,
            "--ranks",
            "1",
            "--bin-dir",
            &install,
            "--scene",
            &self.scene,
        ];
        line.extend(mpirun_args(&["--mca", "btl_tcp_if_include", "lo"]));
        line.extend(mpirun_args(&["--mca", "oob_tcp_if_include", "lo"]));
        line.extend(args.iter().map(|arg| arg.to_string()));
        for arg in ["frontend", "--", "--headless", "-o", &out] {
            line.push(arg.to_string());
        }
        line
    }

    /// The same as one line for `sh -c`.
    fn shell_line(&self, timeout_options: &[&str]) -> String {
        let words: Vec<String> = self
            .command_line(timeout_options)
            .iter()
            .map(|word| format!("'{}'", word.replace('\'', r"'\''")))
            .collect();
        words.join(" ")
    }

    /// The launcher as a child of the test, in a process group of its own.
    fn spawn(&self, stdout: Stdio) -> Child {
        let line = self.command_line(&[]);
        Command::new(&line[0])
            .args(&line[1..])
            .env("TMPDIR", &self.workstation_tmp)
            .stdin(Stdio::null())
            .stdout(stdout)
            .stderr(Stdio::piped())
            .process_group(0)
            .spawn()
            .expect("starting the launcher")
    }

    /// Entries of `dir` whose names start with `prefix`.
    fn entries(dir: &Path, prefix: &str) -> Vec<PathBuf> {
        let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
            .unwrap()
            .map(|entry| entry.unwrap().path())
            .filter(|path| {
                path.file_name()
                    .and_then(|name| name.to_str())
                    .is_some_and(|name| name.starts_with(prefix))
            })
            .collect();
        found.sort();
        found
    }

    /// The launcher's private directories.
    fn private_dirs(&self) -> Vec<PathBuf> {
        CleanupCase::entries(&self.workstation_tmp, "sparsecast-remote.")
    }

    /// The job directories on the front end.
    fn job_dirs(&self) -> Vec<PathBuf> {
        CleanupCase::entries(&self.front_end_runtime, "sparsecast-job.")
    }

    /// While the launcher runs, before it is ended: there is something to
    /// clean up (a running job, its directory, the master and its socket),
    /// so the checks afterwards mean something. Returns the launcher's
    /// private directory.
    fn assert_running(&self, output: &str) -> PathBuf {
        assert!(
            !processes_of(&self.install).is_empty(),
            "no job runs:\n{output}"
        );
        assert_eq!(self.job_dirs().len(), 1, "{output}");
        let private = self.private_dirs();
        assert_eq!(private.len(), 1, "{output}");
        assert!(
            private[0].join("ssh.control").exists(),
            "no control socket in {}:\n{output}",
            private[0].display()
        );
        assert!(
            !processes_of(&self.server.client_config).is_empty(),
            "no ssh master runs:\n{output}"
        );
        private[0].clone()
    }

    /// After the launcher has ended: (1) no ssh process of the launcher,
    /// the master included (each names the ssh config), and no control
    /// socket; (2) its private directory (`private`) removed; (3) the job's
    /// processes ended and its directory on the front end removed.
    fn assert_cleaned_up(&self, private: &Path, output: &str) {
        let start = Instant::now();
        loop {
            let ssh = processes_of(&self.server.client_config);
            let job = processes_of(&self.install);
            if ssh.is_empty() && job.is_empty() {
                break;
            }
            assert!(
                start.elapsed() < Duration::from_secs(10),
                "still running 10 s after the launcher ended:\nssh:\n{ssh}\nthe job:\n{job}\n\
                 the launcher said:\n{output}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        let control = private.join("ssh.control");
        assert!(
            !control.exists(),
            "the ssh control socket {} was left:\n{output}",
            control.display()
        );
        assert_eq!(
            self.private_dirs(),
            Vec::<PathBuf>::new(),
            "the launcher's private directory was left:\n{output}"
        );
        assert_eq!(
            self.job_dirs(),
            Vec::<PathBuf>::new(),
            "the job's directory on the front end was left:\n{output}"
        );
    }
}

/// A process group (or session: its leader's pid) that a failing case
/// would leave running: SIGKILLed when the guard drops.
struct KilledOnDrop(String);

impl Drop for KilledOnDrop {
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .args(["-KILL", "--", &format!("-{}", self.0)])
            .stderr(Stdio::null())
            .status();
    }
}

impl Drop for CleanupCase {
    fn drop(&mut self) {
        // What a failed case left: the job (remote-job.sh's stop ends its
        // session and removes its directory), then any ssh of the launcher.
        if let Ok(dirs) = std::fs::read_dir(&self.front_end_runtime) {
            for dir in dirs.flatten() {
                let _ = Command::new("timeout")
                    .args(["-k", "5", "30", "bash"])
                    .arg(launcher_path().with_file_name("remote-job.sh"))
                    .arg("stop")
                    .arg(dir.path())
                    .stdin(Stdio::null())
                    .status();
            }
        }
        for path in [&self.server.client_config, &self.install] {
            let out = Command::new("pgrep").arg("-f").arg(path).output().unwrap();
            for pid in String::from_utf8_lossy(&out.stdout).split_whitespace() {
                let _ = Command::new("kill").args(["-KILL", pid]).status();
            }
        }
    }
}

/// Sends each line of `stream` to `lines` (without a trailing `\r`: a
/// terminal's lines end with `\r\n`).
fn forward_lines(stream: impl std::io::Read + Send + 'static, lines: mpsc::Sender<String>) {
    std::thread::spawn(move || {
        for line in BufReader::new(stream).lines().map_while(Result::ok) {
            if lines.send(line.trim_end_matches('\r').to_string()).is_err() {
                break;
            }
        }
    });
}

/// Collects lines until one contains `marker`; panics after 120 s or at
/// the end of the output.
fn read_until(lines: &Receiver<String>, seen: &mut Vec<String>, marker: &str) {
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match lines.recv_timeout(left) {
            Ok(line) => {
                let found = line.contains(marker);
                seen.push(line);
                if found {
                    return;
                }
            }
            Err(_) => panic!("no line with '{marker}':\n{}", seen.join("\n")),
        }
    }
}

/// Collects the rest of the lines, until every writer has closed them.
fn read_to_end(lines: &Receiver<String>, seen: &mut Vec<String>) {
    while let Ok(line) = lines.recv_timeout(Duration::from_secs(120)) {
        seen.push(line);
    }
}

/// Waits for `child` to exit, within `limit`.
fn wait_for(child: &mut Child, limit: Duration, output: &[String]) -> std::process::ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        assert!(
            start.elapsed() < limit,
            "the launcher did not end within {limit:?}:\n{}",
            output.join("\n")
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Waits until no process matches `pgrep ARGS` (e.g. `-s SESSION`), within
/// `limit`.
fn wait_until_none(args: &[&str], limit: Duration, output: &[String]) {
    let start = Instant::now();
    loop {
        let out = Command::new("pgrep").args(args).output().unwrap();
        if out.stdout.is_empty() {
            return;
        }
        assert!(
            start.elapsed() < limit,
            "pgrep {args:?} still finds {} after {limit:?}:\n{}",
            String::from_utf8_lossy(&out.stdout),
            output.join("\n")
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The pid of the launcher script itself: the child of `timeout` (pid
/// `parent`) that runs it.
fn script_pid(parent: u32) -> String {
    let out = Command::new("pgrep")
        .args(["-P", &parent.to_string(), "-f", "sparsecast-remote"])
        .output()
        .unwrap();
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .next()
        .expect("the launcher script runs")
        .to_string()
}

fn kill(signal: &str, target: &str) {
    assert!(Command::new("kill")
        .args([signal, "--", target])
        .status()
        .unwrap()
        .success());
}

/// Reads the launcher's stdout (and collects its stderr) until a line of
/// stdout contains `marker`, then closes stdout, as `head` does once it has
/// its lines; waits for the launcher to end. Returns its exit status, its
/// private directory and its output.
fn close_stdout_after(
    case: &CleanupCase,
    marker: &str,
) -> (std::process::ExitStatus, PathBuf, String) {
    let mut child = case.spawn(Stdio::piped());
    let (send, stderr_lines) = mpsc::channel();
    forward_lines(child.stderr.take().unwrap(), send);
    let mut seen = Vec::new();
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    loop {
        let mut line = String::new();
        let read = stdout.read_line(&mut line).unwrap();
        assert!(
            read > 0,
            "stdout ended before '{marker}':\n{}",
            seen.join("\n")
        );
        seen.push(line.trim_end().to_string());
        if line.contains(marker) {
            break;
        }
    }
    let private = case.assert_running(&seen.join("\n"));
    drop(stdout);
    let closed = Instant::now();
    let status = wait_for(&mut child, Duration::from_secs(90), &seen);
    eprintln!(
        "the launcher ended {:.1} s after its stdout closed",
        closed.elapsed().as_secs_f64()
    );
    read_to_end(&stderr_lines, &mut seen);
    (status, private, seen.join("\n"))
}

/// Its stdout closed early, as by `| head -n 4`: once the launcher has
/// started the job, the reader goes, and the launcher's next line meets
/// SIGPIPE. Before, that SIGPIPE killed it again in its cleanup, at the
/// cleanup's first line ("stopping the job"): the job, its directory, the
/// ssh master and the private directory were all left.
#[test]
fn a_stdout_closed_once_the_job_runs_ends_the_launcher_and_everything_is_cleaned_up() {
    let case = CleanupCase::new();
    let (status, private, output) = close_stdout_after(&case, "started the MPI job");
    case.assert_cleaned_up(&private, &output);
    // Ended by SIGPIPE, through its cleanup: 128 + 13.
    assert_eq!(status.code(), Some(141), "{status:?}\n{output}");
}

/// Its stdout closed while the viewer runs (the viewer's lines go to the
/// same stdout): the headless viewer goes on without its lines and writes
/// its frame, and the launcher exits with its status, 0; unless a line of
/// the launcher's own meets SIGPIPE first (141: it stops the viewer).
/// Either way the launcher's cleanup must not need that stdout.
#[test]
fn a_stdout_closed_while_the_viewer_runs_ends_the_launcher_and_everything_is_cleaned_up() {
    let case = CleanupCase::new();
    let (status, private, output) = close_stdout_after(&case, "progress");
    case.assert_cleaned_up(&private, &output);
    match status.code() {
        Some(0) => assert!(
            case.out.exists(),
            "exited 0 without writing {}:\n{output}",
            case.out.display()
        ),
        Some(141) => {}
        _ => panic!("{status:?}\n{output}"),
    }
}

/// SIGHUP as a closed terminal sends it: the launcher runs on a terminal
/// (`script` makes one), which is hung up once the viewer runs; from then
/// on every write to it fails. Before, the cleanup's first line failed and
/// ended the cleanup there: everything was left.
#[test]
fn closing_the_terminal_sighup_ends_the_launcher_and_everything_is_cleaned_up() {
    let case = CleanupCase::new();
    // The shell prints its pid, then becomes `timeout`, the terminal's
    // session leader, which runs the launcher.
    let line = format!("echo session $$; exec {}", case.shell_line(&[]));
    let mut terminal = Command::new("script")
        .args(["-q", "-e", "-c", &line, "/dev/null"])
        .env("SHELL", "/bin/sh")
        .env("TMPDIR", &case.workstation_tmp)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .process_group(0)
        .spawn()
        .expect("starting script(1), from util-linux");
    let (send, lines) = mpsc::channel();
    forward_lines(terminal.stdout.take().unwrap(), send.clone());
    forward_lines(terminal.stderr.take().unwrap(), send);
    let mut seen = Vec::new();
    read_until(&lines, &mut seen, "session ");
    let session = seen
        .last()
        .and_then(|line| line.split("session ").nth(1))
        .map(|pid| pid.trim().to_string())
        .unwrap();
    // Whatever happens, the session goes at the end (and `timeout`
    // bounds it meanwhile).
    let _session = KilledOnDrop(session.clone());
    read_until(&lines, &mut seen, "progress");
    let private = case.assert_running(&seen.join("\n"));
    // The terminal goes away: its master side closes.
    terminal.kill().unwrap();
    terminal.wait().unwrap();
    let hung_up = Instant::now();
    wait_until_none(&["-s", &session], Duration::from_secs(90), &seen);
    eprintln!(
        "the launcher's session ended {:.1} s after the hangup",
        hung_up.elapsed().as_secs_f64()
    );
    read_to_end(&lines, &mut seen);
    case.assert_cleaned_up(&private, &seen.join("\n"));
}

/// SIGINT as Ctrl-C sends it, to the whole foreground process group, here
/// `sparsecast-remote ... | cat` (as with `| tee log`): `cat` ends with
/// it, so the launcher's stdout is closed when its cleanup runs. Before,
/// the cleanup's first line met SIGPIPE and everything was left.
#[test]
fn ctrl_c_sigint_on_a_pipeline_ends_the_launcher_and_everything_is_cleaned_up() {
    let case = CleanupCase::new();
    // `timeout --foreground` stays in the group, as the launcher would
    // without it; it passes the SIGINT on, a second one.
    let line = format!("{} | cat", case.shell_line(&["--foreground"]));
    let mut pipeline = Command::new("sh")
        .args(["-c", &line])
        .env("TMPDIR", &case.workstation_tmp)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .process_group(0)
        .spawn()
        .unwrap();
    let group = pipeline.id().to_string();
    let _group = KilledOnDrop(group.clone());
    let (send, lines) = mpsc::channel();
    forward_lines(pipeline.stdout.take().unwrap(), send.clone());
    forward_lines(pipeline.stderr.take().unwrap(), send);
    let mut seen = Vec::new();
    read_until(&lines, &mut seen, "progress");
    let private = case.assert_running(&seen.join("\n"));
    kill("-INT", &format!("-{group}"));
    let interrupted = Instant::now();
    // The shell ends with the SIGINT; the rest of its group after it.
    wait_for(&mut pipeline, Duration::from_secs(90), &seen);
    wait_until_none(&["-g", &group], Duration::from_secs(90), &seen);
    eprintln!(
        "the pipeline ended {:.1} s after Ctrl-C",
        interrupted.elapsed().as_secs_f64()
    );
    read_to_end(&lines, &mut seen);
    case.assert_cleaned_up(&private, &seen.join("\n"));
}

/// SIGTERM, and a second SIGTERM while the cleanup runs (a user who
/// repeats `kill`, a service manager): the cleanup runs once, to its end,
/// and the launcher exits with 143. Before, the second SIGTERM killed it in
/// the middle of its cleanup: the ssh master and the private directory
/// were left.
#[test]
fn sigterm_and_a_second_one_during_the_cleanup_end_the_launcher_and_everything_is_cleaned_up() {
    let case = CleanupCase::new();
    let mut child = case.spawn(Stdio::piped());
    let (send, lines) = mpsc::channel();
    forward_lines(child.stdout.take().unwrap(), send.clone());
    forward_lines(child.stderr.take().unwrap(), send);
    let mut seen = Vec::new();
    read_until(&lines, &mut seen, "progress");
    let private = case.assert_running(&seen.join("\n"));
    let script = script_pid(child.id());
    kill("-TERM", &script);
    let terminated = Instant::now();
    read_until(&lines, &mut seen, "stopping the job");
    kill("-TERM", &script);
    let status = wait_for(&mut child, Duration::from_secs(90), &seen);
    eprintln!(
        "the launcher ended {:.1} s after SIGTERM",
        terminated.elapsed().as_secs_f64()
    );
    read_to_end(&lines, &mut seen);
    let output = seen.join("\n");
    case.assert_cleaned_up(&private, &output);
    assert_eq!(status.code(), Some(143), "{status:?}\n{output}");
}

/// `--data`: the data go to the front end once, named by content; the frame
/// is the one `render-node render` makes of the same data here. `--scene`
/// ships the grid file its scene names (relative to the scene file).
#[test]
fn data_is_copied_to_the_front_end_once_and_a_scene_brings_its_dataset() {
    let server = SshServer::start().unwrap();
    let scratch = Scratch::new();
    let install = install(&scratch, "frontend-install");
    let grid = scratch.path("gauss.sgrid");
    let built = Command::new(bin("sgrid"))
        .args(["build", "--function", "genz_gaussian", "--level", "6", "-o"])
        .arg(&grid)
        .output()
        .unwrap();
    assert!(built.status.success(), "{built:?}");
    let data_dir = scratch.path("frontend-data");
    let run = |extra: &[&str], out: &Path| {
        let mut args = vec![
            "--ranks",
            "2",
            "--bin-dir",
            install.to_str().unwrap(),
            "--data-dir",
            data_dir.to_str().unwrap(),
        ];
        args.extend(extra);
        let mut launcher = Launcher::start(
            &server,
            "frontend",
            &args,
            &["--headless", "-o", out.to_str().unwrap()],
        );
        let succeeded = launcher.wait(Duration::from_secs(90));
        let output = launcher.output();
        assert!(succeeded, "{output}");
        assert_cleaned_up(&launcher, &[&install, &server.client_config]);
        output
    };
    let first = scratch.path("first.png");
    let output = run(&["--data", grid.to_str().unwrap()], &first);
    assert!(output.contains("copying the dataset"), "{output}");
    let second = scratch.path("second.png");
    let output = run(&["--data", grid.to_str().unwrap()], &second);
    assert!(output.contains("nothing to copy"), "{output}");
    assert!(!output.contains("copying the dataset"), "{output}");
    let shipped: Vec<_> = std::fs::read_dir(&data_dir).unwrap().collect();
    assert_eq!(shipped.len(), 1, "{shipped:?}");

    let offline = sparsecast_tests::render_offline(
        &scratch,
        "offline",
        &format!("dataset = {:?}\n", grid.to_str().unwrap()),
        "offline.png",
    );
    let offline = read_png(&offline).unwrap();
    assert_eq!(read_png(&first).unwrap(), offline);
    assert_eq!(read_png(&second).unwrap(), offline);

    // A scene in its own folder naming its grid file relatively: the file
    // is shipped, the scene's own settings kept.
    let folder = scratch.path("project");
    std::fs::create_dir_all(&folder).unwrap();
    let built = Command::new(bin("sgrid"))
        .args(["build", "--function", "blobs", "--level", "5", "-o"])
        .arg(folder.join("blobs.sgrid"))
        .output()
        .unwrap();
    assert!(built.status.success(), "{built:?}");
    let scene = folder.join("scene.toml");
    std::fs::write(
        &scene,
        "dataset = \"blobs.sgrid\"\n[view]\nwidth = 96\nheight = 64\n",
    )
    .unwrap();
    let third = scratch.path("third.png");
    let output = run(&["--scene", scene.to_str().unwrap()], &third);
    assert!(output.contains("copying the dataset"), "{output}");
    let third = read_png(&third).unwrap();
    assert_eq!((third.width, third.height), (96, 64));
    assert_eq!(std::fs::read_dir(&data_dir).unwrap().count(), 2);

    // A NIfTI volume (.nii.gz) goes as it is, as its voxels: shipped once
    // under its content's name with its own suffix, rendered as here.
    let nifti = scratch.path("lps.nii.gz");
    let fixtures =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../sparse-grid/tests/fixtures/nifti");
    std::fs::copy(fixtures.join("lps-i16-scaled.nii.gz"), &nifti).unwrap();
    let fourth = scratch.path("fourth.png");
    let output = run(&["--data", nifti.to_str().unwrap()], &fourth);
    assert!(output.contains("copying the dataset"), "{output}");
    assert!(!output.contains("sgrid prepare"), "{output}");
    let names: Vec<String> = std::fs::read_dir(&data_dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().any(|n| n.ends_with(".nii.gz")), "{names:?}");
    let offline = sparsecast_tests::render_offline(
        &scratch,
        "nifti",
        &format!("dataset = {:?}\n", nifti.to_str().unwrap()),
        "nifti.png",
    );
    assert_eq!(read_png(&fourth).unwrap(), read_png(&offline).unwrap());

    // A scene that cannot render is refused here, before any ssh.
    std::fs::write(&scene, "dataset = \"missing.sgrid\"\n").unwrap();
    let mut launcher = Launcher::start(
        &server,
        "frontend",
        &["--scene", scene.to_str().unwrap()],
        &["--headless", "-o", "/dev/null.png"],
    );
    assert!(!launcher.wait(Duration::from_secs(30)));
    let output = launcher.output();
    assert!(output.contains("missing.sgrid"), "{output}");
    assert!(!output.contains("connecting to"), "{output}");
}

// Issue 31: values pass to the job exactly, never as code or as options.

/// Every shell and sed metacharacter, a newline, spaces and a leading `-`,
/// each value of them but one (all at once) on its own. Each value that
/// could run code runs `touch MARK` if it does.
fn hostile_values(mark: &Path) -> Vec<String> {
    let mark = mark.display();
    let mut values: Vec<String> = [
        format!("$(touch {mark})"),
        format!("`touch {mark}`"),
        format!("\"; touch {mark}; \""),
        format!("'; touch {mark}; '"),
        "back\\slash\\".to_string(),
        format!("& touch {mark} &"),
        format!("| touch {mark} |"),
        format!("; touch {mark}"),
        "*".to_string(),
        format!("line\ntouch {mark}\n"),
        " two  spaces ".to_string(),
        // Closes an old `s|@FIELD@|VALUE|g` and runs sed's `e` command.
        format!("x|g;e touch {mark}\n#"),
        "&\\1%%@DIR@".to_string(),
        "--help".to_string(),
    ]
    .into();
    values.push(values.concat());
    values
}

/// A file on the "front end" that remote-job.sh's fakes write their
/// arguments to, NUL-terminated.
fn recorded(path: &Path) -> Vec<String> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let text = String::from_utf8(bytes).unwrap();
    text.split_terminator('\0').map(String::from).collect()
}

/// A file at `path`, with the folders it needs (the hostile values hold `/`).
fn write_with_parents(path: &Path, contents: &[u8]) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, contents).unwrap();
}

/// An executable shell script at `path`.
fn script(path: &Path, body: &str) {
    use std::os::unix::fs::PermissionsExt;
    write_with_parents(path, format!("#!/bin/bash\n{body}\n").as_bytes());
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755)).unwrap();
}

/// Waits (10 s at most) for a file the job writes in the background.
fn wait_for_file(path: &Path) {
    let start = Instant::now();
    while !path.exists() {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "no {}",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // Written by one printf: give it the moment to finish.
    std::thread::sleep(Duration::from_millis(100));
}

fn strings(values: &[&str]) -> Vec<String> {
    values.iter().map(|value| value.to_string()).collect()
}

/// remote-job.sh, run here as ssh runs it there, with mpirun and sbatch
/// replaced by fakes that record their arguments: every value a path or an
/// address of the launcher carries (bin dir, hostfile, Slurm template,
/// dataset, relay address, mpirun arguments, the state folders TMPDIR and
/// HOME) reaches mpirun and sbatch, and through the batch script mpirun
/// again, exactly, relative paths that start with `-` as absolute ones, and
/// nothing runs (the old sed templating ran `e` commands and `$(...)`).
#[test]
fn remote_job_hands_every_hostile_value_to_the_job_exactly_and_runs_none() {
    let scratch = Scratch::new();
    let fakes = scratch.path("fakes");
    for program in ["mpirun", "sbatch"] {
        let body = format!("printf '%s\\0' \"$@\" >\"$RECORD/{program}.argv\"\necho 42");
        script(&fakes.join(program), &body);
    }
    let remote_job = launcher_path().with_file_name("remote-job.sh");
    let template = launcher_path().with_file_name("slurm.sbatch");
    let path = format!("{}:{}", fakes.display(), std::env::var("PATH").unwrap());
    let mark = scratch.path("pwned");
    let host = String::from_utf8(Command::new("hostname").output().unwrap().stdout).unwrap();
    for (case, value) in hostile_values(&mark).iter().enumerate() {
        let cwd = scratch.path(&format!("case-{case}"));
        let record = cwd.join("record");
        std::fs::create_dir_all(&record).unwrap();
        // Relative names starting with `-`, each with the value inside.
        let bin = format!("-bin {value}");
        for program in ["relay", "render-node"] {
            script(&cwd.join(&bin).join(program), "exit 0");
        }
        let hostfile = format!("-hosts {value}");
        let nodes = "# compute nodes\nnode1 slots=2\n";
        write_with_parents(&cwd.join(&hostfile), nodes.as_bytes());
        let sbatch = format!("-template {value}");
        write_with_parents(&cwd.join(&sbatch), &std::fs::read(&template).unwrap());
        let (tmp, home) = (format!("-tmp {value}"), cwd.join(format!("home {value}")));
        std::fs::create_dir_all(cwd.join(&tmp)).unwrap();
        // A bash script as ssh (or Slurm) runs it there; its stdout.
        let run = |program: &Path, args: &[&str]| -> String {
            let out = Command::new("timeout")
                .args(["-k", "5", "30", "bash"])
                .arg(program)
                .args(args)
                .current_dir(&cwd)
                .env("PATH", &path)
                .env("RECORD", &record)
                .env("TMPDIR", &tmp)
                .env_remove("XDG_RUNTIME_DIR")
                .env("HOME", &home)
                .env("SLURM_NTASKS", "3")
                .output()
                .unwrap();
            assert!(out.status.success(), "{value:?}: {args:?}: {out:?}");
            let stdout = String::from_utf8(out.stdout).unwrap();
            stdout.strip_suffix('\n').unwrap_or(&stdout).to_string()
        };
        let job = |args: &[&str]| run(&remote_job, args);
        let absolute = |name: &str| cwd.join(name).display().to_string();
        let (relay, render_node) = (
            absolute(&format!("{bin}/relay")),
            absolute(&format!("{bin}/render-node")),
        );

        // mpirun on the front end.
        let dir = job(&["prepare", "0"]);
        assert!(dir.starts_with(&absolute(&tmp)), "{dir:?}");
        let dataset = format!("-data {value}.sgrid");
        std::fs::write(Path::new(&dir).join("dataset"), &dataset).unwrap();
        std::fs::write(Path::new(&dir).join("scene.toml"), "").unwrap();
        job(&["start", &dir, "2", &bin, &hostfile, "60", "-x", value]);
        wait_for_file(&record.join("mpirun.argv"));
        // The relay's options for the files of job directory `dir`.
        let scene_options = |dir: &str| {
            strings(&[
                &format!("--scene={dir}/scene.toml"),
                &format!("--dataset={dataset}"),
            ])
        };
        let mut expected = strings(&["--hostfile", &format!("{dir}/hostfile"), "-x", value]);
        expected.extend(strings(&["-n", "1", &relay, &format!("--state-dir={dir}")]));
        expected.push(format!("--listen-unix={dir}/relay.sock"));
        expected.extend(scene_options(&dir));
        expected.extend(strings(&[":", "-n", "2", &render_node]));
        assert_eq!(recorded(&record.join("mpirun.argv")), expected, "{value:?}");
        let hosts = std::fs::read_to_string(Path::new(&dir).join("hostfile")).unwrap();
        assert_eq!(hosts, format!("{} slots=1\nnode1 slots=2\n", host.trim()));

        // Slurm: sbatch, then the batch script as Slurm runs it.
        let dir = job(&["prepare", "1"]);
        assert!(
            dir.starts_with(&format!("{}/.sparsecast/jobs/", home.display())),
            "{dir:?}"
        );
        std::fs::write(Path::new(&dir).join("dataset"), &dataset).unwrap();
        std::fs::write(Path::new(&dir).join("scene.toml"), "").unwrap();
        job(&["submit", &dir, "2", &bin, &sbatch, "61", value]);
        let mut expected = strings(&["--parsable", "--ntasks=3", "--time=2"]);
        expected.push(format!("--output={dir}/job.log"));
        let mut script_args = strings(&[&dir, &relay, &render_node, value]);
        script_args.extend(scene_options(&dir));
        expected.extend(strings(&["--", &absolute(&sbatch)]));
        expected.extend(script_args.iter().cloned());
        let submitted = recorded(&record.join("sbatch.argv"));
        assert_eq!(submitted, expected, "{value:?}");
        assert_eq!(
            std::fs::read_to_string(Path::new(&dir).join("slurm.job")).unwrap(),
            "42\n"
        );
        let script_args: Vec<&str> = script_args.iter().map(String::as_str).collect();
        run(&cwd.join(&sbatch), &script_args);
        let mut expected = strings(&["-n", "1", &relay]);
        expected.push(format!("--state-dir={dir}"));
        expected.push(format!("--listen={value}:0"));
        expected.push("--allow-remote".into());
        expected.extend(scene_options(&dir));
        expected.extend(strings(&[":", "-n", "2", &render_node]));
        assert_eq!(recorded(&record.join("mpirun.argv")), expected, "{value:?}");
        assert!(!mark.exists(), "{value:?} ran code");
    }
}

/// A front-end install whose relay records its arguments (`relay.argv`)
/// and the variable PROBE (`relay.probe`) beside itself, then runs the real
/// relay, unless it is told to listen on an address other than loopback.
fn recording_install(dir: &Path) -> PathBuf {
    let record = "here=\"$(dirname \"$0\")\"\nprintf '%s\\0' \"$@\" >\"$here/relay.argv\"\n\
                  printf %s \"${PROBE-}\" >\"$here/relay.probe\"\n\
                  for arg; do case $arg in --listen=127.0.0.1:0) ;; --listen=*) exit 1 ;; esac; done";
    script(
        &dir.join("relay"),
        &format!("{record}\nexec {} \"$@\"", bin("relay").display()),
    );
    std::os::unix::fs::symlink(bin("render-node"), dir.join("render-node")).unwrap();
    dir.to_path_buf()
}

/// One launch with `value` in every path and value it passes on: the
/// install (`--bin-dir`), the front end's data folder, and here, as
/// relative names that start with `-`, the data and the scene.
struct HostileLaunch {
    cwd: PathBuf,
    install: PathBuf,
    data_dir: PathBuf,
    data: PathBuf,
    args: Vec<String>,
}

impl HostileLaunch {
    fn new(cwd: PathBuf, value: &str) -> HostileLaunch {
        let install = recording_install(&cwd.join(format!("bin {value}")));
        let data = format!("-data {value}.sgrid");
        std::fs::create_dir_all(cwd.join(&data).parent().unwrap()).unwrap();
        let built = Command::new(bin("sgrid"))
            .args(["build", "--function", "genz_gaussian", "--level", "5", "-o"])
            .arg(cwd.join(&data))
            .output()
            .unwrap();
        assert!(built.status.success(), "{built:?}");
        let scene = format!("-scene {value}.toml");
        write_with_parents(&cwd.join(&scene), b"[view]\nwidth = 64\nheight = 48\n");
        let data_dir = cwd.join(format!("data {value}"));
        let mut args = strings(&["--ranks", "2", "--data", &data, "--scene", &scene]);
        for (option, path) in [("--bin-dir", &install), ("--data-dir", &data_dir)] {
            args.extend([option.to_string(), path.display().to_string()]);
        }
        args.extend(mpirun_args(&["-x", &format!("PROBE={value}")]));
        HostileLaunch {
            data: cwd.join(data),
            cwd,
            install,
            data_dir,
            args,
        }
    }

    /// Runs the launcher with `extra` arguments, to its end.
    fn run(&self, server: &SshServer, extra: &[&str]) -> (bool, String, Launcher) {
        let mut args: Vec<&str> = self.args.iter().map(String::as_str).collect();
        args.extend(extra);
        let out = self.cwd.join("frame.png");
        let _ = std::fs::remove_file(&out);
        let viewer = ["--headless", "-o", out.to_str().unwrap()];
        let mut launcher = Launcher::start_at(&self.cwd, server, "frontend", &args, &viewer);
        let succeeded = launcher.wait(Duration::from_secs(150));
        (succeeded, launcher.output(), launcher)
    }

    /// What the relay was given: its state folder (the job's directory),
    /// `listen` (the options of its socket, NUL standing for the job's
    /// directory: no argument holds one), the scene copied there and the
    /// dataset copied, whole, into the data folder named; through mpirun
    /// (not Slurm, which takes no --mpirun-arg) also PROBE.
    fn assert_relay_given(&self, launcher: &Launcher, value: &str, listen: &[String]) {
        let dir = launcher
            .job_dir()
            .expect("the launcher names the job directory");
        let dir = dir.display();
        let data = std::fs::File::open(&self.data).unwrap();
        let sum = Command::new("sha256sum").stdin(data).output().unwrap();
        let sum = String::from_utf8(sum.stdout).unwrap();
        let shipped = self.data_dir.join(format!("{}.sgrid", &sum[..64]));
        let mut expected = vec![format!("--state-dir={dir}")];
        expected.extend(
            listen
                .iter()
                .map(|option| option.replace('\0', &dir.to_string())),
        );
        expected.push(format!("--scene={dir}/scene.toml"));
        expected.push(format!("--dataset={}", shipped.display()));
        assert_eq!(
            recorded(&self.install.join("relay.argv")),
            expected,
            "{value:?}"
        );
        assert_eq!(
            std::fs::read(&shipped).unwrap(),
            std::fs::read(&self.data).unwrap()
        );
        if listen[0].starts_with("--listen-unix=") {
            let probe = std::fs::read_to_string(self.install.join("relay.probe")).unwrap();
            assert_eq!(probe, value, "the mpirun argument");
        }
    }

    fn assert_frame(&self, output: &str) {
        let frame =
            read_png(&self.cwd.join("frame.png")).unwrap_or_else(|e| panic!("{e}\n{output}"));
        assert_eq!((frame.width, frame.height), (64, 48), "{output}");
    }
}

/// The launcher over a real ssh: values cross ssh's one command line
/// quoted once, so the job gets every path and value exactly (all the
/// metacharacters at once, and a lone `'`), relative names starting with
/// `-` are files (the old launcher passed `--data -name` to sgrid as an
/// option), the frame arrives, nothing runs and nothing is left.
#[test]
fn the_launcher_hands_hostile_paths_and_values_to_the_job_over_ssh_exactly() {
    let server = SshServer::start().unwrap();
    let scratch = Scratch::new();
    let mark = scratch.path("pwned");
    let all = hostile_values(&mark).pop().unwrap();
    for (case, value) in [all.as_str(), "it's"].into_iter().enumerate() {
        let cwd = scratch.path(&format!("case-{case}"));
        std::fs::create_dir_all(&cwd).unwrap();
        let launch = HostileLaunch::new(cwd, value);
        let (succeeded, output, launcher) = launch.run(&server, &[]);
        assert!(succeeded, "{value:?}: {output}");
        launch.assert_frame(&output);
        launch.assert_relay_given(&launcher, value, &["--listen-unix=\0/relay.sock".into()]);
        assert_cleaned_up(&launcher, &[&launch.cwd, &server.client_config]);
        assert!(!mark.exists(), "{value:?} ran code");
    }
}

/// The same through a real Slurm: the batch script gets its values as
/// arguments, not pasted in (the old sed templating ran `$(...)` and sed's
/// `e` command): the frame arrives, and a hostile `--relay-address` reaches
/// the relay as it was given.
#[test]
#[ignore = "needs root (sshd, network namespaces, Slurm): scripts/test.sh runs them as root"]
fn through_slurm_hostile_paths_and_values_reach_the_job_exactly() {
    let slurm = SlurmCluster::start().unwrap();
    let server =
        SshServer::start_with(&format!("SetEnv SLURM_CONF={}\n", slurm.config.display())).unwrap();
    let scratch = Scratch::new();
    let mark = scratch.path("pwned");
    let value = hostile_values(&mark).pop().unwrap();
    let cwd = scratch.path("case");
    std::fs::create_dir_all(&cwd).unwrap();
    let launch = HostileLaunch::new(cwd, &value);
    let remote = ["--listen=127.0.0.1:0".to_string(), "--allow-remote".into()];
    let (succeeded, output, launcher) =
        launch.run(&server, &["--slurm", "--relay-address", "127.0.0.1"]);
    assert!(succeeded, "{output}");
    launch.assert_frame(&output);
    launch.assert_relay_given(&launcher, &value, &remote);
    assert_cleaned_up(&launcher, &[&launch.cwd, &server.client_config]);

    let (succeeded, output, launcher) =
        launch.run(&server, &["--slurm", "--relay-address", &value]);
    assert!(!succeeded, "{output}");
    assert!(
        output.contains("ended before the relay reported"),
        "{output}"
    );
    let remote = [format!("--listen={value}:0"), "--allow-remote".into()];
    launch.assert_relay_given(&launcher, &value, &remote);
    assert_cleaned_up(&launcher, &[&launch.cwd, &server.client_config]);
    assert_eq!(slurm.queue(), "", "the job is still queued");
    assert!(!mark.exists(), "ran code");
}

/// Count options of the launcher take whole numbers only, refused by name
/// before anything connects: `--restarts` (and `--ranks` beside it).
#[test]
fn the_launchers_counts_refuse_what_is_not_a_whole_number() {
    for (option, value, said) in [
        (
            "--restarts",
            "x",
            "--restarts needs a whole number up to 9999, got 'x'",
        ),
        (
            "--restarts",
            "-1",
            "--restarts needs a whole number up to 9999, got '-1'",
        ),
        (
            "--restarts",
            "99999",
            "--restarts needs a whole number up to 9999, got '99999'",
        ),
        (
            "--restarts",
            "$(touch /tmp/owned)",
            "--restarts needs a whole number",
        ),
        ("--ranks", "0", "--ranks needs a positive integer, got '0'"),
    ] {
        let output = Command::new("timeout")
            .args(["-k", "5", "30"])
            .arg(launcher_path())
            .args([
                "--viewer",
                bin("viewer").to_str().unwrap(),
                option,
                value,
                "nowhere.invalid",
            ])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(1), "{option} {value}: {stderr}");
        assert!(stderr.contains(said), "{option} {value}: {stderr}");
        let stdout = String::from_utf8_lossy(&output.stdout);
        assert!(!stdout.contains("connecting"), "{stdout}");
    }
    assert!(!Path::new("/tmp/owned").exists());
}
