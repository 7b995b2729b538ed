//! The relay: rank 0 of the MPI job. It collects the render ranks' pixels
//! over MPI and serves them to viewers over TCP.
//!
//! Two worlds meet here, and they are kept apart on purpose:
//! - [`cluster_loop`] runs on the thread that started MPI and makes every MPI
//!   call (blocking or not); it never touches a socket.
//! - [`server`] and [`client`] run on a tokio runtime on other threads and
//!   never call MPI.
//!
//! They share only the [`frame_store::FrameStore`] (the current epoch's pixels,
//! behind a mutex held for a memcpy at most) and a channel of requests from
//! clients to the cluster loop. This crate does not own the wire format
//! (`protocol`) or rendering (`render-node`).

pub mod auth;
pub mod client;
pub mod cluster_loop;
pub mod frame_store;
pub mod server;

/// What a client asks of the MPI side (rarely: its size does not matter).
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
pub enum ToCluster {
    /// A new view, with a new rendering or (`None`) the current one.
    ViewChange {
        view: protocol::View,
        rendering: Option<protocol::Rendering>,
    },
    Shutdown,
}
