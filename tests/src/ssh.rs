//! Real OpenSSH servers for the tests of deploy/ssh: Debian's sshd with a
//! generated host key, accepting one generated user key, each in its own
//! process group under `timeout -k` and killed on drop.
//!
//! - [`SshServer`]: one server on a free loopback port; the client config
//!   names it `frontend` (and `unreachable`, a closed port).
//! - [`VirtualHosts`]: several hosts on one machine, each a network namespace
//!   (with its own hostname) on a private bridge, each with sshd on port 22:
//!   what OpenMPI's ssh launcher needs to place ranks on "other hosts".

use crate::kill_group;
use anyhow::{bail, Context, Result};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const SSHD: &str = "/usr/sbin/sshd";

/// A loopback port nobody listens on right now.
pub fn free_port() -> u16 {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("binding a free port");
    listener.local_addr().unwrap().port()
}

pub fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .map(|out| out.stdout.starts_with(b"0\n"))
        .unwrap_or(false)
}

fn run(command: &mut Command) -> Result<()> {
    let status = command
        .stdin(Stdio::null())
        .status()
        .with_context(|| format!("running {command:?}"))?;
    if !status.success() {
        bail!("{command:?} failed: {status}");
    }
    Ok(())
}

/// The host key every test server uses and the user key they accept.
struct Keys {
    dir: PathBuf,
    /// `ssh-ed25519 AAAA...` of the host key, for known_hosts.
    host_public: String,
}

impl Keys {
    fn generate(dir: PathBuf) -> Result<Keys> {
        if !Path::new(SSHD).exists() {
            bail!("{SSHD} is missing: install openssh-server (scripts/test.sh does)");
        }
        for key in ["host_key", "user_key"] {
            run(Command::new("ssh-keygen")
                .args(["-q", "-t", "ed25519", "-N", "", "-f"])
                .arg(dir.join(key)))?;
        }
        std::fs::copy(dir.join("user_key.pub"), dir.join("authorized_keys"))?;
        let public = std::fs::read_to_string(dir.join("host_key.pub"))?;
        let host_public = public
            .split_whitespace()
            .take(2)
            .collect::<Vec<_>>()
            .join(" ");
        // sshd running as root insists on its privilege-separation directory.
        if is_root() {
            std::fs::create_dir_all("/run/sshd")?;
        }
        Ok(Keys { dir, host_public })
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// Starts sshd on `address:port`, inside `namespace` (as `hostname`)
    /// when given.
    fn spawn_sshd(
        &self,
        name: &str,
        address: &str,
        port: u16,
        namespace: Option<(&str, &str)>,
        extra: &str,
    ) -> Result<Child> {
        let config = self.path(&format!("sshd_{name}.config"));
        std::fs::write(
            &config,
            format!(
                "Port {port}\nListenAddress {address}\nHostKey {}\nPidFile {}\n\
                 AuthorizedKeysFile {}\nStrictModes no\nUsePAM no\nPasswordAuthentication no\n\
                 KbdInteractiveAuthentication no\nPermitRootLogin prohibit-password\n\
                 AllowStreamLocalForwarding yes\nAllowTcpForwarding yes\n{extra}",
                self.path("host_key").display(),
                self.path(&format!("sshd_{name}.pid")).display(),
                self.path("authorized_keys").display(),
            ),
        )?;
        let mut command = Command::new("timeout");
        command.args(["-k", "5", "600"]);
        if let Some((namespace, hostname)) = namespace {
            command.args([
                "ip", "netns", "exec", namespace, "unshare", "--uts", "sh", "-c",
            ]);
            command.arg(format!(
                "hostname {hostname} && exec {SSHD} -D -e -f {}",
                config.display()
            ));
        } else {
            command.args([SSHD, "-D", "-e", "-f"]).arg(&config);
        }
        command
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(
                self.path(&format!("sshd_{name}.log")),
            )?)
            .process_group(0)
            .spawn()
            .context("starting sshd")
    }

    /// A client config: the keys for every host, plus `extra` entries.
    fn write_client_config(&self, known: &[String], extra: &str) -> Result<PathBuf> {
        let known_hosts: String = known
            .iter()
            .map(|host| format!("{host} {}\n", self.host_public))
            .collect();
        std::fs::write(self.path("known_hosts"), known_hosts)?;
        let config = self.path("ssh_config");
        std::fs::write(
            &config,
            format!(
                "{extra}Host *\n  IdentityFile {}\n  IdentitiesOnly yes\n  UserKnownHostsFile {}\n  \
                 StrictHostKeyChecking yes\n  BatchMode yes\n  ConnectTimeout 5\n",
                self.path("user_key").display(),
                self.path("known_hosts").display(),
            ),
        )?;
        Ok(config)
    }

    fn log(&self, name: &str) -> String {
        std::fs::read_to_string(self.path(&format!("sshd_{name}.log"))).unwrap_or_default()
    }
}

