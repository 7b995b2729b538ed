//! sparsecast's native grid file (`.sgrid`): versioned, checksummed, read
//! without trusting a byte of it.
//!
//! Layout, little-endian:
//!
//! | bytes | field |
//! | --- | --- |
//! | 8 | magic `SPCGRID\x1a` (the `\x1a` catches text-mode mangling) |
//! | 4 | format version, u32 ([`VERSION`]) |
//! | 1 | basis: 0 = `linear`, 1 = `linearBoundary`, 2 = `modlinear` ([`Basis`]) |
//! | 1 | storage: 0 = regular grid in the compact layout, 1 = adaptive (a point list) |
//! | 1 | dimension: 3 |
//! | 1 | level (regular), finest level (adaptive) |
//! | 8 | points, u64: for a regular grid, its count for that basis and level |
//! | 15 x points | adaptive only: per point 3 levels (u8) and 3 indices (u32) |
//! | 8 x points | hierarchical surpluses, f64, in the compact layout's order or the point list's |
//! | 4 | CRC-32 (IEEE) of everything before it |
//!
//! An adaptive file's points must be valid in the basis, distinct and
//! closed under hierarchical parents ([`AdaptiveGrid::from_points`]).
//!
//! Reading checks the header before allocating anything, and the file's
//! length against the header before reading the surpluses, so a corrupt or
//! hostile file costs at most the memory its (bounded) level implies.

use crate::regular::{GridPoint, RegularGrid, DIM, MAX_LEVEL};
use crate::{AdaptiveError, AdaptiveGrid, Basis, Grid};
use std::io::{Read, Write};
use std::path::Path;

