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
        // Loopback only for OpenMPI, as in every test job.
        let mut loopback = mpirun_args(&["--mca", "btl_tcp_if_include", "lo"]);
        loopback.extend(mpirun_args(&["--mca", "oob_tcp_if_include", "lo"]));
        let args: Vec<&str> = loopback
            .iter()
            .map(String::as_str)
            .chain(args.iter().copied())
            .collect();
        Launcher::start_with(&server.client_config, host, &args, viewer)
    }

    fn start_with(ssh_config: &Path, host: &str, args: &[&str], viewer: &[&str]) -> Launcher {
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
