//! A real one-node Slurm cluster for the tests of `sparsecast-remote
//! --slurm`: Debian's munged, slurmctld and slurmd, with a private munge
//! key and socket, state directories and ports, on loopback. Needs root
//! (slurmd launches jobs as their users). Everything is killed on drop.

use crate::ssh::free_port;
use anyhow::{bail, Context, Result};
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub struct SlurmCluster {
    daemons: Vec<Child>,
    pub dir: PathBuf,
    /// What SLURM_CONF must be for sbatch, squeue and scancel.
    pub config: PathBuf,
}

impl SlurmCluster {
    pub fn start() -> Result<SlurmCluster> {
        if !crate::ssh::is_root() {
            bail!("a test Slurm cluster needs root: run this #[ignore]d test as root, or leave out --include-ignored");
        }
        let dir = crate::fresh_dir("slurm");
        let path = |name: &str| dir.join(name);
        for sub in ["state", "spool"] {
            std::fs::create_dir_all(path(sub))?;
        }
        let key = path("munge.key");
        std::fs::write(
            &key,
            (0..1024).map(|i| (i * 7 + 13) as u8).collect::<Vec<_>>(),
        )?;
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o400))?;
        let node = String::from_utf8(Command::new("hostname").arg("-s").output()?.stdout)?
            .trim()
            .to_string();
        let config = path("slurm.conf");
        std::fs::write(
            &config,
            format!(
                "ClusterName=sparsecast-test\nSlurmctldHost={node}(127.0.0.1)\n\
                 SlurmctldPort={}\nSlurmdPort={}\nAuthType=auth/munge\nCredType=cred/munge\n\
                 AuthInfo=socket={sock}\nSlurmUser=root\nSlurmdUser=root\n\
                 StateSaveLocation={state}\nSlurmdSpoolDir={spool}\n\
                 SlurmctldPidFile={d}/slurmctld.pid\nSlurmdPidFile={d}/slurmd.pid\n\
                 SlurmctldLogFile={d}/slurmctld.log\nSlurmdLogFile={d}/slurmd.log\n\
                 ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\n\
                 SelectType=select/cons_tres\nSelectTypeParameters=CR_Core\n\
                 SchedulerType=sched/builtin\nReturnToService=2\nMpiDefault=none\n\
                 JobAcctGatherType=jobacct_gather/none\n\
                 # More CPUs than the machine has, so that a job of several ranks fits.\n\
                 SlurmdParameters=config_overrides\n\
                 NodeName={node} NodeAddr=127.0.0.1 CPUs=8 State=UNKNOWN\n\
                 PartitionName=test Nodes={node} Default=YES MaxTime=INFINITE State=UP\n",
                free_port(),
                free_port(),
                sock = path("munge.socket").display(),
                state = path("state").display(),
                spool = path("spool").display(),
                d = dir.display(),
            ),
        )?;
        let mut cluster = SlurmCluster {
            daemons: Vec::new(),
            dir: dir.clone(),
            config: config.clone(),
        };
        let spawn = |program: &str, args: Vec<String>, log: &str| -> Result<Child> {
            Command::new("timeout")
                .args(["-k", "5", "600", program])
                .args(args)
                .env("SLURM_CONF", &config)
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(std::fs::File::create(path(log))?)
                .process_group(0)
                .spawn()
                .with_context(|| format!("starting {program} (Debian's munge, slurmctld, slurmd)"))
        };
        cluster.daemons.push(spawn(
            "munged",
            vec![
                "--foreground".into(),
                "--force".into(),
                format!("--socket={}", path("munge.socket").display()),
                format!("--key-file={}", key.display()),
                format!("--log-file={}", path("munged.log").display()),
                format!("--pid-file={}", path("munged.pid").display()),
                format!("--seed-file={}", path("munged.seed").display()),
            ],
            "munged.err",
        )?);
        let config_arg = || vec!["-D".to_string(), "-f".into(), config.display().to_string()];
        let mut ctld_args = config_arg();
        ctld_args.push("-i".into());
        cluster
            .daemons
            .push(spawn("slurmctld", ctld_args, "slurmctld.err")?);
        cluster
            .daemons
            .push(spawn("slurmd", config_arg(), "slurmd.err")?);
        cluster.wait_until_idle()?;
        Ok(cluster)
    }

    /// Until `sinfo` reports the node idle: ready for jobs.
    fn wait_until_idle(&self) -> Result<()> {
        let start = Instant::now();
        loop {
            let out = Command::new("sinfo")
                .args(["-h", "-o", "%T"])
                .env("SLURM_CONF", &self.config)
                .stderr(Stdio::null())
                .output()?;
            if String::from_utf8_lossy(&out.stdout).trim() == "idle" {
                return Ok(());
            }
            if start.elapsed() > Duration::from_secs(30) {
                bail!(
                    "the test Slurm node was not idle within 30 s; slurmctld log:\n{}",
                    std::fs::read_to_string(self.dir.join("slurmctld.log")).unwrap_or_default()
                );
            }
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    /// Jobs Slurm still lists.
    pub fn queue(&self) -> String {
        let out = Command::new("squeue")
            .arg("-h")
            .env("SLURM_CONF", &self.config)
            .output()
            .expect("squeue");
        String::from_utf8_lossy(&out.stdout).into_owned()
    }
}

impl Drop for SlurmCluster {
    fn drop(&mut self) {
        for daemon in self.daemons.iter_mut().rev() {
            crate::kill_group(daemon);
        }
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}
