//! SG++'s text formats, for grids of the `linear`, `linearBoundary` and
//! `modlinear` bases: the grid as
//! `Grid::serialize` writes it (serialization version 9, SG++ 3.x) and the
//! coefficients as `DataVector::toString` writes them. Checked against
//! SG++ 3.3.1 itself: `scripts/sgpp-fixtures.py` made the fixtures in
//! `tests/fixtures`, and reads back what [`export`] writes.
//!
//! Grid text, whitespace-separated: the type name; `version dim points`;
//! `0` and one bounding-box entry `left right dirichletLeft dirichletRight`
//! per dimension; then per point `dim`, `l_0 i_0 l_1 i_1 ...` and a leaf
//! flag; `linearBoundary` adds its boundary level (which must be 1, SG++'s
//! default). Coefficient `k` belongs to point `k` in file order. The point set
//! is a regular grid in any order for [`import`], and any set closed under
//! hierarchical parents for [`import_adaptive`]; the bounding box must be
//! the unit cube (place the cube in the world with the scene's `world_box`
//! instead). Grids of 2 to 10 dimensions go through [`import_nd`] and
//! [`export_nd`] (the same parser and writer, checked against SG++ by
//! `scripts/sgpp-nd-fixtures.py`).

use crate::nd::{NdError, NdPoint, MAX_POINTS};
use crate::regular::{GridPoint, RegularGrid, DIM, MAX_LEVEL};
use crate::{AdaptiveError, AdaptiveGrid, Basis};

mod nd;
pub use nd::{export_nd, import_nd};

