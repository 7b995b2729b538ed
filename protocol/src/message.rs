//! The messages. Control messages are JSON (rare, small, easy to debug);
//! pixel batches are raw bytes, because they are nearly all of the traffic.

use serde::{Deserialize, Serialize};

/// The camera: the eye looks at `target`; `up` fixes the roll. A pinhole
/// camera by default, with `vertical_fov_deg` the full vertical field of
/// view in degrees; orthographic when `orthographic_height` is set, the
/// image then spanning that many world units vertically (rays parallel to
/// the viewing direction, starting on the plane through the eye).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    pub eye: [f64; 3],
    pub target: [f64; 3],
    pub up: [f64; 3],
    pub vertical_fov_deg: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orthographic_height: Option<f64>,
}

/// How a frame's pixels travel. `Rgba8` (the default) is the display;
/// `Rgba8Float` adds the renderer's float pixel, what its EXR output holds
/// (colours for volume and iso modes, the raw value for X-ray and MIP), so
/// that a viewer can save an exact EXR. `Value` sends what a viewer can map
/// itself: an X-ray or MIP pixel's value as a little-endian f32, which the
/// viewer turns into colour with the exposure and colour map it shows
/// ([`crate::rendering::Shading::value_rgba8`]), so a change of either needs
/// no new frame; volume and iso pixels, which have no value to map, are
/// their RGBA8 display bytes. The display is the same in every format, so
/// the image on screen does not depend on it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PixelFormat {
    #[default]
    Rgba8,
    Rgba8Float,
    Value,
}

impl PixelFormat {
    /// RGBA8, then for `Rgba8Float` four little-endian f32; `Value`: one
    /// f32 or RGBA8.
    pub const fn bytes_per_pixel(self) -> usize {
        match self {
            PixelFormat::Rgba8 | PixelFormat::Value => 4,
            PixelFormat::Rgba8Float => 20,
        }
    }

    /// Whether pixels of this format in a frame shaded with `shading` are
    /// values the viewer maps (`Value`, X-ray or MIP), not display bytes.
    pub fn carries_values(self, shading: &crate::rendering::Shading) -> bool {
        self == PixelFormat::Value && !shading.is_composite()
    }

    pub fn is_rgba8(&self) -> bool {
        *self == PixelFormat::Rgba8
    }

    /// Appends one pixel: its display bytes and, if this format has them,
    /// its float channels. (A `Value` pixel that [`Self::carries_values`]
    /// is its value's bytes instead, which the caller writes.)
    pub fn push(self, display: [u8; 4], float: [f32; 4], out: &mut Vec<u8>) {
        out.extend_from_slice(&display);
        if self == PixelFormat::Rgba8Float {
            for channel in float {
                out.extend_from_slice(&channel.to_le_bytes());
            }
        }
    }

    /// Splits one pixel's bytes (`bytes_per_pixel` of them) into display
    /// and float channels (zero for `Rgba8`; for `Value` the four bytes are
    /// the "display", which [`Self::carries_values`] says how to read).
    pub fn split(self, pixel: &[u8]) -> ([u8; 4], [f32; 4]) {
        let display = [pixel[0], pixel[1], pixel[2], pixel[3]];
        let float = match self {
            PixelFormat::Rgba8 | PixelFormat::Value => [0.0; 4],
            PixelFormat::Rgba8Float => std::array::from_fn(|c| {
                f32::from_le_bytes(pixel[4 + 4 * c..8 + 4 * c].try_into().unwrap())
            }),
        };
        (display, float)
    }
}

/// Where a frame is seen from, its size and pixel format; with its
/// [`crate::Rendering`], everything that determines the frame: a change of
/// either is a new epoch.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct View {
    pub camera: Camera,
    pub width: u32,
    pub height: u32,
    #[serde(default, skip_serializing_if = "PixelFormat::is_rgba8")]
    pub pixel_format: PixelFormat,
}

impl View {
    /// Largest image the relay accepts: 16384 x 16384.
    pub const MAX_SIDE: u32 = 16384;

    pub fn pixels(&self) -> u64 {
        self.width as u64 * self.height as u64
    }

    /// Why this view cannot be rendered, if it cannot: an empty or
    /// oversize image, a lens that is not one, or a camera without a sound
    /// frame ([`crate::camera::CameraFrame`], which the ranks' rays are
    /// built from).
    pub fn validate(&self) -> Result<(), String> {
        self.camera_frame().map(|_| ())
    }

