//! `relay`: rank 0 of a sparsecast MPI job. Start it as
//! `mpirun -n 1 relay [options] : -n N render-node`.

use anyhow::{bail, Context, Result};
use clap::Parser;
use relay::requests::Requests;
use relay::{auth, cluster_loop, frame_store::FrameStore, server};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

/// `println!` that never fails: a closed standard output (`relay | head`)
/// must not end the job. (SIGPIPE stays ignored: the relay writes sockets.)
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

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
    /// A grid file to render instead of the scene's data, with the scene's
    /// view and shading (or, without --scene, everything taken from the
    /// data). A relative path is relative to the working directory.
    #[arg(long)]
    dataset: Option<PathBuf>,
    /// Most viewers served at once (authenticated connections).
    #[arg(long, default_value_t = 64)]
    max_clients: usize,
    /// Most connections still in their handshake at once; beyond it the
    /// oldest is closed. They never hold a viewer's place.
    #[arg(long, default_value_t = 32)]
    max_handshakes: usize,
    /// Most connections in their handshake from one peer address (on
    /// loopback, every local user is one peer).
    #[arg(long, default_value_t = 16)]
    max_handshakes_per_peer: usize,
    /// Seconds a new connection has to authenticate.
    #[arg(long, default_value_t = 5.0)]
    handshake_timeout: f64,
    /// Largest frame in pixels. The relay holds a frame's pixels (4 bytes
    /// each, 20 with floats: 64 MiB or 320 MiB at the default 4096²), and
    /// the first frame of a new size resolves its order, about 35 bytes a
    /// pixel for some seconds (0.6 GB at 4096²); each render rank keeps
    /// the order, 4 bytes a pixel.
    #[arg(long, default_value_t = 4096 * 4096)]
    max_pixels: u64,
    /// Most samples one sampled ray may take (its longest chord through
    /// the data over the shading step); a rendering with a finer step is
    /// refused by name.
    #[arg(long, default_value_t = 65536)]
    max_ray_samples: u64,
    /// Most samples one frame may take (pixels x samples per ray): about
    /// 5 minutes of 2 cores at the default.
    #[arg(long, default_value_t = 5_000_000_000)]
    max_frame_samples: u64,
    /// Test hook: panic in the connection task of the first client, off
    /// the MPI thread (the job must still end at once).
    #[arg(long, hide = true)]
    panic_on_connect: bool,
    /// Also print the token on standard output (by default it is only in
    /// the 0600 token file, out of job logs).
    #[arg(long)]
    print_token: bool,
    /// End the job cleanly when standard input ends, and then remove the
    /// state directory. The program that starts the job (`viewer --open`,
    /// demo.sh) holds the only writing end of a pipe to mpirun, which
    /// forwards its standard input to rank 0: however the owner ends
    /// (a crash, SIGKILL), the job ends with it and leaves no token behind.
    #[arg(long)]
    watch_stdin: bool,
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
    let at_least_one = [
        ("--max-clients", args.max_clients as u64),
        ("--max-handshakes", args.max_handshakes as u64),
        (
            "--max-handshakes-per-peer",
            args.max_handshakes_per_peer as u64,
        ),
        ("--max-pixels", args.max_pixels),
        ("--max-ray-samples", args.max_ray_samples),
        ("--max-frame-samples", args.max_frame_samples),
    ];
    for (flag, value) in at_least_one {
        if value == 0 {
            bail!("{flag} must be at least 1");
        }
    }
    let most_pixels = protocol::View::MAX_SIDE as u64 * protocol::View::MAX_SIDE as u64;
    if args.max_pixels > most_pixels {
        bail!(
            "--max-pixels {} is over the protocol's largest image, {most_pixels} pixels",
            args.max_pixels
        );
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
    let orphaned = match run(&job, args) {
        Ok(orphaned) => orphaned,
        Err(error) => {
            cluster::abort_on_error(Err(error), "relay");
            None
        }
    };
    // After MPI_Finalize: no rank uses the folder any more.
    drop(job);
    if let Some(dir) = orphaned {
        if let Err(error) = std::fs::remove_dir_all(&dir) {
            eprintln!(
                "relay: removing the state directory {}: {error}",
                dir.display()
            );
        }
    }
}

/// Completes once standard input has ended (or failed): read on a thread
/// of its own, as tokio reads it anyway.
fn stdin_ended() -> Result<tokio::sync::oneshot::Receiver<()>> {
    let (ended, receiver) = tokio::sync::oneshot::channel();
    std::thread::Builder::new()
        .name("relay-owner".into())
        .spawn(move || {
            let _ = std::io::copy(&mut std::io::stdin().lock(), &mut std::io::sink());
            let _ = ended.send(());
        })
        .context("starting the thread that watches standard input")?;
    Ok(receiver)
}

