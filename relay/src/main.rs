//! `relay`: rank 0 of a sparsecast MPI job. Start it as
//! `mpirun -n 1 relay [options] : -n N render-node`.

use anyhow::{bail, Context, Result};
use clap::Parser;
use relay::{auth, cluster_loop, frame_store::FrameStore, server};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

#[derive(Parser, Debug)]
#[command(
    version,
    about = "The relay rank of a sparsecast MPI job: collects pixels, serves viewers over TCP"
)]
struct Args {
    /// Address to listen on. Port 0 picks a free port (see the endpoint file).
    #[arg(long, default_value = "127.0.0.1:0")]
    listen: SocketAddr,
    /// Listen on a Unix socket at this path instead (mode 0600), e.g. for
    /// `ssh -L PORT:/path/to/socket`.
    #[arg(long, conflicts_with = "listen")]
    listen_unix: Option<PathBuf>,
    /// Allow a non-loopback --listen address (exposes the relay to the network).
    #[arg(long)]
    allow_remote: bool,
    /// Where to write `endpoint` (the address), `token` and `relay.pid`
    /// (all mode 0600; `endpoint` is written last, once the relay listens).
    /// Default: $XDG_RUNTIME_DIR/sparsecast, else /tmp/sparsecast-$USER.
    #[arg(long)]
    state_dir: Option<PathBuf>,
    /// Scene file (TOML, see scenes/); default: the built-in scene.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Most viewers served at once.
    #[arg(long, default_value_t = 64)]
    max_clients: usize,
    /// Seconds a new connection has to authenticate.
    #[arg(long, default_value_t = 5.0)]
    handshake_timeout: f64,
}

fn default_state_dir() -> PathBuf {
    match std::env::var_os("XDG_RUNTIME_DIR") {
        Some(dir) => PathBuf::from(dir).join("sparsecast"),
        None => std::env::temp_dir().join(format!(
            "sparsecast-{}",
            std::env::var("USER").unwrap_or_else(|_| "user".into())
        )),
    }
}

fn check(args: &Args) -> Result<()> {
    if !args.listen.ip().is_loopback() && !args.allow_remote {
        bail!("--listen {} is not a loopback address; pass --allow-remote to expose the relay to the network", args.listen);
    }
    if !(args.handshake_timeout > 0.0 && args.handshake_timeout <= 3600.0) {
        bail!(
            "--handshake-timeout must be in (0, 3600] seconds, got {}",
            args.handshake_timeout
        );
    }
    if args.max_clients == 0 {
        bail!("--max-clients must be at least 1");
    }
    Ok(())
}

fn main() {
    use std::io::IsTerminal;
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(false)
        .init();
    let args = Args::parse();
    if let Err(error) = check(&args) {
        eprintln!("relay: {error:#}");
        std::process::exit(2);
    }
    let job = match cluster::start("relay") {
        Ok(job) => job,
        Err(error) => {
            eprintln!("relay: {error:#}");
            std::process::exit(1);
        }
    };
    let result = run(&job, args);
    cluster::abort_on_error(result, "relay");
}

fn run(job: &cluster::Job, args: Args) -> Result<()> {
    if job.rank != cluster::RELAY_RANK {
        bail!("the relay must be rank 0: start it first, as in `mpirun -n 1 relay : -n N render-node`");
    }
    if job.size < 2 {
        bail!("no render ranks: start them with the relay, as in `mpirun -n 1 relay : -n 3 render-node`");
    }
    let scene = match &args.scene {
        Some(path) => {
            std::fs::read(path).with_context(|| format!("reading scene {}", path.display()))?
        }
        None => Vec::new(),
    };
    job.broadcast_bytes(scene);
    let info = job.wait_for_scene_info()?;
    let store = Arc::new(FrameStore::new(
        0,
        info.view,
        info.rendering.clone(),
        job.render_ranks(),
    ));

    let state_dir = args.state_dir.clone().unwrap_or_else(default_state_dir);
    create_private_dir(&state_dir)?;
    let token = auth::new_token()?;
    let token_file = state_dir.join("token");
    auth::write_private_file(&token_file, &token)?;

    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .thread_name("relay-io")
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let listener = match &args.listen_unix {
        Some(path) => {
            let _guard = runtime.enter();
            server::Listener::bind_unix(path.clone())
                .with_context(|| format!("binding Unix socket {}", path.display()))?
        }
        None => {
            let listener = runtime
                .block_on(tokio::net::TcpListener::bind(args.listen))
                .with_context(|| format!("binding {}", args.listen))?;
            if !listener.local_addr()?.ip().is_loopback() {
                tracing::warn!(
                    "listening on non-loopback address {}: reachable from the network",
                    args.listen
                );
            }
            server::Listener::Tcp(listener)
        }
    };
    let address = listener.endpoint()?;
    auth::write_private_file(
        &state_dir.join("relay.pid"),
        &format!("{}\n", std::process::id()),
    )?;
    auth::write_private_file(&state_dir.join("endpoint"), &format!("{address}\n"))?;
    println!(
        "sparsecast relay: {} render ranks, scene: {}",
        job.render_ranks(),
        info.dataset.description
    );
    println!("sparsecast relay: listening on {address}");
    println!(
        "sparsecast relay: token {token} (also in {})",
        token_file.display()
    );

    let (to_cluster, requests) = std::sync::mpsc::channel();
    let config = server::ServerConfig {
        dataset: info.dataset.clone(),
        token,
        max_clients: args.max_clients,
        handshake_timeout: Duration::from_secs_f64(args.handshake_timeout),
    };
    let shared = Arc::new(server::Shared::new(config, store.clone(), to_cluster));
    runtime.spawn(async move {
        if let Err(error) = server::serve(listener, shared.clone()).await {
            tracing::error!("server failed: {error}");
            let _ = shared.to_cluster.send(relay::ToCluster::Shutdown);
        }
    });
    cluster_loop::run(job, &store, requests, 0)?;
    runtime.shutdown_timeout(Duration::from_secs(1));
    println!("sparsecast relay: stopped");
    Ok(())
}

fn create_private_dir(dir: &std::path::Path) -> Result<()> {
    use std::os::unix::fs::{DirBuilderExt, PermissionsExt};
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)
        .with_context(|| format!("creating state directory {}", dir.display()))?;
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))
        .with_context(|| format!("making {} private", dir.display()))
}