/// Why SG++ text could not be imported, naming the problem and where.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SgppError {
    #[error("the SG++ grid text ends early: expected {0}")]
    Truncated(&'static str),
    #[error("SG++ grid text: {what} {token:?} is not a valid number")]
    Number { what: &'static str, token: String },
    #[error("SG++ grid type {0:?} is not supported: this build imports `linear`, `linearBoundary` and `modlinear` grids")]
    Basis(String),
    #[error("the linearBoundary grid has boundary level {0}; this build reads boundary level 1 (SG++'s default)")]
    BoundaryLevel(u64),
    #[error("this is SG++ coefficient text (a DataVector), not a grid: give the grid file first, then the coefficients")]
    SwappedFiles,
    #[error("SG++ serialization version {0} is not supported: this build reads version 9 (SG++ 3.x); re-serialize the grid with a current SG++")]
    Version(u64),
    #[error("the grid is {0}-dimensional; sparsecast renders 3D grids")]
    Dimension(u64),
    #[error("the bounding box is not the unit cube in dimension {0} (got {1}); place the cube in the world with the scene's world_box instead")]
    BoundingBox(usize, String),
    #[error("point {point}: {problem}")]
    Point { point: usize, problem: String },
    #[error("the {points} points are not a regular sparse grid: a level-{level} regular grid has {expected} points with |l|_1 <= {max_sum}, level 0 counted as 1 (import it as an adaptive grid)")]
    NotRegular {
        points: usize,
        level: u32,
        expected: usize,
        max_sum: u32,
    },
    #[error("the coefficient text is not an SG++ DataVector `[v0, v1, ...]`")]
    VectorSyntax,
    #[error("coefficient {index} {token:?} is not a finite number")]
    Coefficient { index: usize, token: String },
    #[error("{grid} grid points but {coefficients} coefficients")]
    CountMismatch { grid: usize, coefficients: usize },
    #[error("the grid is {0}-dimensional; d-dimensional grids have 2 to {max} dimensions", max = crate::nd::MAX_DIM)]
    NdDimension(u64),
    #[error("the header announces {0} points, more than the {MAX_POINTS} a grid may hold")]
    TooManyPoints(u64),
    #[error(transparent)]
    Adaptive(#[from] AdaptiveError),
    #[error(transparent)]
    Nd(#[from] NdError),
}

struct Tokens<'a>(std::str::SplitWhitespace<'a>);

impl Tokens<'_> {
    fn text(&mut self, what: &'static str) -> Result<&str, SgppError> {
        self.0.next().ok_or(SgppError::Truncated(what))
    }

    fn int(&mut self, what: &'static str) -> Result<u64, SgppError> {
        let token = self.text(what)?;
        token.parse().map_err(|_| SgppError::Number {
            what,
            token: token.into(),
        })
    }

    fn float(&mut self, what: &'static str) -> Result<f64, SgppError> {
        let token = self.text(what)?;
        token.parse().map_err(|_| SgppError::Number {
            what,
            token: token.into(),
        })
    }
}

/// A regular grid from SG++'s grid text and its coefficients (the
/// hierarchical surpluses, as SG++ holds them).
pub fn import(grid_text: &str, coefficients_text: &str) -> Result<RegularGrid, SgppError> {
    let (basis, points, values) = parse(grid_text, coefficients_text)?;
    let max_sum = points
        .iter()
        .map(GridPoint::effective_level_sum)
        .max()
        .unwrap_or(DIM as u32);
    let level = max_sum.saturating_sub(DIM as u32 - 1).max(1);
    let expected = RegularGrid::points_at_level(basis, level).unwrap_or(usize::MAX);
    if level > MAX_LEVEL || expected != points.len() {
        return Err(SgppError::NotRegular {
            points: points.len(),
            level,
            expected,
            max_sum: level + DIM as u32 - 1,
        });
    }
    let mut surpluses = vec![0.0; expected];
    let mut seen = vec![false; expected];
    let shape = RegularGrid::empty(basis, level).expect("level checked");
    for (k, (point, value)) in points.iter().zip(values).enumerate() {
        let position = shape.position_of(*point).ok_or_else(|| SgppError::Point {
            point: k,
            problem: format!("{point:?} is not a point of the regular grid"),
        })?;
        if std::mem::replace(&mut seen[position], true) {
            return Err(SgppError::Point {
                point: k,
                problem: format!("{point:?} appears twice"),
            });
        }
        surpluses[position] = value;
    }
    Ok(RegularGrid::from_surpluses(basis, level, surpluses).expect("count and values checked"))
}

/// An adaptive grid from SG++'s grid text and its coefficients: any point
/// set closed under hierarchical parents, as SG++'s refinement makes them.
pub fn import_adaptive(
    grid_text: &str,
    coefficients_text: &str,
) -> Result<AdaptiveGrid, SgppError> {
    let (basis, points, values) = parse(grid_text, coefficients_text)?;
    Ok(AdaptiveGrid::from_points(basis, &points, &values)?)
}

/// The basis, the points and their coefficients, as many of each.
fn parse(
    grid_text: &str,
    coefficients_text: &str,
) -> Result<(Basis, Vec<GridPoint>, Vec<f64>), SgppError> {
    let (basis, points) = parse_points(grid_text)?;
    let values = coefficients_of(points.len(), coefficients_text)?;
    Ok((basis, points, values))
}

/// The coefficients of a grid of `points` points, one each.
fn coefficients_of(points: usize, text: &str) -> Result<Vec<f64>, SgppError> {
    let values = parse_vector(text)?;
    if values.len() != points {
        return Err(SgppError::CountMismatch {
            grid: points,
            coefficients: values.len(),
        });
    }
    Ok(values)
}

fn parse_points(text: &str) -> Result<(Basis, Vec<GridPoint>), SgppError> {
    let three = |dim| match dim == DIM as u64 {
        true => Ok(DIM),
        false => Err(SgppError::Dimension(dim)),
    };
    let (basis, _, points) = parse_nd_points(text, three)?;
    let points = (points.iter())
        .map(|p| GridPoint {
            level: std::array::from_fn(|j| p.level[j]),
            index: std::array::from_fn(|j| p.index[j]),
        })
        .collect();
    Ok((basis, points))
}

/// The basis, the dimension (as `dimension` accepts it) and the points of
/// SG++'s grid text, in file order: what the 3D and the d-dimensional
/// imports share. The point count is checked against what the text can hold
/// and against [`MAX_POINTS`] before anything is allocated for it.
fn parse_nd_points(
    text: &str,
    dimension: impl Fn(u64) -> Result<usize, SgppError>,
) -> Result<(Basis, usize, Vec<NdPoint>), SgppError> {
    let mut tokens = Tokens(text.split_whitespace());
    let name = tokens.text("the grid type")?;
    if name.starts_with('[') {
        return Err(SgppError::SwappedFiles);
    }
    let basis = Basis::from_sgpp_name(name).ok_or_else(|| SgppError::Basis(name.into()))?;
    let version = tokens.int("the serialization version")?;
    if version != 9 {
        return Err(SgppError::Version(version));
    }
    let dim = dimension(tokens.int("the dimension")?)?;
    let count = tokens.int("the number of points")?;
    // Each point takes 2 + 2 dim tokens: a count the text cannot hold is
    // refused before anything is allocated for it.
    if count > (text.len() / (2 + 4 * dim)) as u64 {
        return Err(SgppError::Truncated(
            "as many points as the header announces",
        ));
    }
    if count > MAX_POINTS as u64 {
        return Err(SgppError::TooManyPoints(count));
    }
    if tokens.int("the bounding-box flag")? != 0 {
        return Err(SgppError::BoundingBox(0, "a stretched grid".into()));
    }
    for j in 0..dim {
        let entry = [
            tokens.float("a bounding-box left end")?,
            tokens.float("a bounding-box right end")?,
            tokens.float("a Dirichlet flag")?,
            tokens.float("a Dirichlet flag")?,
        ];
        if entry != [0.0, 1.0, 0.0, 0.0] {
            return Err(SgppError::BoundingBox(j, format!("{entry:?}")));
        }
    }
    let points = (0..count as usize)
        .map(|k| {
            let bad = |problem: String| SgppError::Point { point: k, problem };
            if tokens.int("a point's dimension")? != dim as u64 {
                return Err(bad(format!("its dimension is not {dim}")));
            }
            let mut point = NdPoint::default();
            for j in 0..dim {
                let (l, i) = (tokens.int("a level")?, tokens.int("an index")?);
                if !basis.has_point(l, i) {
                    return Err(bad(format!(
                        "level {l} and index {i} in dimension {j} are not a point of the {basis} basis ({})",
                        match basis.has_boundary_points() {
                            true => format!("levels 1 to {MAX_LEVEL} with odd indices below 2^level, or level 0 with index 0 or 1"),
                            false => format!("levels 1 to {MAX_LEVEL}, odd indices below 2^level"),
                        }
                    )));
                }
                (point.level[j], point.index[j]) = (l as u8, i as u32);
            }
            if tokens.int("a leaf flag")? > 1 {
                return Err(bad("its leaf flag is not 0 or 1".into()));
            }
            Ok(point)
        })
        .collect::<Result<Vec<_>, _>>()?;
    if basis.has_boundary_points() {
        let boundary_level = tokens.int("the boundary level")?;
        if boundary_level != 1 {
            return Err(SgppError::BoundaryLevel(boundary_level));
        }
    }
    Ok((basis, dim, points))
}

/// The values of an SG++ DataVector's text, `[v0, v1, ...]`.
pub fn parse_vector(text: &str) -> Result<Vec<f64>, SgppError> {
    let inner = text
        .trim()
        .strip_prefix('[')
        .and_then(|t| t.strip_suffix(']'))
        .ok_or(SgppError::VectorSyntax)?;
    if inner.trim().is_empty() {
        return Ok(Vec::new());
    }
    inner
        .split(',')
        .enumerate()
        .map(|(index, token)| {
            let token = token.trim();
            match token.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(SgppError::Coefficient {
                    index,
                    token: token.into(),
                }),
            }
        })
        .collect()
}

