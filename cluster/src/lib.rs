//! The MPI side of sparsecast: starting a rank, what a panicking rank does,
//! and the messages between the relay rank and the render ranks.
//!
//! One MPI job holds the relay as rank 0 and the render ranks as 1..N
//! (started MPMD: `mpirun -n 1 relay : -n N render-node`). This crate owns
//! everything both binaries must agree on inside that job, so that neither
//! depends on the other. It does not own rendering, TCP or the wire format
//! to viewers (that is `protocol`; pixel batches reuse its encoding so the
//! relay can store them without translation).
//!
//! Only the thread that started MPI calls it (`Threading::Funneled`): the
//! relay keeps its async server on other threads.
//!
//! The relay never blocks sending to a render rank ([`CommandSender`]),
//! and a render rank's last message is a goodbye
//! ([`PixelSender::say_goodbye`], once its last batch is taken), which the
//! relay waits for before it finalizes: together they keep the job from
//! hanging however the ranks' sends and the relay's interleave. A render
//! rank hands its pixels to MPI without waiting for the relay
//! ([`PixelSender`]), so that it renders on meanwhile.

use anyhow::{bail, Context, Result};
use mpi::point_to_point::MatchedReceiveVec;
use mpi::traits::*;
use protocol::order::Selector;
use protocol::{PixelBatch, Rendering, View};
use serde::{Deserialize, Serialize};

mod commands;
mod in_flight;
mod pixels;
pub use commands::CommandSender;
pub use pixels::PixelSender;

/// Rank 0 of the world communicator is the relay.
pub const RELAY_RANK: i32 = 0;

mod tag {
    pub const COMMAND: i32 = 1;
    pub const SCENE_INFO: i32 = 2;
    pub const PIXELS: i32 = 3;
    pub const GOODBYE: i32 = 4;
}

/// Relay to render ranks. (One per view change: the size of its variants
/// does not matter.)
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Command {
    /// Abandon whatever is being rendered; render `view` with `rendering`
    /// (validated by the relay) as `epoch` from slot 0, rays assigned by
    /// `selector` (concrete: the relay resolved the default off its MPI
    /// thread, so a rank need not).
    Render {
        epoch: u64,
        view: View,
        rendering: Rendering,
        selector: Selector,
    },
    /// Leave the render loop and finalize MPI.
    Shutdown,
}

/// The first render rank to the relay, once, before any pixel: what the
/// scene renders first, and what it holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneInfo {
    pub view: View,
    pub rendering: Rendering,
    pub dataset: protocol::DatasetFacts,
    /// Where the data lie in the world, `[min, max]`: what the relay's
    /// frame budget measures a ray's longest chord by.
    pub world_box: [[f64; 3]; 2],
}

/// The scene file, as the relay read it, for every render rank: the text,
/// and where it came from, so that a relative dataset path is resolved
/// against the scene file's folder and errors name the file. (Sharing the
/// path, not the text, would make every rank read the file itself.)
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SceneSource {
    /// The scene file, absolute; `None` for the built-in scene.
    pub path: Option<std::path::PathBuf>,
    /// Its bytes (empty for the built-in scene).
    pub text: Vec<u8>,
    /// A grid file to render instead of the scene's data, keeping its view
    /// and shading (`relay --dataset`: data shipped by sparsecast-remote).
    #[serde(default)]
    pub dataset: Option<std::path::PathBuf>,
}

impl SceneSource {
    /// Reads `path` (made absolute against the working directory).
    pub fn read(path: &std::path::Path) -> Result<Self> {
        let text = protocol::small_file::read(path, protocol::small_file::MAX_SCENE_FILE_BYTES)
            .with_context(|| format!("reading scene {}", path.display()))?;
        let path = std::path::absolute(path)
            .with_context(|| format!("resolving scene path {}", path.display()))?;
        Ok(Self {
            path: Some(path),
            text,
            dataset: None,
        })
    }

    /// The folder a relative dataset path is relative to.
    pub fn folder(&self) -> Option<&std::path::Path> {
        self.path.as_deref().and_then(std::path::Path::parent)
    }

    /// What errors call the scene.
    pub fn name(&self) -> String {
        match (&self.path, &self.dataset) {
            (Some(path), _) => path.display().to_string(),
            (None, Some(dataset)) => format!("the scene made for {}", dataset.display()),
            (None, None) => "the built-in scene".into(),
        }
    }
}

/// Render ranks to the relay. (The scene info comes once.)
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
pub enum Report {
    SceneInfo(SceneInfo),
    Pixels {
        from: i32,
        batch: PixelBatch,
    },
    /// The rank's last message: everything it sent came before this.
    Goodbye {
        from: i32,
    },
}

/// This process's place in the job. Dropping it finalizes MPI.
pub struct Job {
    _universe: mpi::environment::Universe,
    world: mpi::topology::SimpleCommunicator,
    pub rank: i32,
    pub size: i32,
}

/// Starts MPI and makes a panic anywhere in this process abort the whole job
/// with a message, instead of hanging it (unwinding would run MPI_Finalize
/// and wait forever for the other ranks).
pub fn start(role: &'static str) -> Result<Job> {
    let (universe, _) = mpi::initialize_with_threading(mpi::Threading::Funneled)
        .context("MPI is already initialized or failed to start")?;
    let world = universe.world();
    let (rank, size) = (world.rank(), world.size());
    let default_hook = std::panic::take_hook();
    let mpi_thread = std::thread::current().id();
    std::panic::set_hook(Box::new(move |info| {
        default_hook(info);
        eprintln!(
            "sparsecast {role} (MPI rank {rank} of {size}) panicked: aborting the whole MPI job"
        );
        // MPI runs Funneled: only the thread that started it may call it.
        // On any other thread the process aborts (panic = "abort") right
        // after this hook, and mpirun ends the job when a rank dies by a
        // signal.
        if std::thread::current().id() == mpi_thread {
            mpi::topology::SimpleCommunicator::world().abort(70);
        }
    }));
    Ok(Job {
        _universe: universe,
        world,
        rank,
        size,
    })
}

