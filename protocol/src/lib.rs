//! The contract shared by the three programs of sparsecast: what the render
//! ranks, the relay and the viewer say to each other, and in which order the
//! pixels of a frame are rendered.
//!
//! This crate owns:
//! - [`order`]: the coarse-to-fine total order of a frame's pixels and the
//!   implicit assignment of rays to ranks (the paper's slots). Anyone who knows
//!   the image size, the rank count and the selector can compute any rank's
//!   sequence, which is why a pixel batch need not carry pixel positions.
//!   The default selector is resolved per size and rank count from fixed
//!   synthetic cost maps (`order::prior`), the same way by every party.
//! - [`message`] and [`frame`]: the messages and their length-prefixed byte
//!   encoding (documented in `PROTOCOL.md` beside this crate).
//! - [`camera`]: the camera frame a view's rays are built from, and the
//!   checks that make a view one every rank can render.
//! - [`rendering`]: how a frame is shaded (mode, transfer function,
//!   iso-surfaces, tolerances) as data, and the checks that keep a bad
//!   setting from reaching a render rank.
//! - [`scene_file`]: the scene file's format (TOML in practice), which
//!   the renderer and the relay read and the viewer writes and reads.
//! - [`small_file`]: reading the small files named on a command line
//!   (scenes, views, tokens): regular files only, within a size bound.
//! - [`connection`] (feature `tokio`): reading and writing frames on a stream.
//! - [`relay_checks`]: what a viewer checks of every message a relay sends
//!   before it allocates or indexes by it.
//! - [`assemble`]: turning pixel batches back into an image, and
//!   [`preview`]: filling the pixels not yet received; `image_file`
//!   (feature `files`): writing frames as PNG and OpenEXR.
//!
//! It does not own any transport policy (that is the relay's), MPI (the
//! `cluster` crate's) or rendering. It must build on a workstation without MPI.

pub mod assemble;
pub mod camera;
#[cfg(feature = "tokio")]
pub mod connection;
pub mod frame;
#[cfg(feature = "files")]
pub mod image_file;
pub mod message;
pub mod order;
pub mod preview;
pub mod relay_checks;
pub mod rendering;
pub mod scene_file;
pub mod small_file;

pub use frame::{decode_body, encode_body, encode_frame, ProtocolError, MAGIC, MAX_FRAME_LEN};
pub use message::*;
pub use rendering::{Reduction, Rendering};

/// Bumped on every incompatible change of the wire format.
pub const PROTOCOL_VERSION: u32 = 11;