/// SG++'s grid text and coefficient text for `grid`, as SG++ 3.x writes
/// them (points in this crate's storage order).
pub fn export(grid: &RegularGrid) -> (String, String) {
    let finest = grid.level() + DIM as u32 - 1;
    let points: Vec<GridPoint> = (0..grid.num_points()).map(|p| grid.point_at(p)).collect();
    // SG++ marks the finest interior points of a regular grid as leaves.
    let leaf =
        |point: &GridPoint| !point.level.contains(&0) && point.effective_level_sum() == finest;
    let points = points.iter().map(|p| (nd_point(p), leaf(p)));
    write(grid.basis(), DIM, points, grid.coefficients())
}

/// SG++'s grid text and coefficient text for an adaptive grid, points in
/// its order, leaves marked.
pub fn export_adaptive(grid: &AdaptiveGrid) -> (String, String) {
    let points = grid.points().iter().map(|p| (nd_point(p), grid.is_leaf(p)));
    write(grid.basis(), DIM, points, grid.coefficients())
}

/// The 3D point as a d-dimensional one (dimensions past 3 unused).
fn nd_point(point: &GridPoint) -> NdPoint {
    let mut nd = NdPoint::default();
    nd.level[..DIM].copy_from_slice(&point.level);
    nd.index[..DIM].copy_from_slice(&point.index);
    nd
}