    /// The checks of [`View::validate`] that come before the camera frame.
    pub(crate) fn validate_image_and_lens(&self) -> Result<(), String> {
        if self.width == 0 || self.height == 0 {
            return Err(format!(
                "image size {}x{} is empty",
                self.width, self.height
            ));
        }
        if self.width > Self::MAX_SIDE || self.height > Self::MAX_SIDE {
            return Err(format!(
                "image size {}x{} exceeds the limit {}x{}",
                self.width,
                self.height,
                Self::MAX_SIDE,
                Self::MAX_SIDE
            ));
        }
        let c = &self.camera;
        if let Some(height) = c.orthographic_height {
            if !(height > 0.0 && height.is_finite()) {
                return Err(format!(
                    "orthographic height {height} is not a positive number of world units"
                ));
            }
        }
        if !(c.vertical_fov_deg > 0.0 && c.vertical_fov_deg < 180.0) {
            return Err(format!(
                "vertical field of view {} is not in (0, 180) degrees",
                c.vertical_fov_deg
            ));
        }
        Ok(())
    }
}

/// Client to relay, first frame after the magic.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    pub protocol_version: u32,
    pub token: String,
    pub client: String,
}

/// Relay to client: the handshake succeeded.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Welcome {
    pub protocol_version: u32,
    pub relay_version: String,
    pub render_ranks: u32,
    /// What is being rendered, as the first render rank built it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dataset: Option<DatasetFacts>,
}

/// The facts a viewer shows about the dataset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DatasetFacts {
    /// The scene's one-line description (function or file).
    pub description: String,
    /// SG++'s name of the basis: `linear`, `linearBoundary`, `modlinear`.
    pub basis: String,
    /// `regular` or `adaptive`.
    pub storage: String,
    /// The finest level of any point (one-dimensional level sum).
    pub level: u32,
    pub points: u64,
    /// Smallest and largest value at the grid points (0 if not finite).
    pub value_range: [f64; 2],
    /// How the interpolant's values are distributed over the unit cube:
    /// counts of [`HISTOGRAM_SAMPLES`] samples on a uniform lattice, in
    /// equal bins over `value_range` (values beyond it count in the end
    /// bins). What the viewer draws its transfer function over.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub histogram: Vec<u64>,
    /// Where the data's unit cube lies in the world (what the viewer draws
    /// the box outline of).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world_box: Option<crate::scene_file::WorldBox>,
    /// The data as the render ranks resolved them (a grid file's path made
    /// absolute): what a saved view names so that it renders the same.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<crate::scene_file::DataSource>,
    /// The data's axes: 3, or up to [`crate::rendering::reduction::MAX_AXES`]
    /// for a grid that a [`crate::Reduction`] turns into the volume (the
    /// other facts are of the volume the scene's reduction gives).
    #[serde(default = "three", skip_serializing_if = "is_three")]
    pub dimensions: u32,
    /// Of data of more than three axes, the points of its grid (`points`
    /// and `level` are of the 3D volume).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grid_points: Option<u64>,
    /// What the data's defaults give each mode: what the viewer switches
    /// to on a mode change, unless the user set that mode's own.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fitted: Option<Fitted>,
    /// What the world's x, y and z point to, for data placed in an
    /// anatomical space: `"RAS"` (right, anterior, superior; a NIfTI or
    /// NRRD volume is read into it). Absent: plain x, y and z.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axes: Option<String>,
}

/// See [`DatasetFacts::fitted`]: each mode's settings as the data's
/// defaults make them (render-node's `scene::defaults`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Fitted {
    /// `k` in X-ray's grey level `1 - exp(-k v)` (it integrates over a
    /// chord)...
    pub xray_exposure: f64,
    /// ... and in MIP's (it does not).
    pub mip_exposure: f64,
    /// Volume mode's transfer function (two-sided for data of both signs).
    #[serde(default)]
    pub transfer: Vec<crate::rendering::ControlPoint>,
    /// Iso mode's surfaces: at Otsu's threshold of the values, or at plus
    /// and minus that of |value| for data of both signs.
    #[serde(default)]
    pub isosurfaces: Vec<crate::rendering::IsoSurface>,
}

fn three() -> u32 {
    3
}

