//! Render ranks: the camera, ray casting through a sparse grid, the built-in
//! scene, and the loop a render rank runs inside the MPI job.
//!
//! This crate owns turning a scene and a view into pixel colours, and the
//! order in which one rank produces them (taken from `protocol::order`). It
//! does not own the sparse-grid numerics (`sparse-grid`), the MPI message
//! contract (`cluster`) or anything about viewers and TCP (`relay`).

pub mod accuracy_report;
pub mod balance_report;
pub mod camera;
pub mod model;
pub mod order_report;
pub mod preview_report;
pub mod rank;
pub mod reference;
pub mod render;
pub mod scene;
pub mod shading;