/// SG++'s texts for `points` (each with its leaf flag) in `dim` dimensions
/// and their coefficients: what the 3D and the d-dimensional exports share.
fn write(
    basis: Basis,
    dim: usize,
    points: impl ExactSizeIterator<Item = (NdPoint, bool)>,
    coefficients: &[f64],
) -> (String, String) {
    let mut text = format!("{}\n9 {dim} {}\n0\n", basis.sgpp_name(), points.len());
    text.push_str(&"0.000000e+00 1.000000e+00 0 0 ".repeat(dim));
    text.push('\n');
    for (point, leaf) in points {
        text.push_str(&format!("{dim}\n"));
        for j in 0..dim {
            text.push_str(&format!("{} {} ", point.level[j], point.index[j]));
        }
        text.push_str(&format!("\n{}\n", leaf as u8));
    }
    if basis.has_boundary_points() {
        text.push_str("1\n");
    }
    let mut vector = String::from("[");
    for (k, value) in coefficients.iter().enumerate() {
        if k > 0 {
            vector.push_str(if k % 20 == 0 { ", \n" } else { ", " });
        }
        vector.push_str(&scientific(*value));
    }
    vector.push(']');
    (text, vector)
}

/// `%.20e` as C++ writes it: 21 significant digits (enough to round-trip
/// any f64) and a signed exponent of at least two digits.
fn scientific(value: f64) -> String {
    let text = format!("{value:.20e}");
    let (mantissa, exponent) = text.split_once('e').expect("{:e} has an exponent");
    let exponent: i32 = exponent.parse().expect("an integer exponent");
    let sign = if exponent < 0 { '-' } else { '+' };
    format!("{mantissa}e{sign}{:02}", exponent.abs())
}

#[cfg(test)]
mod tests {
    use super::*;

    const GRID: &str = include_str!("../tests/fixtures/linear-l4.grid");
    const ALPHA: &str = include_str!("../tests/fixtures/linear-l4.alpha");
    const EVALS: &str = include_str!("../tests/fixtures/linear-l4.evals");

    /// SG++'s grid, coefficients and values at five points, per basis.
    const MADE_BY_SGPP: [(Basis, &str, &str, &str, u32, usize); 3] = [
        (Basis::Linear, GRID, ALPHA, EVALS, 4, 111),
        (
            Basis::LinearBoundary,
            include_str!("../tests/fixtures/linearBoundary-l3.grid"),
            include_str!("../tests/fixtures/linearBoundary-l3.alpha"),
            include_str!("../tests/fixtures/linearBoundary-l3.evals"),
            3,
            225,
        ),
        (
            Basis::ModLinear,
            include_str!("../tests/fixtures/modlinear-l3.grid"),
            include_str!("../tests/fixtures/modlinear-l3.alpha"),
            include_str!("../tests/fixtures/modlinear-l3.evals"),
            3,
            31,
        ),
    ];

    #[test]
    fn a_grid_made_by_sgpp_evaluates_as_sgpp_evaluates_it() {
        for (basis, grid, alpha, evals, level, points) in MADE_BY_SGPP {
            let grid = import(grid, alpha).unwrap();
            assert_eq!(
                (grid.basis(), grid.level(), grid.num_points()),
                (basis, level, points)
            );
            for line in evals.lines() {
                let v: Vec<f64> = line
                    .split_whitespace()
                    .map(|t| t.parse().unwrap())
                    .collect();
                let ours = grid.evaluate([v[0], v[1], v[2]]);
                assert!(
                    (ours - v[3]).abs() <= 1e-13 * v[3].abs().max(1.0),
                    "{basis} {line}: {ours}"
                );
            }
        }
    }

    /// Our hierarchization and evaluation against SG++'s, on grids we both
    /// build from the same function, for each basis: levels 2 to 10, smooth,
    /// kinked and discontinuous, at grid points, on dyadic planes, faces,
    /// edges and corners, at 1 - 2^-20 and at the next float after 0.5.
    /// Tolerance: 1e-12 of the grid's value range.
    #[test]
    fn hierarchization_and_evaluation_agree_with_sgpp_at_hard_points() {
        for (basis, csv) in [
            (
                Basis::Linear,
                include_str!("../tests/fixtures/linear-hard-points.csv"),
            ),
            (
                Basis::LinearBoundary,
                include_str!("../tests/fixtures/linearBoundary-hard-points.csv"),
            ),
            (
                Basis::ModLinear,
                include_str!("../tests/fixtures/modlinear-hard-points.csv"),
            ),
        ] {
            agrees_at_hard_points(basis, csv);
        }
    }

