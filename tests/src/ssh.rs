//! A real OpenSSH server on loopback for the tests of deploy/ssh: Debian's
//! sshd on a free port with a generated host key, accepting one generated
//! user key, and an ssh client config naming it `frontend`. The server runs
//! in its own process group under `timeout -k` and is killed on drop.

use anyhow::{bail, Context, Result};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const SSHD: &str = "/usr/sbin/sshd";

pub struct SshServer {
    child: Option<Child>,
    pub dir: PathBuf,
    /// Client config (`ssh -F`) with the host `frontend` and a host
    /// `unreachable` on a closed port.
    pub client_config: PathBuf,
    pub port: u16,
}

/// A loopback port nobody listens on right now.
pub fn free_port() -> u16 {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("binding a free port");
    listener.local_addr().unwrap().port()
}

fn keygen(path: &Path) -> Result<()> {
    let status = Command::new("ssh-keygen")
        .args(["-q", "-t", "ed25519", "-N", "", "-f"])
        .arg(path)
        .stdin(Stdio::null())
        .status()
        .context("running ssh-keygen (openssh-client)")?;
    if !status.success() {
        bail!("ssh-keygen failed: {status}");
    }
    Ok(())
}

impl SshServer {
    pub fn start() -> Result<SshServer> {
        if !Path::new(SSHD).exists() {
            bail!("{SSHD} is missing: install openssh-server (scripts/test.sh does)");
        }
        let dir = crate::fresh_dir("sshd");
        let path = |name: &str| dir.join(name);
        keygen(&path("host_key"))?;
        keygen(&path("user_key"))?;
        std::fs::copy(path("user_key.pub"), path("authorized_keys"))?;
        let port = free_port();
        let user = std::env::var("USER").unwrap_or_else(|_| "root".into());
        std::fs::write(
            path("sshd_config"),
            format!(
                "Port {port}\nListenAddress 127.0.0.1\nHostKey {}\nPidFile {}\n\
                 AuthorizedKeysFile {}\nStrictModes no\nUsePAM no\nPasswordAuthentication no\n\
                 KbdInteractiveAuthentication no\nPermitRootLogin prohibit-password\n\
                 AllowStreamLocalForwarding yes\nAllowTcpForwarding yes\n",
                path("host_key").display(),
                path("sshd.pid").display(),
                path("authorized_keys").display(),
            ),
        )?;
        let host_key = std::fs::read_to_string(path("host_key.pub"))?;
        let host_key: Vec<&str> = host_key.split_whitespace().take(2).collect();
        std::fs::write(
            path("known_hosts"),
            format!("[127.0.0.1]:{port} {}\n", host_key.join(" ")),
        )?;
        std::fs::write(
            path("ssh_config"),
            format!(
                "Host frontend\n  HostName 127.0.0.1\n  Port {port}\n  User {user}\n\
                 Host unreachable\n  HostName 127.0.0.1\n  Port {}\n\
                 Host *\n  IdentityFile {}\n  IdentitiesOnly yes\n  UserKnownHostsFile {}\n\
                 StrictHostKeyChecking yes\n  BatchMode yes\n",
                free_port(),
                path("user_key").display(),
                path("known_hosts").display(),
            ),
        )?;
        // sshd running as root insists on its privilege-separation directory.
        if nix_is_root() {
            std::fs::create_dir_all("/run/sshd")?;
        }
        let child = Command::new("timeout")
            .args(["-k", "5", "600", SSHD, "-D", "-e", "-f"])
            .arg(path("sshd_config"))
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(path("sshd.log"))?)
            .process_group(0)
            .spawn()
            .context("starting sshd")?;
        let server = SshServer {
            child: Some(child),
            client_config: path("ssh_config"),
            dir,
            port,
        };
        server.wait_until_ready()?;
        Ok(server)
    }

    fn wait_until_ready(&self) -> Result<()> {
        let start = Instant::now();
        loop {
            let status = Command::new("ssh")
                .arg("-F")
                .arg(&self.client_config)
                .args(["-o", "ConnectTimeout=2", "frontend", "true"])
                .stdin(Stdio::null())
                .stderr(Stdio::null())
                .status()?;
            if status.success() {
                return Ok(());
            }
            if start.elapsed() > Duration::from_secs(15) {
                bail!(
                    "sshd did not accept the test key within 15 s; its log:\n{}",
                    self.log()
                );
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    pub fn log(&self) -> String {
        std::fs::read_to_string(self.dir.join("sshd.log")).unwrap_or_default()
    }
}

fn nix_is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .map(|out| out.stdout.starts_with(b"0\n"))
        .unwrap_or(false)
}

impl Drop for SshServer {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = Command::new("kill")
                .args(["-KILL", "--", &format!("-{}", child.id())])
                .status();
            let _ = child.wait();
        }
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}