/// Waits until `ssh -F config host true` succeeds.
fn wait_for_ssh(config: &Path, host: &str, log: impl Fn() -> String) -> Result<()> {
    let start = Instant::now();
    loop {
        let status = Command::new("ssh")
            .arg("-F")
            .arg(config)
            .args(["-o", "ConnectTimeout=2", host, "true"])
            .stdin(Stdio::null())
            .stderr(Stdio::null())
            .status()?;
        if status.success() {
            return Ok(());
        }
        if start.elapsed() > Duration::from_secs(15) {
            bail!(
                "sshd on {host} did not accept the test key within 15 s; its log:\n{}",
                log()
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

pub struct SshServer {
    child: Option<Child>,
    keys: Keys,
    /// Client config (`ssh -F`) with the hosts `frontend` and `unreachable`.
    pub client_config: PathBuf,
    pub port: u16,
}

impl SshServer {
    pub fn start() -> Result<SshServer> {
        SshServer::start_with("")
    }

    /// With `extra` lines of sshd config, e.g. `SetEnv NAME=VALUE` for the
    /// environment of every session.
    pub fn start_with(extra: &str) -> Result<SshServer> {
        let keys = Keys::generate(crate::fresh_dir("sshd"))?;
        let port = free_port();
        let child = keys.spawn_sshd("frontend", "127.0.0.1", port, None, extra)?;
        let user = std::env::var("USER").unwrap_or_else(|_| "root".into());
        let client_config = keys.write_client_config(
            &[format!("[127.0.0.1]:{port}")],
            &format!(
                "Host frontend\n  HostName 127.0.0.1\n  Port {port}\n  User {user}\n\
                 Host unreachable\n  HostName 127.0.0.1\n  Port {}\n",
                free_port()
            ),
        )?;
        let server = SshServer {
            child: Some(child),
            keys,
            client_config,
            port,
        };
        wait_for_ssh(&server.client_config, "frontend", || server.log())?;
        Ok(server)
    }

    pub fn log(&self) -> String {
        self.keys.log("frontend")
    }

    /// The private key the server accepts.
    pub fn user_key(&self) -> PathBuf {
        self.keys.path("user_key")
    }
}

impl Drop for SshServer {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            kill_group(&mut child);
        }
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.keys.dir);
        }
    }
}

/// Hosts made of network namespaces `sc<pid><name>` on the bridge
/// `scbr<pid>` (10.213.N.0/24, N from the pid), each with sshd on port 22
/// and its own hostname. Needs root (and iproute2). Everything is removed
/// on drop: servers, processes left in the namespaces, namespaces, bridge.
pub struct VirtualHosts {
    keys: Keys,
    servers: Vec<Child>,
    namespaces: Vec<String>,
    bridge: String,
    pub names: Vec<String>,
    /// Address of each host, in the order of `names`.
    pub addresses: Vec<String>,
    /// The network the hosts share, as OpenMPI's `*_if_include` takes it.
    pub network: String,
    pub client_config: PathBuf,
}

impl VirtualHosts {
    pub fn start(names: &[&str]) -> Result<VirtualHosts> {
        if !is_root() {
            bail!("network-namespace hosts need root: run this #[ignore]d test as root, or leave out --include-ignored");
        }
        let pid = std::process::id();
        let subnet = format!("10.213.{}", pid % 250);
        let mut hosts = VirtualHosts {
            keys: Keys::generate(crate::fresh_dir("hosts"))?,
            servers: Vec::new(),
            namespaces: Vec::new(),
            bridge: format!("scbr{}", pid % 1_000_000),
            names: names.iter().map(|name| name.to_string()).collect(),
            addresses: Vec::new(),
            network: format!("{subnet}.0/24"),
            client_config: PathBuf::new(),
        };
        let bridge = hosts.bridge.clone();
        run(Command::new("ip").args(["link", "add", &bridge, "type", "bridge"]))?;
        run(Command::new("ip").args(["addr", "add", &format!("{subnet}.1/24"), "dev", &bridge]))?;
        run(Command::new("ip").args(["link", "set", &bridge, "up"]))?;
        for (i, name) in names.iter().enumerate() {
            let namespace = format!("sc{}{name}", pid % 1_000_000);
            let address = format!("{subnet}.{}", 10 + i);
            let outside = format!("{namespace}v");
            run(Command::new("ip").args(["netns", "add", &namespace]))?;
            hosts.namespaces.push(namespace.clone());
            run(Command::new("ip").args([
                "link", "add", &outside, "type", "veth", "peer", "name", "eth0", "netns",
                &namespace,
            ]))?;
            run(Command::new("ip").args(["link", "set", &outside, "master", &bridge, "up"]))?;
            let inside =
                |args: &[&str]| run(Command::new("ip").args(["-n", &namespace]).args(args));
            inside(&["addr", "add", &format!("{address}/24"), "dev", "eth0"])?;
            inside(&["link", "set", "eth0", "up"])?;
            inside(&["link", "set", "lo", "up"])?;
            let server = hosts
                .keys
                .spawn_sshd(name, &address, 22, Some((&namespace, name)), "")?;
            hosts.servers.push(server);
            hosts.addresses.push(address);
        }
        hosts.client_config = hosts.keys.write_client_config(&hosts.addresses, "")?;
        for (name, address) in names.iter().zip(&hosts.addresses) {
            wait_for_ssh(&hosts.client_config, address, || hosts.keys.log(name))?;
        }
        Ok(hosts)
    }

    /// Pids of the processes inside host `name`'s namespace.
    pub fn pids(&self, name: &str) -> Vec<u32> {
        let index = self.names.iter().position(|n| n == name).expect("a host");
        let out = Command::new("ip")
            .args(["netns", "pids", &self.namespaces[index]])
            .output()
            .expect("ip netns pids");
        String::from_utf8_lossy(&out.stdout)
            .split_whitespace()
            .filter_map(|pid| pid.parse().ok())
            .collect()
    }
}

impl Drop for VirtualHosts {
    fn drop(&mut self) {
        for server in &mut self.servers {
            kill_group(server);
        }
        for namespace in &self.namespaces {
            let _ = Command::new("sh")
                .arg("-c")
                .arg(format!("ip netns pids {namespace} | xargs -r kill -KILL"))
                .status();
            let _ = Command::new("ip")
                .args(["netns", "del", namespace])
                .status();
        }
        let _ = Command::new("ip")
            .args(["link", "del", &self.bridge])
            .status();
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.keys.dir);
        }
    }
}