    fn agrees_at_hard_points(basis: Basis, csv: &str) {
        let mut grids = std::collections::HashMap::new();
        let mut checked = 0;
        for line in csv.lines().filter(|l| !l.starts_with('#')) {
            let fields: Vec<&str> = line.split(',').collect();
            let (name, level) = (fields[0], fields[1].parse::<u32>().unwrap());
            let [x, y, z, sgpp] = std::array::from_fn(|k| fields[2 + k].parse::<f64>().unwrap());
            let (grid, range) = grids.entry((name, level)).or_insert_with(|| {
                let f = crate::analytic::by_name(name).unwrap();
                let grid = RegularGrid::sample(basis, level, f, |_, _| {}).unwrap();
                let mut nodal = grid.clone();
                nodal.dehierarchize();
                let values = nodal.coefficients();
                let high = values.iter().cloned().fold(f64::MIN, f64::max);
                let low = values.iter().cloned().fold(f64::MAX, f64::min);
                (grid, (high - low).max(f64::MIN_POSITIVE))
            });
            let ours = grid.evaluate([x, y, z]);
            assert!(
                (ours - sgpp).abs() <= 1e-12 * *range,
                "{basis} {name} level {level} at ({x}, {y}, {z}): {ours} against SG++ {sgpp}"
            );
            checked += 1;
        }
        assert_eq!(checked, 3 * 9 * 16);
    }

    #[test]
    fn export_then_import_is_bit_exact_and_looks_like_sgpp() {
        let grid = import(GRID, ALPHA).unwrap();
        let (text, vector) = export(&grid);
        let again = import(&text, &vector).unwrap();
        let bits = |g: &RegularGrid| {
            g.coefficients()
                .iter()
                .map(|c| c.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&again), bits(&grid));
        assert!(text.starts_with("linear\n9 3 111\n0\n0.000000e+00 1.000000e+00 0 0 "));
        assert_eq!(
            scientific(3.389_340_620_080_999_7),
            "3.38934062008099967755e+00"
        );
        assert_eq!(scientific(-4.2e-12), "-4.19999999999999987513e-12");
        assert_eq!(vector.lines().count(), 111usize.div_ceil(20));
    }

    #[test]
    fn what_cannot_be_imported_is_named() {
        let error = |grid: &str, alpha: &str| import(grid, alpha).unwrap_err().to_string();
        let truncated = GRID.replacen("linear", "linearTruncatedBoundary", 1);
        assert!(error(&truncated, ALPHA).contains("\"linearTruncatedBoundary\" is not supported"));
        // A boundary point is not a point of the interior bases.
        let boundary = GRID.replacen("\n3\n1 1 1 1 1 1 \n", "\n3\n0 1 1 1 1 1 \n", 1);
        assert_ne!(boundary, GRID);
        assert!(error(&boundary, ALPHA)
            .contains("level 0 and index 1 in dimension 0 are not a point of the linear basis"));
        let grid = boundary.replacen("linear", "linearBoundary", 1);
        assert!(error(&grid, ALPHA).contains("ends early: expected the boundary level"));
        let deeper = format!("{}\n2\n", grid.trim_end());
        assert!(error(&deeper, ALPHA).contains("boundary level 2"));
        assert!(error(&GRID.replacen("9 3 111", "7 3 111", 1), ALPHA).contains("version 7"));
        assert!(error(&GRID.replacen("9 3 111", "9 2 111", 1), ALPHA).contains("2-dimensional"));
        assert!(error(&GRID.replacen("9 3 111", "9 3 99999999", 1), ALPHA).contains("ends early"));
        assert!(error(&GRID[..GRID.len() / 2], ALPHA).contains("ends early"));
        let boxed = GRID.replacen("0.000000e+00 1.000000e+00", "0.000000e+00 2.000000e+00", 1);
        assert!(error(&boxed, ALPHA).contains("bounding box"));
        // Drop the last point: 110 points are no regular grid.
        let cut = GRID
            .trim_end()
            .rsplitn(4, '\n')
            .last()
            .unwrap()
            .replacen("111", "110", 1);
        let fewer: Vec<&str> = ALPHA.trim_end_matches(']').rsplitn(2, ',').collect();
        assert!(error(&cut, &format!("{}]", fewer[1])).contains("not a regular sparse grid"));
        assert!(error(GRID, "[1.0, 2.0]").contains("111 grid points but 2 coefficients"));
        assert!(error(ALPHA, GRID).contains("give the grid file first"));
        assert!(error(GRID, "1.0, 2.0").contains("DataVector"));
        assert!(error(GRID, &ALPHA.replacen("e+00", "e+999", 1)).contains("coefficient 0"));
        let even = GRID.replacen("\n2 1 1 1 1 1 \n", "\n2 2 1 1 1 1 \n", 1);
        assert!(error(&even, ALPHA).contains("point 1"));
        let twice = GRID.replacen("\n2 3 1 1 1 1 \n", "\n2 1 1 1 1 1 \n", 1);
        assert!(error(&twice, ALPHA).contains("appears twice"));
    }
}