/// Runs the job until it stops; the state directory to remove once MPI
/// has finalized, when the job's owner is gone (`--watch-stdin`).
fn run(job: &cluster::Job, args: Args) -> Result<Option<PathBuf>> {
    if job.rank != cluster::RELAY_RANK {
        bail!("the relay must be rank 0: start it first, as in `mpirun -n 1 relay : -n N render-node`");
    }
    if job.size < 2 {
        bail!("no render ranks: start them with the relay, as in `mpirun -n 1 relay : -n 3 render-node`");
    }
    let mut scene = match &args.scene {
        Some(path) => cluster::SceneSource::read(path)?,
        None => cluster::SceneSource::default(),
    };
    if let Some(dataset) = &args.dataset {
        scene.dataset = Some(
            std::path::absolute(dataset)
                .with_context(|| format!("resolving --dataset {}", dataset.display()))?,
        );
    }
    job.broadcast_scene(&scene)?;
    let info = job.wait_for_scene_info()?;
    let budget = relay::budget::FrameBudget {
        max_pixels: args.max_pixels,
        max_ray_samples: args.max_ray_samples,
        max_frame_samples: args.max_frame_samples,
        world_diagonal: world_diagonal(info.world_box),
    };
    // The scene is the job owner's own choice: rendered, but said.
    if let Err(why) = budget.check(&info.view, &info.rendering) {
        tracing::warn!("the scene's first frame is over the budget viewers get: {why}");
    }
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
    say!(
        "sparsecast relay: {} render ranks, scene: {}",
        job.render_ranks(),
        info.dataset.description
    );
    say!("sparsecast relay: listening on {address}");
    match args.print_token {
        true => say!(
            "sparsecast relay: token {token} (also in {})",
            token_file.display()
        ),
        false => say!("sparsecast relay: token in {}", token_file.display()),
    }

    let requests = Arc::new(Requests::new(info.rendering.clone()));
    let config = server::ServerConfig {
        dataset: info.dataset.clone(),
        token,
        max_clients: args.max_clients,
        handshakes: relay::handshakes::HandshakeLimits {
            total: args.max_handshakes,
            per_peer: args.max_handshakes_per_peer,
        },
        handshake_timeout: Duration::from_secs_f64(args.handshake_timeout),
        budget,
        panic_on_connect: args.panic_on_connect,
    };
    let shared = Arc::new(server::Shared::new(config, store.clone(), requests.clone()));
    let owner = match args.watch_stdin {
        true => Some(stdin_ended()?),
        false => None,
    };
    // Set before the server asks the cluster loop to stop.
    let orphaned = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let owner_gone = {
        let orphaned = orphaned.clone();
        async move {
            match owner {
                Some(ended) => {
                    let _ = ended.await;
                }
                None => std::future::pending().await,
            }
            orphaned.store(true, std::sync::atomic::Ordering::SeqCst);
        }
    };
    runtime.spawn(async move {
        if let Err(error) = server::serve(listener, shared.clone(), owner_gone).await {
            tracing::error!("server failed: {error}");
            shared.requests.shutdown();
        }
    });
    cluster_loop::run(job, &store, &requests, 0)?;
    runtime.shutdown_timeout(Duration::from_secs(1));
    say!("sparsecast relay: stopped");
    let orphaned = orphaned.load(std::sync::atomic::Ordering::SeqCst);
    Ok(orphaned.then_some(state_dir))
}

/// The longest chord of any ray through the world box.
fn world_diagonal([min, max]: [[f64; 3]; 2]) -> f64 {
    let squares: f64 = (0..3).map(|j| (max[j] - min[j]).powi(2)).sum();
    squares.sqrt()
}

/// Makes `dir` (and its parents) if needed, and makes sure it is ours and
/// private. A directory that exists and belongs to someone else is refused
/// rather than taken over: its owner could swap `endpoint` or `relay.pid`
/// under us.
fn create_private_dir(dir: &std::path::Path) -> Result<()> {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)
        .with_context(|| format!("creating state directory {}", dir.display()))?;
    // Not followed: a symbolic link here could point anywhere.
    let metadata = std::fs::symlink_metadata(dir)
        .with_context(|| format!("reading state directory {}", dir.display()))?;
    if !metadata.is_dir() {
        bail!(
            "state directory {} is not a directory (a symbolic link?): choose another with --state-dir",
            dir.display()
        );
    }
    // SAFETY: geteuid has no preconditions and cannot fail.
    let me = unsafe { libc::geteuid() };
    if metadata.uid() != me {
        bail!(
            "state directory {} belongs to user {}, not to you (user {me}): choose another with --state-dir",
            dir.display(),
            metadata.uid()
        );
    }
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))
        .with_context(|| format!("making {} private", dir.display()))
}
