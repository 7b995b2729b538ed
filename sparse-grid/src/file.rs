//! sparsecast's native grid file (`.sgrid`): versioned, checksummed, read
//! without trusting a byte of it.
//!
//! Layout of format version 2 ([`VERSION`]), little-endian:
//!
//! | bytes | field |
//! | --- | --- |
//! | 8 | magic `SPCGRID\x1a` (the `\x1a` catches text-mode mangling) |
//! | 4 | format version, u32 |
//! | 1 | basis: 0 = `linear`, 1 = `linearBoundary`, 2 = `modlinear` ([`Basis`]) |
//! | 1 | storage: 0 = regular grid in the compact layout, 1 = adaptive (a point set) |
//! | 1 | dimension: 3 |
//! | 1 | level (regular), finest level (adaptive) |
//! | 8 | points, u64: for a regular grid, its count for that basis and level |
//! | 1 | flags: bit 0 = a world box follows; the other bits are 0 |
//! | 48 | if flagged, the world box ([`WorldBounds`]): `min` then `max`, f64 x 3 each |
//! | ... | adaptive only: the point set, grouped by subspace and Rice coded (a few bits a point, see `point_set.rs`) |
//! | 8 x points | hierarchical surpluses, f64, in the compact layout's order or the point set's |
//! | 4 | CRC-32 (IEEE) of everything before it |
//!
//! Version 1 (still read, no longer written) has no flags and no world
//! box, and stores an adaptive point as 3 levels (u8) and 3 indices (u32):
//! 23 bytes a point with its surplus. Version 2 takes 8.58 on the
//! MNI152 adaptive grid (2.0 M points) and 10.67 on a 31 k-point one
//! (`tests/real_grid_files.rs`): 8 for the surplus, the rest the point.
//!
//! Format version 3 ([`VERSION_ND`], [`encode_nd`]) holds a grid of 2 or 4
//! to 10 dimensions ([`NdGrid`](crate::nd::NdGrid)) in version 2's layout:
//! the dimension byte says `d`, the flags are 0 (no world box: the volume's
//! box belongs to a reduction to 3D), a regular grid's surpluses are in
//! the grid's own order (subspaces by `|l|_1`, then slots, then packed
//! index) and an adaptive grid's point set has `d` slots per subspace. 3D
//! grids are always written as version 2, which the renderer reads; the
//! 3D readers ([`load_any`], [`decode_dataset`]) refuse a version-3 file by
//! name ([`FileError::NotThreeD`]) from its header alone. A version-3
//! adaptive file takes 8.32, 8.44 and 8.76 bytes a point with its surplus
//! (4, 6 and 10 dimensions, 60 k points: `file::nd::tests`); a regular one
//! 8 and 29 bytes of header and checksum.
//!
//! An adaptive file's points must be valid in the basis, distinct and
//! closed under hierarchical parents ([`AdaptiveGrid::from_points`]).
//!
//! Reading checks the header before allocating anything, and the file's
//! length against what the header implies (exactly, or for a version-2
//! point set at least 8 bytes a point) before reading on, so a corrupt or
//! hostile file costs at most memory in proportion to its length.

mod nd;
mod point_set;
mod sniff;

pub use nd::{decode_nd, dimension_of, encode_nd, load_nd, save_nd};

pub use sniff::{advice, kind_of, kind_of_file, FileKind, SNIFF_LEN};

pub use point_set::PointSetError;

use crate::nd::{regular_point_count, NdError, MAX_DIM};
use crate::regular::{GridPoint, RegularGrid, DIM, MAX_LEVEL};
use crate::{AdaptiveError, AdaptiveGrid, Basis, Grid};
use std::io::{Read, Write};
use std::path::Path;

