//! Format version 3: grids of 2 and 4 to 10 dimensions ([`NdGrid`]), in
//! version 2's layout with the header's dimension byte meaning what it
//! says (see the module above). Everything that checks a 3D file checks
//! these too: the header before any allocation, the length, the checksum,
//! the point set, then [`NdGrid::from_points`] on the points themselves.

use super::{
    check_finest, point_set, sealed_any, surpluses, write, FileError, HEADER_LEN, MAGIC, VERSION_ND,
};
use crate::nd::{Axis, NdGrid, NdPoint, Reduction};
use crate::{Grid, DIM};
use std::path::Path;

/// The file's bytes for `grid`: version 3, or for a 3D grid version 2 (its
/// 3D grid, regular if it is regular), which the renderer reads.
pub fn encode_nd(grid: &NdGrid) -> Vec<u8> {
    if grid.dim() == DIM {
        return super::encode_grid(&three_d(grid), None);
    }
    let n = grid.num_points();
    let mut bytes = Vec::with_capacity(HEADER_LEN + 9 * n + 4);
    bytes.extend_from_slice(&MAGIC);
    bytes.extend_from_slice(&VERSION_ND.to_le_bytes());
    let (storage, level) = match grid.regular_level() {
        Some(level) => (0, level),
        None => (1, grid.finest_level()),
    };
    bytes.extend_from_slice(&[grid.basis().code(), storage, grid.dim() as u8, level as u8]);
    bytes.extend_from_slice(&(n as u64).to_le_bytes());
    bytes.push(0);
    let coefficients = grid.coefficients();
    let order: Vec<usize> = match storage {
        0 => (0..n).collect(),
        _ => {
            let (points, order) = point_set::encode_nd(grid);
            bytes.extend_from_slice(&points);
            order
        }
    };
    super::push_surpluses(&mut bytes, order.iter().map(|&k| &coefficients[k]));
    let checksum = crc32fast::hash(&bytes);
    bytes.extend_from_slice(&checksum.to_le_bytes());
    bytes
}

/// The 3D grid of a 3D `NdGrid`: its identity reduction.
fn three_d(grid: &NdGrid) -> Grid {
    let identity = Reduction::new(vec![Axis::X, Axis::Y, Axis::Z]).expect("x, y, z once each");
    grid.reduce(&identity)
        .expect("the identity reduction copies finite surpluses")
}

/// Parses a grid file of any version: version 3 as it is, versions 1 and 2
/// as a 3D `NdGrid` (for tools that take every dimension; its world box,
/// if any, is dropped).
pub fn decode_nd(bytes: &[u8]) -> Result<NdGrid, FileError> {
    let (header, mut rest) = sealed_any(bytes)?;
    if header.version != VERSION_ND {
        return from_3d(super::decode_any(bytes)?);
    }
    let (dim, n) = (header.dim, header.points);
    let nd = |source| FileError::Nd { dim, source };
    if !header.adaptive {
        // A regular grid's surpluses are stored in the grid's own order;
        // the file holds them all (checked first) before the grid is built.
        let surpluses = surpluses(rest, n, bytes.len())?;
        let expected = crate::nd::regular_point_count(dim, header.basis, header.level);
        if expected != n as u128 {
            return Err(nd(crate::nd::NdError::Count {
                points: expected.min(usize::MAX as u128) as usize,
                coefficients: n,
            }));
        }
        let regular = NdGrid::regular(dim, header.basis, header.level).map_err(nd)?;
        return regular.with_coefficients(surpluses).map_err(nd);
    }
    let (points, after) = point_set::decode_nd(dim, header.basis, n as u64, rest)?;
    rest = after;
    let surpluses = surpluses(rest, n, bytes.len())?;
    let grid = NdGrid::from_points(dim, header.basis, points, surpluses).map_err(nd)?;
    check_finest(header.level, grid.finest_level())?;
    Ok(grid)
}

/// A 3D grid as an `NdGrid` of dimension 3.
fn from_3d(grid: Grid) -> Result<NdGrid, FileError> {
    let (points, coefficients): (Vec<NdPoint>, Vec<f64>) = (grid.points().into_iter())
        .map(|(p, c)| {
            let mut point = NdPoint::default();
            point.level[..DIM].copy_from_slice(&p.level);
            point.index[..DIM].copy_from_slice(&p.index);
            (point, c)
        })
        .unzip();
    NdGrid::from_points(DIM, grid.basis(), points, coefficients)
        .map_err(|source| FileError::Nd { dim: DIM, source })
}

/// Writes `grid` ([`encode_nd`]).
pub fn save_nd(grid: &NdGrid, path: &Path) -> Result<(), FileError> {
    write(&encode_nd(grid), path)
}

/// Reads a grid file of any version ([`decode_nd`]). The header is checked
/// before the rest is read, so a lying one costs no more than the file.
pub fn load_nd(path: &Path) -> Result<NdGrid, FileError> {
    let bytes = super::read_checked(path, false)?;
    decode_nd(&bytes)
}

/// The dimension of the grid in a file's bytes (3 for versions 1 and 2),
/// from its header alone: enough bytes for the header will do.
pub fn dimension_of(bytes: &[u8]) -> Result<usize, FileError> {
    let head = &bytes[..bytes.len().min(super::sniff::SNIFF_LEN)];
    Ok(super::parse_header(head)?.dim)
}

#[cfg(test)]
mod tests;
