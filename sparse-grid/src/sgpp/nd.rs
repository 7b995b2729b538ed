//! SG++'s text formats for grids of 2 to [`MAX_DIM`] dimensions: the same
//! grid and coefficient texts as in 3D, read by the same parser (only the
//! accepted dimensions differ) into an [`NdGrid`], and written by the same
//! writer. `scripts/sgpp-nd-fixtures.py` made the fixtures in
//! `tests/fixtures/nd` with SG++ 3.3.1 and reads back what [`export_nd`]
//! writes.

use super::{coefficients_of, parse_nd_points, write, SgppError};
use crate::nd::{children_in, NdGrid, MAX_DIM};

/// A grid of 2 to [`MAX_DIM`] dimensions from SG++'s grid text and its
/// coefficients (the hierarchical surpluses): any point set closed under
/// hierarchical parents, regular or refined. The grid regroups the points
/// by subspace, so its order is its own, not the file's.
pub fn import_nd(grid_text: &str, coefficients_text: &str) -> Result<NdGrid, SgppError> {
    let dimension = |dim: u64| match (2..=MAX_DIM as u64).contains(&dim) {
        true => Ok(dim as usize),
        false => Err(SgppError::NdDimension(dim)),
    };
    let (basis, dim, points) = parse_nd_points(grid_text, dimension)?;
    let coefficients = coefficients_of(points.len(), coefficients_text)?;
    Ok(NdGrid::from_points(dim, basis, points, coefficients)?)
}

/// SG++'s grid text and coefficient text for `grid`, points in the grid's
/// order; a point is marked a leaf when the grid holds none of its
/// children, as SG++'s refinement marks them.
pub fn export_nd(grid: &NdGrid) -> (String, String) {
    let dim = grid.dim();
    let leaf = |point| {
        (0..dim).all(|j| children_in(point, j).all(|child| grid.position_of(&child).is_none()))
    };
    let points = grid.points().iter().map(|p| (*p, leaf(p)));
    write(grid.basis(), dim, points, grid.coefficients())
}