pub const MAGIC: [u8; 8] = *b"SPCGRID\x1a";
/// The version written for 3D grids; versions 1 and 2 are read.
pub const VERSION: u32 = 2;
/// The version written for grids of 2 and 4 to 10 dimensions
/// ([`encode_nd`]): version 2's layout with the dimension in its header.
pub const VERSION_ND: u32 = 3;
/// Version 1's header: magic to point count.
const HEADER_LEN_V1: usize = 24;
/// Version 2's fixed header: version 1's and the flags byte.
const HEADER_LEN: usize = HEADER_LEN_V1 + 1;
const WORLD_LEN: usize = 48;
/// Flags bit 0: a world box follows the header.
const HAS_WORLD: u8 = 1;

/// Where the grid's unit cube lies in the world (the data's physical
/// units, e.g. millimetres for a scanned volume): an axis-aligned box, the
/// cube's corner `(0, 0, 0)` at `min` and `(1, 1, 1)` at `max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldBounds {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl WorldBounds {
    /// Every coordinate finite and `max > min` per axis, or what is not.
    pub fn check(&self) -> Result<(), FileError> {
        for j in 0..DIM {
            let axis = ["x", "y", "z"][j];
            let (low, high) = (self.min[j], self.max[j]);
            if !low.is_finite() || !high.is_finite() {
                return Err(FileError::World(format!(
                    "has a coordinate that is not a finite number on the {axis} axis (min {low}, max {high})"
                )));
            }
            if high <= low {
                return Err(FileError::World(format!(
                    "is empty on the {axis} axis: max {high} is not above min {low}"
                )));
            }
        }
        Ok(())
    }

    /// The box's extent per axis.
    pub fn size(&self) -> [f64; 3] {
        std::array::from_fn(|j| self.max[j] - self.min[j])
    }
}

/// A grid and, optionally, where its unit cube lies in the world.
#[derive(Clone, Debug)]
pub struct Dataset {
    pub grid: Grid,
    pub world: Option<WorldBounds>,
}

