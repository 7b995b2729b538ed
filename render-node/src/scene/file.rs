//! A scene file as written: the format is `protocol::scene_file`'s, shared
//! with the relay and the viewer (which writes it: "Save view"). Besides
//! the data (`dataset`, or `function` and `level`), every field may be
//! left out and is then taken from the data ([`super::defaults`]). The
//! completed [`super::Scene`] is what renders.

pub use protocol::scene_file::SceneFile;
