//! sparsecast's native grid file (`.sgrid`): versioned, checksummed, read
//! without trusting a byte of it.
//!
//! Layout, little-endian:
//!
//! | bytes | field |
//! | --- | --- |
//! | 8 | magic `SPCGRID\x1a` (the `\x1a` catches text-mode mangling) |
//! | 4 | format version, u32 ([`VERSION`]) |
//! | 1 | basis: 0 = `linear` (zero boundary, SG++'s `linear`) |
//! | 1 | storage: 0 = regular grid in the compact layout |
//! | 1 | dimension: 3 |
//! | 1 | level |
//! | 8 | points, u64: must be the regular grid's count for that level |
//! | 8 x points | hierarchical surpluses, f64, in the compact layout's order |
//! | 4 | CRC-32 (IEEE) of everything before it |
//!
//! Reading checks the header before allocating anything, and the file's
//! length against the header before reading the surpluses, so a corrupt or
//! hostile file costs at most the memory its (bounded) level implies.

use crate::regular::{RegularGrid, DIM, MAX_LEVEL};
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
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> FileError + '_ {
    move |source| FileError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// The file's bytes for `grid`.
pub fn encode(grid: &RegularGrid) -> Vec<u8> {
    let coefficients = grid.coefficients();
    let mut bytes = Vec::with_capacity(HEADER_LEN + 8 * coefficients.len() + 4);
    bytes.extend_from_slice(&MAGIC);
    bytes.extend_from_slice(&VERSION.to_le_bytes());
    bytes.extend_from_slice(&[0, 0, DIM as u8, grid.level() as u8]);
    bytes.extend_from_slice(&(coefficients.len() as u64).to_le_bytes());
    for c in coefficients {
        bytes.extend_from_slice(&c.to_le_bytes());
    }
    let checksum = crc32fast::hash(&bytes);
    bytes.extend_from_slice(&checksum.to_le_bytes());
    bytes
}

pub fn save(grid: &RegularGrid, path: &Path) -> Result<(), FileError> {
    let mut file = std::fs::File::create(path).map_err(io(path))?;
    file.write_all(&encode(grid)).map_err(io(path))?;
    file.sync_all().map_err(io(path))
}

/// Reads a grid file; every error names what is wrong (and the path).
pub fn load(path: &Path) -> Result<RegularGrid, FileError> {
    let mut file = std::fs::File::open(path).map_err(io(path))?;
    let actual = file.metadata().map_err(io(path))?.len();
    let mut header = [0u8; HEADER_LEN];
    let read = read_up_to(&mut file, &mut header).map_err(io(path))?;
    let expected_points = parse_header(&header[..read])?;
    let expected = (HEADER_LEN + 8 * expected_points + 4) as u64;
    if actual != expected {
        return Err(FileError::Length { expected, actual });
    }
    let mut bytes = header.to_vec();
    bytes.resize(expected as usize, 0);
    file.read_exact(&mut bytes[HEADER_LEN..])
        .map_err(io(path))?;
    decode(&bytes)
}

/// Parses the file's bytes (as [`load`] does, without a file).
pub fn decode(bytes: &[u8]) -> Result<RegularGrid, FileError> {
    let points = parse_header(&bytes[..bytes.len().min(HEADER_LEN)])?;
    let expected = (HEADER_LEN + 8 * points + 4) as u64;
    if bytes.len() as u64 != expected {
        return Err(FileError::Length {
            expected,
            actual: bytes.len() as u64,
        });
    }
    let (body, tail) = bytes.split_at(bytes.len() - 4);
    let stored = u32::from_le_bytes(tail.try_into().expect("4 bytes"));
    let computed = crc32fast::hash(body);
    if stored != computed {
        return Err(FileError::Checksum { stored, computed });
    }
    let surpluses: Vec<f64> = body[HEADER_LEN..]
        .chunks_exact(8)
        .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
        .collect();
    if let Some((position, &value)) = surpluses.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(FileError::NonFinite { position, value });
    }
    let level = bytes[15] as u32;
    Ok(RegularGrid::from_surpluses(level, surpluses).expect("header and length checked"))
}

/// Checks the header; returns the number of points it announces.
fn parse_header(header: &[u8]) -> Result<usize, FileError> {
    if header.len() < HEADER_LEN || header[..8] != MAGIC {
        return Err(FileError::BadMagic(header[..header.len().min(8)].to_vec()));
    }
    let version = u32::from_le_bytes(header[8..12].try_into().expect("4 bytes"));
    if version != VERSION {
        return Err(FileError::Version(version));
    }
    for (field, code, known) in [
        ("basis", header[12], "0 = linear"),
        ("storage", header[13], "0 = regular"),
    ] {
        if code != 0 {
            return Err(FileError::Unsupported { field, code, known });
        }
    }
    if header[14] as usize != DIM {
        return Err(FileError::Unsupported {
            field: "dimension",
            code: header[14],
            known: "3",
        });
    }
    let level = header[15] as u32;
    let expected = RegularGrid::points_at_level(level).map_err(|_| FileError::Level(level))?;
    let claimed = u64::from_le_bytes(header[16..24].try_into().expect("8 bytes"));
    if claimed != expected as u64 {
        return Err(FileError::PointCount {
            level,
            claimed,
            expected,
        });
    }
    Ok(expected)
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
        assert!(damaged(&|b| b.truncate(5)).contains("not a sparsecast grid file"));
        assert!(damaged(&|b| b[8] = 9).contains("version 9"));
        assert!(damaged(&|b| b[12] = 2).contains("basis code 2"));
        assert!(damaged(&|b| b[13] = 1).contains("storage code 1"));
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

    #[test]
    fn a_huge_claimed_grid_is_refused_before_any_allocation() {
        // Level 20 claimed in a 40-byte file: the length check fails first.
        let mut bytes = encode(&RegularGrid::from_function(1, |_| 1.0).unwrap());
        bytes[15] = 20;
        let points = RegularGrid::points_at_level(20).unwrap() as u64;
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
}