/// Ends the whole job when `result` is an error: a rank that gives up alone
/// would leave the others waiting for it forever.
pub fn abort_on_error(result: Result<()>, role: &str) {
    if let Err(error) = result {
        let world = mpi::topology::SimpleCommunicator::world();
        eprintln!(
            "sparsecast {role} (MPI rank {}) failed: {error:#}; aborting the MPI job",
            world.rank()
        );
        world.abort(1);
    }
}

impl Job {
    /// Number of render ranks (all but the relay).
    pub fn render_ranks(&self) -> u32 {
        (self.size - 1) as u32
    }

    /// Rank 0 sends `bytes` to everyone; every rank returns them.
    fn broadcast_bytes(&self, bytes: Vec<u8>) -> Vec<u8> {
        let root = self.world.process_at_rank(RELAY_RANK);
        let mut len = bytes.len() as u64;
        root.broadcast_into(&mut len);
        let mut buffer = if self.rank == RELAY_RANK {
            bytes
        } else {
            vec![0u8; len as usize]
        };
        // An empty slice's dangling pointer is an invalid MPI buffer.
        if len > 0 {
            root.broadcast_into(&mut buffer[..]);
        }
        buffer
    }

    /// Rank 0 sends the scene to everyone; every rank returns it.
    pub fn broadcast_scene(&self, scene: &SceneSource) -> Result<SceneSource> {
        let bytes = match self.rank == RELAY_RANK {
            true => serde_json::to_vec(scene).expect("a scene source serializes"),
            false => Vec::new(),
        };
        let bytes = self.broadcast_bytes(bytes);
        serde_json::from_slice(&bytes).context("malformed scene from the relay")
    }

    /// The next command from the relay, if one has arrived. Never blocks.
    pub fn poll_command(&self) -> Result<Option<Command>> {
        let relay = self.world.process_at_rank(RELAY_RANK);
        let Some(probed) = relay.immediate_matched_probe_with_tag(tag::COMMAND) else {
            return Ok(None);
        };
        let (bytes, _) = probed.matched_receive_vec::<u8>();
        Ok(Some(
            serde_json::from_slice(&bytes).context("malformed command from the relay")?,
        ))
    }

    pub fn send_scene_info(&self, info: &SceneInfo) {
        let bytes = serde_json::to_vec(info).expect("scene info serializes");
        self.world
            .process_at_rank(RELAY_RANK)
            .send_with_tag(&bytes[..], tag::SCENE_INFO);
    }

    /// A render rank's last message before it finalizes MPI: the relay
    /// drains every rank until it has this, because a rank whose last batch
    /// a relay no longer takes would hang the whole job in MPI_Finalize.
    /// Sent through [`PixelSender::say_goodbye`], after that batch.
    fn say_goodbye(&self) {
        self.world
            .process_at_rank(RELAY_RANK)
            .send_with_tag(&[0u8][..], tag::GOODBYE);
    }

    /// After a goodbye said without the relay's word (a rank signalled on
    /// its own): takes, and drops, every command until the relay's
    /// shutdown, at most for `limit`, so that no send of the relay's to this
    /// rank is left pending at MPI_Finalize. Returns whether it came.
    pub fn wait_for_shutdown(&self, limit: std::time::Duration) -> Result<bool> {
        let deadline = std::time::Instant::now() + limit;
        while std::time::Instant::now() < deadline {
            match self.poll_command()? {
                Some(Command::Shutdown) => return Ok(true),
                Some(Command::Render { .. }) => {}
                None => std::thread::sleep(std::time::Duration::from_millis(1)),
            }
        }
        Ok(false)
    }

    /// The next report from any render rank, if one has arrived. Never blocks.
    pub fn poll_report(&self) -> Result<Option<Report>> {
        let Some(probed) = self.world.any_process().immediate_matched_probe() else {
            return Ok(None);
        };
        let (bytes, status) = probed.matched_receive_vec::<u8>();
        let from = status.source_rank();
        match status.tag() {
            tag::SCENE_INFO => Ok(Some(Report::SceneInfo(
                serde_json::from_slice(&bytes)
                    .with_context(|| format!("malformed scene info from rank {from}"))?,
            ))),
            tag::PIXELS => match protocol::decode_body(&bytes)? {
                protocol::Message::Pixels(batch) => Ok(Some(Report::Pixels { from, batch })),
                other => bail!("rank {from} sent {other:?} where pixels were expected"),
            },
            tag::GOODBYE => Ok(Some(Report::Goodbye { from })),
            other => bail!("rank {from} sent a message with unknown tag {other}"),
        }
    }

    /// Blocks (politely: polling with short sleeps, since OpenMPI's blocking
    /// receive spins a core) until the first render rank's scene info
    /// arrives. Other ranks' pixels may already be queued; they stay queued.
    pub fn wait_for_scene_info(&self) -> Result<SceneInfo> {
        let first_render_rank = self.world.process_at_rank(RELAY_RANK + 1);
        loop {
            if let Some(probed) =
                first_render_rank.immediate_matched_probe_with_tag(tag::SCENE_INFO)
            {
                let (bytes, _) = probed.matched_receive_vec::<u8>();
                return serde_json::from_slice(&bytes).context("malformed scene info from rank 1");
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }
}