/// Why a grid file could not be read or written, naming the problem.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("not a sparsecast grid file (the first bytes are {0:02x?}, expected {MAGIC:02x?})")]
    BadMagic(Vec<u8>),
    /// Bad magic, and the bytes look like another format.
    #[error("not a sparsecast grid file: {looks_like}; {advice}")]
    Foreign {
        looks_like: &'static str,
        advice: &'static str,
    },
    #[error("the file is truncated inside its header: it has {actual} bytes, but the header alone takes {needed}")]
    TruncatedHeader { actual: usize, needed: usize },
    #[error("grid file format version {0} is not supported (this build reads versions 1 to {VERSION_ND}); update sparsecast")]
    Version(u32),
    #[error("unsupported {field} code {code} (this build knows {known})")]
    Unsupported {
        field: &'static str,
        code: u8,
        known: &'static str,
    },
    #[error("level {0} is out of range: supported levels are 1 to {MAX_LEVEL}")]
    Level(u32),
    #[error("the header says {claimed} points, but a level-{level} regular grid has {expected}")]
    PointCount {
        level: u32,
        claimed: u64,
        expected: u128,
    },
    #[error(
        "the file is {actual} bytes long, but its header implies {expected}: truncated or padded"
    )]
    Length { expected: u64, actual: u64 },
    #[error(
        "the file is {actual} bytes long, but its header implies at least {minimum}: truncated"
    )]
    TooShort { minimum: u64, actual: u64 },
    #[error("the file has {extra} bytes after its surpluses: padded or corrupt")]
    Padded { extra: u64 },
    #[error(
        "checksum mismatch (stored {stored:08x}, computed {computed:08x}): the file is corrupt"
    )]
    Checksum { stored: u32, computed: u32 },
    #[error("surplus {position} is {value}, not a finite number")]
    NonFinite { position: usize, value: f64 },
    #[error("the world box {0}")]
    World(String),
    #[error("the adaptive grid's point set: {0}")]
    PointSet(#[from] PointSetError),
    #[error("the adaptive grid's points: {0}")]
    Points(#[from] AdaptiveError),
    #[error("the header says finest level {claimed}, but the points reach level {actual}")]
    FinestLevel { claimed: u32, actual: u32 },
    #[error("this file holds a {dim}-dimensional grid: choose three volume axes (a scene's `reduction`, or `sgrid reduce`)")]
    NotThreeD { dim: usize },
    #[error("the {dim}-dimensional grid: {source}")]
    Nd { dim: usize, source: NdError },
    #[error("this file holds an adaptive grid ({points} points); {needs} needs a regular grid")]
    NotRegular { points: usize, needs: &'static str },
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> FileError + '_ {
    move |source| FileError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// The file's bytes for a regular grid (no world box).
pub fn encode(grid: &RegularGrid) -> Vec<u8> {
    encode_grid(&Grid::Regular(grid.clone()), None)
}

/// The file's bytes for an adaptive grid (no world box).
pub fn encode_adaptive(grid: &AdaptiveGrid) -> Vec<u8> {
    encode_grid(&Grid::Adaptive(grid.clone()), None)
}

/// The file's bytes for a dataset. An invalid world box is a caller's bug
/// here (use [`save_dataset`] to have it refused): it is written as given
/// and refused when read.
pub fn encode_dataset(dataset: &Dataset) -> Vec<u8> {
    encode_grid(&dataset.grid, dataset.world.as_ref())
}

fn encode_grid(grid: &Grid, world: Option<&WorldBounds>) -> Vec<u8> {
    let n = grid.num_points();
    let mut bytes = Vec::with_capacity(HEADER_LEN + WORLD_LEN + 10 * n + 4);
    bytes.extend_from_slice(&MAGIC);
    bytes.extend_from_slice(&VERSION.to_le_bytes());
    let (storage, level) = match grid {
        Grid::Regular(g) => (0, g.level()),
        Grid::Adaptive(g) => (1, g.finest_level()),
    };
    bytes.extend_from_slice(&[grid.basis().code(), storage, DIM as u8, level as u8]);
    bytes.extend_from_slice(&(n as u64).to_le_bytes());
    match world {
        Some(world) => {
            bytes.push(HAS_WORLD);
            for c in world.min.iter().chain(&world.max) {
                bytes.extend_from_slice(&c.to_le_bytes());
            }
        }
        None => bytes.push(0),
    }
    match grid {
        Grid::Regular(g) => push_surpluses(&mut bytes, g.coefficients().iter()),
        Grid::Adaptive(g) => {
            let (points, order) = point_set::encode(g.points());
            bytes.extend_from_slice(&points);
            push_surpluses(&mut bytes, order.iter().map(|&k| &g.coefficients()[k]));
        }
    }
    let checksum = crc32fast::hash(&bytes);
    bytes.extend_from_slice(&checksum.to_le_bytes());
    bytes
}

fn push_surpluses<'a>(bytes: &mut Vec<u8>, surpluses: impl Iterator<Item = &'a f64>) {
    for c in surpluses {
        bytes.extend_from_slice(&c.to_le_bytes());
    }
}

pub fn save(grid: &RegularGrid, path: &Path) -> Result<(), FileError> {
    write(&encode(grid), path)
}

/// Writes a grid without a world box (a wrapper of [`save_dataset`]).
pub fn save_any(grid: &Grid, path: &Path) -> Result<(), FileError> {
    write(&encode_grid(grid, None), path)
}

/// Writes a dataset, refusing an invalid world box by name.
pub fn save_dataset(dataset: &Dataset, path: &Path) -> Result<(), FileError> {
    if let Some(world) = &dataset.world {
        world.check()?;
    }
    write(&encode_dataset(dataset), path)
}

fn write(bytes: &[u8], path: &Path) -> Result<(), FileError> {
    let mut file = std::fs::File::create(path).map_err(io(path))?;
    file.write_all(bytes).map_err(io(path))?;
    file.sync_all().map_err(io(path))
}

/// Reads a regular grid file; every error names what is wrong (and the
/// path); an adaptive file is refused as such.
pub fn load(path: &Path) -> Result<RegularGrid, FileError> {
    regular(load_any(path)?)
}

/// Reads a grid file of either storage (a wrapper of [`load_dataset`]).
pub fn load_any(path: &Path) -> Result<Grid, FileError> {
    Ok(load_dataset(path)?.grid)
}

/// Reads a grid file of either version and storage, with its world box if
/// it has one. The header is checked against the file's length before the
/// rest is read, so a lying header costs no more than the file's size.
pub fn load_dataset(path: &Path) -> Result<Dataset, FileError> {
    decode_dataset(&read_checked(path, true)?)
}

/// A grid file's bytes, read only once its header checks out against the
/// file's length; with `three_d`, a file of another dimension is refused
/// by name before the rest is read.
fn read_checked(path: &Path, three_d: bool) -> Result<Vec<u8>, FileError> {
    let (mut file, actual) = crate::input::open_regular(path).map_err(io(path))?;
    let mut head = [0u8; sniff::SNIFF_LEN];
    let read = read_up_to(&mut file, &mut head).map_err(io(path))?;
    let header = parse_header(&head[..read])?;
    if three_d && header.dim != DIM {
        return Err(FileError::NotThreeD { dim: header.dim });
    }
    header.check_length(actual)?;
    let length = usize::try_from(actual).map_err(|_| FileError::TooShort {
        minimum: header.minimum_length,
        actual,
    })?;
    let mut bytes = head[..read].to_vec();
    bytes.resize(length, 0);
    file.read_exact(&mut bytes[read..]).map_err(io(path))?;
    Ok(bytes)
}

/// Parses a regular grid file's bytes (as [`load`] does, without a file).
pub fn decode(bytes: &[u8]) -> Result<RegularGrid, FileError> {
    regular(decode_any(bytes)?)
}

fn regular(grid: Grid) -> Result<RegularGrid, FileError> {
    match grid {
        Grid::Regular(g) => Ok(g),
        Grid::Adaptive(g) => Err(FileError::NotRegular {
            points: g.num_points(),
            needs: "rendering (this build)",
        }),
    }
}

/// Parses a grid file's bytes of either storage.
pub fn decode_any(bytes: &[u8]) -> Result<Grid, FileError> {
    Ok(decode_dataset(bytes)?.grid)
}

/// Parses a grid file's bytes of either version and storage.
pub fn decode_dataset(bytes: &[u8]) -> Result<Dataset, FileError> {
    let (header, mut rest) = sealed(bytes)?;
    let world = if header.world {
        let (box_bytes, after) = rest.split_at(WORLD_LEN);
        rest = after;
        let c: Vec<f64> = box_bytes
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
            .collect();
        let world = WorldBounds {
            min: [c[0], c[1], c[2]],
            max: [c[3], c[4], c[5]],
        };
        world.check()?;
        Some(world)
    } else {
        None
    };
    let n = header.points;
    let points = match (header.adaptive, header.version) {
        (false, _) => None,
        (true, 1) => {
            let (point_bytes, after) = rest.split_at(15 * n);
            rest = after;
            Some(version_1_points(point_bytes))
        }
        (true, _) => {
            let (points, after) = point_set::decode(header.basis, n as u64, rest)?;
            rest = after;
            Some(points)
        }
    };
    let surpluses = surpluses(rest, n, bytes.len())?;
    let grid = match points {
        None => {
            let grid = RegularGrid::from_surpluses(header.basis, header.level, surpluses);
            Grid::Regular(grid.expect("header and length checked"))
        }
        Some(points) => {
            let grid = AdaptiveGrid::from_points(header.basis, &points, &surpluses)?;
            check_finest(header.level, grid.finest_level())?;
            Grid::Adaptive(grid)
        }
    };
    Ok(Dataset { grid, world })
}

/// The checked header of a 3D file and the bytes between the fixed header
/// and the checksum, once the length and the checksum are right; a file
/// of another dimension is refused by name ([`FileError::NotThreeD`]).
fn sealed(bytes: &[u8]) -> Result<(Header, &[u8]), FileError> {
    let (header, rest) = sealed_any(bytes)?;
    if header.dim != DIM {
        return Err(FileError::NotThreeD { dim: header.dim });
    }
    Ok((header, rest))
}

/// [`sealed`] for a file of any dimension.
fn sealed_any(bytes: &[u8]) -> Result<(Header, &[u8]), FileError> {
    let header = parse_header(&bytes[..bytes.len().min(sniff::SNIFF_LEN)])?;
    header.check_length(bytes.len() as u64)?;
    let (body, tail) = bytes.split_at(bytes.len() - 4);
    let stored = u32::from_le_bytes(tail.try_into().expect("4 bytes"));
    let computed = crc32fast::hash(body);
    if stored != computed {
        return Err(FileError::Checksum { stored, computed });
    }
    let rest = &body[header.len..];
    Ok((header, rest))
}

/// The `n` surpluses that `rest` (what is left before the checksum of a
/// file of `total` bytes) must hold exactly, all finite.
fn surpluses(rest: &[u8], n: usize, total: usize) -> Result<Vec<f64>, FileError> {
    if rest.len() as u64 != 8 * n as u64 {
        // Only a point set can leave the surpluses short or long.
        return match (rest.len() as u64).checked_sub(8 * n as u64) {
            Some(extra) => Err(FileError::Padded { extra }),
            None => Err(FileError::TooShort {
                minimum: (total - rest.len()) as u64 + 8 * n as u64,
                actual: total as u64,
            }),
        };
    }
    let surpluses: Vec<f64> = rest
        .chunks_exact(8)
        .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
        .collect();
    if let Some((position, &value)) = surpluses.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(FileError::NonFinite { position, value });
    }
    Ok(surpluses)
}

/// The header's finest level must be the points' one.
fn check_finest(claimed: u32, actual: u32) -> Result<(), FileError> {
    match claimed == actual {
        true => Ok(()),
        false => Err(FileError::FinestLevel { claimed, actual }),
    }
}

/// Version 1's points: 3 levels (u8) and 3 indices (u32 LE) each.
fn version_1_points(bytes: &[u8]) -> Vec<GridPoint> {
    bytes
        .chunks_exact(15)
        .map(|b| GridPoint {
            level: [b[0], b[1], b[2]],
            index: std::array::from_fn(|j| {
                u32::from_le_bytes(b[3 + 4 * j..7 + 4 * j].try_into().expect("4 bytes"))
            }),
        })
        .collect()
}

/// What a checked header announces.
struct Header {
    version: u32,
    /// 3, or in version 3 the header's dimension.
    dim: usize,
    basis: Basis,
    adaptive: bool,
    level: u32,
    points: usize,
    /// The fixed header's length (24 or 25 bytes).
    len: usize,
    world: bool,
    /// The file's length if the header fixes it, else `None`.
    exact_length: Option<u64>,
    /// The shortest file the header allows.
    minimum_length: u64,
}

impl Header {
    fn check_length(&self, actual: u64) -> Result<(), FileError> {
        match self.exact_length {
            Some(expected) if actual != expected => Err(FileError::Length { expected, actual }),
            None if actual < self.minimum_length => Err(FileError::TooShort {
                minimum: self.minimum_length,
                actual,
            }),
            _ => Ok(()),
        }
    }
}

/// Checks the header, before anything is allocated for what it announces.
/// `head` is the file's first bytes (at most [`sniff::SNIFF_LEN`]).
fn parse_header(head: &[u8]) -> Result<Header, FileError> {
    // What there is of the magic must match it; then a short header is
    // a truncated file, not a foreign one.
    let magic = &head[..head.len().min(MAGIC.len())];
    if head.is_empty() || magic != &MAGIC[..magic.len()] {
        return Err(match sniff::foreign(head) {
            Some((looks_like, advice)) => FileError::Foreign { looks_like, advice },
            None => FileError::BadMagic(magic.to_vec()),
        });
    }
    // Until the version is known, the current version's header is needed.
    let version = match head.get(8..12) {
        Some(v) => u32::from_le_bytes(v.try_into().expect("4 bytes")),
        None => VERSION,
    };
    let len = match version {
        1 => HEADER_LEN_V1,
        2 | VERSION_ND => HEADER_LEN,
        _ if head.len() >= 12 => return Err(FileError::Version(version)),
        _ => HEADER_LEN,
    };
    if head.len() < len {
        return Err(FileError::TruncatedHeader {
            actual: head.len(),
            needed: len,
        });
    }
    let basis = Basis::from_code(head[12]).ok_or(FileError::Unsupported {
        field: "basis",
        code: head[12],
        known: "0 = linear, 1 = linearBoundary, 2 = modlinear",
    })?;
    let adaptive = match head[13] {
        0 => false,
        1 => true,
        code => {
            return Err(FileError::Unsupported {
                field: "storage",
                code,
                known: "0 = regular, 1 = adaptive",
            })
        }
    };
    let dim = head[14] as usize;
    match version {
        VERSION_ND if dim == DIM || !(2..=MAX_DIM).contains(&dim) => {
            return Err(FileError::Unsupported {
                field: "dimension",
                code: head[14],
                known: "2 and 4 to 10 in version 3 (3D grids are version 2)",
            })
        }
        VERSION_ND => {}
        _ if dim != DIM => {
            return Err(FileError::Unsupported {
                field: "dimension",
                code: head[14],
                known: "3 in versions 1 and 2",
            })
        }
        _ => {}
    }
    let level = head[15] as u32;
    let claimed = u64::from_le_bytes(head[16..24].try_into().expect("8 bytes"));
    if level > MAX_LEVEL || (!adaptive && level == 0) {
        return Err(FileError::Level(level));
    }
    if !adaptive {
        let expected = regular_point_count(dim, basis, level);
        if claimed as u128 != expected {
            return Err(FileError::PointCount {
                level,
                claimed,
                expected,
            });
        }
    }
    let world = match version {
        1 => false,
        VERSION_ND => match head[24] {
            0 => false,
            code => {
                return Err(FileError::Unsupported {
                    field: "flags",
                    code,
                    known: "0 in version 3 (a d-dimensional grid has no world box)",
                })
            }
        },
        _ => match head[24] {
            0 => false,
            HAS_WORLD => true,
            code => {
                return Err(FileError::Unsupported {
                    field: "flags",
                    code,
                    known: "0 = no world box, 1 = a world box follows",
                })
            }
        },
    };
    let fixed = len as u64 + if world { WORLD_LEN as u64 } else { 0 } + 4;
    // A count no file can hold fails the length check, never an allocation.
    let per_point: u64 = match (adaptive, version) {
        (false, _) => 8,
        (true, 1) => 8 + 15,
        // Surplus only: the point set's length is not fixed by the header.
        (true, _) => 8,
    };
    let body = claimed.saturating_mul(per_point);
    let set_overhead = if adaptive && version >= 2 { 4 + 8 } else { 0 };
    let minimum_length = body.saturating_add(fixed + set_overhead);
    let exact = !(adaptive && version >= 2);
    Ok(Header {
        version,
        dim,
        basis,
        adaptive,
        level,
        points: claimed.min(usize::MAX as u64) as usize,
        len,
        world,
        exact_length: exact.then_some(minimum_length),
        minimum_length,
    })
}

/// Like `read_exact`, but a short file is not an error here: the header
/// check then reports what is missing.
fn read_up_to(reader: &mut impl Read, buffer: &mut [u8]) -> std::io::Result<usize> {
    let mut filled = 0;
    while filled < buffer.len() {
        match reader.read(&mut buffer[filled..])? {
            0 => break,
            n => filled += n,
        }
    }
    Ok(filled)
}

#[cfg(test)]
mod tests;