impl Default for DatasetFacts {
    /// Nothing known, of three axes.
    fn default() -> Self {
        Self {
            description: String::new(),
            basis: String::new(),
            storage: String::new(),
            level: 0,
            points: 0,
            value_range: [0.0; 2],
            histogram: Vec::new(),
            world_box: None,
            source: None,
            dimensions: 3,
            grid_points: None,
            fitted: None,
            axes: None,
        }
    }
}

fn is_three(dimensions: &u32) -> bool {
    *dimensions == 3
}

/// The histogram's lattice: the cell centres of a 32³ lattice over the unit
/// cube (never on a grid plane, where sparse-grid points crowd).
pub const HISTOGRAM_SIDE: usize = 32;

/// The histogram's samples: every cell centre of the lattice.
pub const HISTOGRAM_SAMPLES: usize = HISTOGRAM_SIDE * HISTOGRAM_SIDE * HISTOGRAM_SIDE;

/// The histogram's bins.
pub const HISTOGRAM_BINS: usize = 64;

/// Client to relay: render this view instead (starts a new epoch for all),
/// with this rendering, or the current one if `None`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ViewChange {
    pub view: View,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rendering: Option<crate::Rendering>,
}

/// Relay to client: from now on every pixel belongs to `epoch`, rendered
/// with `view` and `rendering` by `render_ranks` ranks under `selector`
/// (see [`crate::order`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameStart {
    pub epoch: u64,
    pub view: View,
    pub rendering: crate::Rendering,
    pub render_ranks: u32,
    pub selector: crate::order::Selector,
}

/// Consecutive rays of one rank: its rays in slots
/// `first_slot .. first_slot + count`, in `format`. Positions are implied by
/// the order and the assignment, so an RGBA8 pixel costs 4 bytes plus the
/// header share.
#[derive(Clone, Debug, PartialEq)]
pub struct PixelBatch {
    pub epoch: u64,
    pub rank: u32,
    pub first_slot: u32,
    pub format: PixelFormat,
    /// `format.bytes_per_pixel()` bytes per ray.
    pub rgba: Vec<u8>,
}

impl PixelBatch {
    pub fn count(&self) -> u32 {
        (self.rgba.len() / self.format.bytes_per_pixel()) as u32
    }
}

/// Relay to client, at most every 250 ms per client and once when every
/// pixel is out: how far the frame is.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    pub epoch: u64,
    /// Pixels sent to this client so far.
    pub done: u64,
    pub total: u64,
    /// Rays each render rank has delivered to the relay (index r: rank
    /// r + 1): the live load balance. Each rank's share is known from the
    /// order (`Slots::rays_of`).
    pub rank_done: Vec<u64>,
    /// Rays the ranks delivered per second, from the frame's first batch
    /// (to its last, once complete).
    pub rays_per_second: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameDone {
    pub epoch: u64,
    pub pixels: u64,
    pub elapsed_ms: u64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorCode {
    BadMagic,
    Malformed,
    VersionMismatch,
    BadToken,
    HandshakeTimeout,
    BadView,
    /// The relay is at its limit of viewers (or of connections still in
    /// their handshake): try again later.
    Busy,
    Unexpected,
}

/// Sent before the relay closes a connection, or to refuse one request.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorMessage {
    pub code: ErrorCode,
    pub message: String,
}

impl ErrorMessage {
    /// Longest `message` a relay sends, in bytes.
    pub const MAX_LEN: usize = 1024;

    /// An error whose message is cut to [`ErrorMessage::MAX_LEN`]: a
    /// refusal that quotes a peer's input stays small whatever it quoted.
    pub fn new(code: ErrorCode, message: &str) -> Self {
        Self {
            code,
            message: crate::frame::truncated(message, Self::MAX_LEN),
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum Message {
    Hello(Hello),
    Welcome(Welcome),
    ViewChange(ViewChange),
    FrameStart(FrameStart),
    Pixels(PixelBatch),
    Progress(Progress),
    FrameDone(FrameDone),
    Error(ErrorMessage),
}

impl Message {
    /// The message's name, for errors and logs (never its contents, which
    /// may be huge).
    pub fn kind_name(&self) -> &'static str {
        match self {
            Message::Hello(_) => "hello",
            Message::Welcome(_) => "welcome",
            Message::ViewChange(_) => "view change",
            Message::FrameStart(_) => "frame start",
            Message::Pixels(_) => "pixels",
            Message::Progress(_) => "progress",
            Message::FrameDone(_) => "frame done",
            Message::Error(_) => "error",
        }
    }
}
