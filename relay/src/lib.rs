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
//! behind a mutex held for a memcpy at most) and [`requests::Requests`], one
//! coalescing slot for the newest view change (so that no client, however
//! fast it sends, grows the relay). What a client may ask is bounded in
//! [`budget`] (frame cost) and [`handshakes`] (connections not yet
//! authenticated hold no viewer slot). This crate does not own the wire
//! format (`protocol`) or rendering (`render-node`).

pub mod auth;
pub mod budget;
pub mod client;
pub mod cluster_loop;
pub mod frame_store;
pub mod handshakes;
pub mod requests;
pub mod server;