pub const MAGIC: [u8; 8] = *b"SPCGRID\x1a";
pub const VERSION: u32 = 1;
const HEADER_LEN: usize = 24;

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
    #[error("the file is truncated inside its header: it has {actual} bytes, but the header alone takes {needed}")]
    TruncatedHeader { actual: usize, needed: usize },
    #[error("grid file format version {0} is not supported (this build reads version {VERSION}); update sparsecast")]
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
        expected: usize,
    },
    #[error(
        "the file is {actual} bytes long, but its header implies {expected}: truncated or padded"
    )]
    Length { expected: u64, actual: u64 },
    #[error(
        "checksum mismatch (stored {stored:08x}, computed {computed:08x}): the file is corrupt"
    )]
    Checksum { stored: u32, computed: u32 },
    #[error("surplus {position} is {value}, not a finite number")]
    NonFinite { position: usize, value: f64 },
    #[error("the adaptive grid's points: {0}")]
    Points(#[from] AdaptiveError),
    #[error("the header says finest level {claimed}, but the points reach level {actual}")]
    FinestLevel { claimed: u32, actual: u32 },
    #[error("this file holds an adaptive grid ({points} points); {needs} needs a regular grid")]
    NotRegular { points: usize, needs: &'static str },
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> FileError + '_ {
    move |source| FileError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Bytes per point after the header: surplus, and the point itself in an
/// adaptive file.
const fn bytes_per_point(adaptive: bool) -> u64 {
    if adaptive {
        8 + 15
    } else {
        8
    }
}

/// The file's bytes for a regular grid.
pub fn encode(grid: &RegularGrid) -> Vec<u8> {
    let level = grid.level() as u8;
    with_header_and_checksum(grid.basis(), 0, level, grid.coefficients(), |_| {})
}

/// The file's bytes for an adaptive grid.
pub fn encode_adaptive(grid: &AdaptiveGrid) -> Vec<u8> {
    let level = grid.finest_level() as u8;
    with_header_and_checksum(grid.basis(), 1, level, grid.coefficients(), |bytes| {
        for point in grid.points() {
            bytes.extend_from_slice(&point.level);
            for i in point.index {
                bytes.extend_from_slice(&i.to_le_bytes());
            }
        }
    })
}

fn with_header_and_checksum(
    basis: Basis,
    storage: u8,
    level: u8,
    coefficients: &[f64],
    points: impl FnOnce(&mut Vec<u8>),
) -> Vec<u8> {
    let n = coefficients.len();
    let mut bytes = Vec::with_capacity(HEADER_LEN + 23 * n + 4);
    bytes.extend_from_slice(&MAGIC);
    bytes.extend_from_slice(&VERSION.to_le_bytes());
    bytes.extend_from_slice(&[basis.code(), storage, DIM as u8, level]);
    bytes.extend_from_slice(&(n as u64).to_le_bytes());
    points(&mut bytes);
    for c in coefficients {
        bytes.extend_from_slice(&c.to_le_bytes());
    }
    let checksum = crc32fast::hash(&bytes);
    bytes.extend_from_slice(&checksum.to_le_bytes());
    bytes
}

pub fn save(grid: &RegularGrid, path: &Path) -> Result<(), FileError> {
    write(&encode(grid), path)
}

pub fn save_any(grid: &Grid, path: &Path) -> Result<(), FileError> {
    match grid {
        Grid::Regular(g) => write(&encode(g), path),
        Grid::Adaptive(g) => write(&encode_adaptive(g), path),
    }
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

/// Reads a grid file of either storage.
pub fn load_any(path: &Path) -> Result<Grid, FileError> {
    let mut file = std::fs::File::open(path).map_err(io(path))?;
    let actual = file.metadata().map_err(io(path))?.len();
    let mut header = [0u8; HEADER_LEN];
    let read = read_up_to(&mut file, &mut header).map_err(io(path))?;
    let expected = parse_header(&header[..read])?.file_length;
    if actual != expected {
        return Err(FileError::Length { expected, actual });
    }
    let mut bytes = header.to_vec();
    bytes.resize(expected as usize, 0);
    file.read_exact(&mut bytes[HEADER_LEN..])
        .map_err(io(path))?;
    decode_any(&bytes)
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
    let header = parse_header(&bytes[..bytes.len().min(HEADER_LEN)])?;
    if bytes.len() as u64 != header.file_length {
        return Err(FileError::Length {
            expected: header.file_length,
            actual: bytes.len() as u64,
        });
    }
    let (body, tail) = bytes.split_at(bytes.len() - 4);
    let stored = u32::from_le_bytes(tail.try_into().expect("4 bytes"));
    let computed = crc32fast::hash(body);
    if stored != computed {
        return Err(FileError::Checksum { stored, computed });
    }
    let n = header.points;
    let points_len = if header.adaptive { 15 * n } else { 0 };
    let (point_bytes, surplus_bytes) = body[HEADER_LEN..].split_at(points_len);
    let surpluses: Vec<f64> = surplus_bytes
        .chunks_exact(8)
        .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
        .collect();
    if let Some((position, &value)) = surpluses.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(FileError::NonFinite { position, value });
    }
    if !header.adaptive {
        let grid = RegularGrid::from_surpluses(header.basis, header.level, surpluses);
        return Ok(Grid::Regular(grid.expect("header and length checked")));
    }
    let points: Vec<GridPoint> = point_bytes
        .chunks_exact(15)
        .map(|b| GridPoint {
            level: [b[0], b[1], b[2]],
            index: std::array::from_fn(|j| {
                u32::from_le_bytes(b[3 + 4 * j..7 + 4 * j].try_into().expect("4 bytes"))
            }),
        })
        .collect();
    let grid = AdaptiveGrid::from_points(header.basis, &points, &surpluses)?;
    if grid.finest_level() != header.level {
        return Err(FileError::FinestLevel {
            claimed: header.level,
            actual: grid.finest_level(),
        });
    }
    Ok(Grid::Adaptive(grid))
}

/// What a checked header announces.
struct Header {
    basis: Basis,
    adaptive: bool,
    level: u32,
    points: usize,
    file_length: u64,
}

/// Checks the header, before anything is allocated for what it announces.
fn parse_header(header: &[u8]) -> Result<Header, FileError> {
    // What there is of the magic must match it; then a short header is
    // a truncated file, not a foreign one.
    let magic = &header[..header.len().min(MAGIC.len())];
    if magic != &MAGIC[..magic.len()] {
        return Err(FileError::BadMagic(magic.to_vec()));
    }
    if header.len() < HEADER_LEN {
        return Err(FileError::TruncatedHeader {
            actual: header.len(),
            needed: HEADER_LEN,
        });
    }
    let version = u32::from_le_bytes(header[8..12].try_into().expect("4 bytes"));
    if version != VERSION {
        return Err(FileError::Version(version));
    }
    let basis = Basis::from_code(header[12]).ok_or(FileError::Unsupported {
        field: "basis",
        code: header[12],
        known: "0 = linear, 1 = linearBoundary, 2 = modlinear",
    })?;
    let adaptive = match header[13] {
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
    if header[14] as usize != DIM {
        return Err(FileError::Unsupported {
            field: "dimension",
            code: header[14],
            known: "3",
        });
    }
    let level = header[15] as u32;
    let claimed = u64::from_le_bytes(header[16..24].try_into().expect("8 bytes"));
    if adaptive {
        if level > MAX_LEVEL {
            return Err(FileError::Level(level));
        }
    } else {
        let expected =
            RegularGrid::points_at_level(basis, level).map_err(|_| FileError::Level(level))?;
        if claimed != expected as u64 {
            return Err(FileError::PointCount {
                level,
                claimed,
                expected,
            });
        }
    }
    // A count no file can hold fails the length check, never an allocation.
    let file_length = claimed
        .checked_mul(bytes_per_point(adaptive))
        .and_then(|body| body.checked_add(HEADER_LEN as u64 + 4))
        .unwrap_or(u64::MAX);
    Ok(Header {
        basis,
        adaptive,
        level,
        points: claimed.min(usize::MAX as u64) as usize,
        file_length,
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
mod tests {
    use super::*;
    use crate::analytic;

    fn grid() -> RegularGrid {
        RegularGrid::from_function(5, analytic::genz_discontinuous).unwrap()
    }

    #[test]
    fn a_grid_survives_a_file_bit_for_bit() {
        let grid = grid();
        let path = std::env::temp_dir().join(format!("sgrid-test-{}.sgrid", std::process::id()));
        save(&grid, &path).unwrap();
        let loaded = load(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(loaded.level(), grid.level());
        let bits = |g: &RegularGrid| {
            g.coefficients()
                .iter()
                .map(|c| c.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&loaded), bits(&grid));
    }

    #[test]
    fn every_kind_of_damage_is_named() {
        let good = encode(&grid());
        let damaged = |edit: &dyn Fn(&mut Vec<u8>)| {
            let mut bytes = good.clone();
            edit(&mut bytes);
            decode(&bytes).unwrap_err().to_string()
        };
        assert!(damaged(&|b| b[0] = b'X').contains("not a sparsecast grid file"));
        assert!(damaged(&|b| b.truncate(5)).contains("truncated inside its header"));
        assert!(damaged(&|b| b[3] = b'X').contains("not a sparsecast grid file"));
        assert!(damaged(&|b| b[8] = 9).contains("version 9"));
        assert!(damaged(&|b| b[12] = 3).contains("basis code 3"));
        assert!(damaged(&|b| b[13] = 2).contains("storage code 2"));
        // A regular file's bytes read as adaptive: the length check fails.
        assert!(damaged(&|b| b[13] = 1).contains("truncated or padded"));
        assert!(damaged(&|b| b[14] = 2).contains("dimension"));
        assert!(damaged(&|b| b[15] = 60).contains("level 60"));
        assert!(damaged(&|b| b[15] = 6).contains("level-6 regular grid has"));
        assert!(damaged(&|b| b.truncate(b.len() - 9)).contains("truncated"));
        assert!(damaged(&|b| b.push(0)).contains("truncated or padded"));
        assert!(damaged(&|b| b[40] ^= 1).contains("checksum"));
        // A NaN with a valid checksum: a writer's bug, still refused.
        let mut nan = good.clone();
        nan[HEADER_LEN..HEADER_LEN + 8].copy_from_slice(&f64::NAN.to_le_bytes());
        let body = nan.len() - 4;
        let checksum = crc32fast::hash(&nan[..body]);
        nan[body..].copy_from_slice(&checksum.to_le_bytes());
        assert!(decode(&nan)
            .unwrap_err()
            .to_string()
            .contains("surplus 0 is NaN"));
    }

    /// A file cut at any byte of its header says so, with both lengths, in
    /// memory and on disk; once said "the first bytes are [53, 50, ...],
    /// expected [53, 50, ...]" (the same bytes). Cut inside the magic and
    /// then damaged there, it is foreign, and the bytes named differ.
    #[test]
    fn a_file_cut_inside_its_header_is_called_truncated() {
        let path = std::env::temp_dir().join(format!("sgrid-cut-{}.sgrid", std::process::id()));
        for good in [
            encode(&grid()),
            encode_adaptive(&AdaptiveGrid::from_regular(&grid())),
        ] {
            for cut in 0..HEADER_LEN {
                let expected = format!(
                    "the file is truncated inside its header: it has {cut} bytes, but the header alone takes {HEADER_LEN}"
                );
                let error = decode_any(&good[..cut]).unwrap_err().to_string();
                assert_eq!(error, expected, "cut at {cut}");
                std::fs::write(&path, &good[..cut]).unwrap();
                let error = load_any(&path).unwrap_err().to_string();
                assert_eq!(error, expected, "file cut at {cut}");
                if cut > 0 && cut <= MAGIC.len() {
                    let mut foreign = good[..cut].to_vec();
                    foreign[cut - 1] ^= 0x20;
                    let error = decode_any(&foreign).unwrap_err().to_string();
                    assert!(error.contains("not a sparsecast grid file"), "{error}");
                    assert!(
                        error.contains(&format!("{:02x?}", foreign)),
                        "cut at {cut}: {error}"
                    );
                }
            }
            // The whole header but nothing after it: the length check.
            let error = decode_any(&good[..HEADER_LEN]).unwrap_err().to_string();
            assert!(error.contains("truncated or padded"), "{error}");
        }
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn a_huge_claimed_grid_is_refused_before_any_allocation() {
        // Level 20 claimed in a 40-byte file: the length check fails first.
        let mut bytes = encode(&RegularGrid::from_function(1, |_| 1.0).unwrap());
        bytes[15] = 20;
        let points = RegularGrid::points_at_level(Basis::Linear, 20).unwrap() as u64;
        bytes[16..24].copy_from_slice(&points.to_le_bytes());
        let path = std::env::temp_dir().join(format!("sgrid-huge-{}.sgrid", std::process::id()));
        std::fs::write(&path, &bytes).unwrap();
        let error = load(&path).unwrap_err().to_string();
        std::fs::remove_file(&path).unwrap();
        assert!(error.contains("truncated"), "{error}");
        let missing = load(Path::new("/nonexistent/grid.sgrid"))
            .unwrap_err()
            .to_string();
        assert!(missing.contains("/nonexistent/grid.sgrid"), "{missing}");
    }

    /// With its checksum fixed, so that the checks behind it are reached.
    fn resealed(mut bytes: Vec<u8>) -> Vec<u8> {
        let n = bytes.len() - 4;
        let checksum = crc32fast::hash(&bytes[..n]);
        bytes[n..].copy_from_slice(&checksum.to_le_bytes());
        bytes
    }

    #[test]
    fn an_adaptive_grid_survives_a_file_and_its_damage_is_named() {
        let (grid, _) = AdaptiveGrid::refine_to_tolerance(
            Basis::ModLinear,
            2,
            analytic::genz_continuous,
            1e-2,
            10_000,
        )
        .unwrap();
        let bytes = encode_adaptive(&grid);
        let Grid::Adaptive(back) = decode_any(&bytes).unwrap() else {
            panic!("not adaptive");
        };
        assert_eq!(back.points(), grid.points());
        let bits = |g: &AdaptiveGrid| {
            g.coefficients()
                .iter()
                .map(|c| c.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&back), bits(&grid));
        assert_eq!(back.basis(), Basis::ModLinear);
        // Regular-only readers refuse it by name.
        assert!(decode(&bytes)
            .unwrap_err()
            .to_string()
            .contains("adaptive grid"));
        let damaged = |edit: &dyn Fn(&mut Vec<u8>)| {
            let mut copy = bytes.clone();
            edit(&mut copy);
            decode_any(&resealed(copy)).unwrap_err().to_string()
        };
        // The second point's level in dimension 0 made 9: no parent.
        let point = HEADER_LEN + 15;
        assert!(
            damaged(&|b| b[point] = 9).contains("has no parent"),
            "{}",
            damaged(&|b| b[point] = 9)
        );
        assert!(damaged(
            &|b| b[point..point + 15].copy_from_slice(&bytes[HEADER_LEN..HEADER_LEN + 15])
        )
        .contains("appears twice"));
        assert!(damaged(&|b| b[15] = 3).contains("finest level 3"));
        assert!(
            damaged(&|b| b[16..24].copy_from_slice(&u64::MAX.to_le_bytes()))
                .contains("truncated or padded")
        );
        let mut flipped = bytes.clone();
        flipped[HEADER_LEN + 40] ^= 1;
        assert!(decode_any(&flipped)
            .unwrap_err()
            .to_string()
            .contains("checksum"));
    }
}
