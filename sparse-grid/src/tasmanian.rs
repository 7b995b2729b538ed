//! Tasmanian's grid files (`TasmanianSparseGrid::write`, ASCII or binary),
//! for local polynomial grids of order 1 in 3 dimensions with 1 output and
//! the rules `localp-zero` (SG++'s `linear`: [`Basis::Linear`]) and
//! `localp-boundary` (SG++'s `linearBoundary`: [`Basis::LinearBoundary`]).
//! Read from Tasmanian 8.2's source (`TasmanianSparseGrid.cpp`,
//! `tsgGridLocalPolynomial.hpp/.cpp`, `tsgIndexSets`, `tsgIOHelpers.hpp`,
//! `tsgRuleLocalPolynomial.hpp`) and checked against files Tasmanian 8.2
//! writes: `scripts/tasmanian-fixtures.py` made the fixtures in
//! `tests/fixtures` and Tasmanian's `evaluate` values at hard points.
//!
//! Layout. ASCII: `TASMANIAN SG <version>`, `WARNING: do not edit this
//! manually`, the grid type (`localpolynomial`); binary: `TSG5` and the type
//! byte `p`. Then, as whitespace-separated text (`%.17e` for doubles) or
//! `int32`/`f64` in the writer's byte order (read as little-endian):
//! dimensions, outputs, order, top
//! level; the rule (its name, or its code: `localp` 37, `localp-zero` 38,
//! `semi-localp` 39, `localp-boundary` 42); flagged blocks (text `1`/`0`,
//! binary `y`/`n`): the loaded points as a multi-index set (`d`, `n`, then
//! `d * n` 1D indices, point-major); in ASCII the surpluses (`n * outputs`)
//! then the needed points, in binary the other way round; the parents
//! (`d * n` per parent slot); the tree (`roots` count, roots, `n + 1`
//! offsets, then as many children as the last offset says); the nodal
//! values (`outputs`, `n`, flag, `n * outputs`). Then the domain (`custom` and `a_j b_j` per axis, or
//! `canonical`; binary `y`, `a[d]`, `b[d]` or `n`), the conformal map
//! (`asinconformal`/`nonconformal`, `a`/`n`), level limits, the
//! construction state (`constructing`/`static`, `c`/`s`) and the end
//! (`TASMANIAN SG end`, binary `e`).
//!
//! Mapping. A 1D index `p` of `localp-zero` is level `L = floor(log2(p +
//! 1))`, node `(2k + 1) 2^-L - 1` on `[-1, 1]` with `k = p + 1 - 2^L`, and
//! hat `1 - |2^L (x + 3) - 3 - 2p|`: on the unit interval that is SG++'s
//! level `L + 1`, index `2k + 1`. `localp-boundary`'s indices 0 and 1 are
//! the ends `x = -1, 1` with the functions `(1 - x) / 2`, `(1 + x) / 2`
//! (SG++'s level 0, indices 0 and 1), 2 is the centre (level 1, index 1), and
//! `p >= 3` is level `L = floor(log2(p - 1)) + 1`, index `2p - 1 - 2^L`.
//! The basis functions are SG++'s, and Tasmanian evaluates the sum of
//! surplus times basis function over its loaded points (`walkTree`), so the
//! file's surpluses are sparsecast's coefficients as they stand, with no
//! hierarchization; the file's nodal values are skipped (after
//! `removePointsByHierarchicalCoefficient` they no longer match the
//! surpluses). Needed points of a pending refinement are not imported
//! (Tasmanian does not evaluate them either).
//! Tasmanian's classic refinement and point removal can leave a point
//! without one of its hierarchical ancestors; this import adds each missing
//! ancestor with surplus 0 (the interpolant is unchanged) and counts them.
//!
//! Hostile input: every count is checked against what is left of the
//! file before anything is allocated for it, and every problem is named.

use crate::adaptive::parents;
use crate::regular::{GridPoint, RegularGrid, DIM, MAX_LEVEL};
use crate::{AdaptiveError, AdaptiveGrid, Basis, Grid};
use std::collections::HashSet;

/// A Tasmanian grid as sparsecast holds it: the interpolant on the unit
/// cube, and the box Tasmanian's domain is (lower and upper end per axis).
#[derive(Clone, Debug)]
pub struct TasmanianImport {
    pub grid: Grid,
    /// Per axis `[lower, upper]`: `[-1, 1]` (Tasmanian's canonical domain)
    /// or the file's domain transform. `x` there is `lower + u (upper -
    /// lower)` of the grid's unit-cube coordinate `u`.
    pub domain: [[f64; 2]; 3],
    pub rule: TasmanianRule,
    /// Tasmanian's depth: the largest sum over the dimensions of a point's
    /// Tasmanian levels.
    pub depth: u32,
    /// The points Tasmanian holds (loaded points).
    pub points: usize,
    /// Hierarchical ancestors Tasmanian lacked, added with surplus 0.
    pub zero_ancestors: usize,
    /// Whether the file was binary (else ASCII).
    pub binary: bool,
    /// Points Tasmanian asks for next (a pending refinement); not imported.
    pub needed: usize,
}

impl TasmanianImport {
    /// The unit-cube coordinate `(x - lower) / (upper - lower)` of a point
    /// `x` of the domain.
    pub fn to_unit(&self, x: [f64; DIM]) -> [f64; DIM] {
        std::array::from_fn(|j| {
            let [a, b] = self.domain[j];
            (x[j] - a) / (b - a)
        })
    }

    /// The interpolant at a point of the domain, as Tasmanian's `evaluate`
    /// gives it there; 0 outside (where Tasmanian extrapolates its
    /// boundary functions). A coordinate that rounding put within 1e-12
    /// outside the unit cube counts as on its face.
    pub fn evaluate(&self, x: [f64; DIM]) -> f64 {
        let u = self.to_unit(x).map(|u| match u {
            _ if (-1e-12..0.0).contains(&u) => 0.0,
            _ if u > 1.0 && u <= 1.0 + 1e-12 => 1.0,
            _ => u,
        });
        self.grid.evaluate(u)
    }
}

/// The two rules this import reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TasmanianRule {
    /// `localp-zero`: zero on the boundary, SG++'s `linear`.
    LocalpZero,
    /// `localp-boundary`: SG++'s `linearBoundary`.
    LocalpBoundary,
}

impl TasmanianRule {
    pub fn name(self) -> &'static str {
        match self {
            TasmanianRule::LocalpZero => "localp-zero",
            TasmanianRule::LocalpBoundary => "localp-boundary",
        }
    }

    pub fn basis(self) -> Basis {
        match self {
            TasmanianRule::LocalpZero => Basis::Linear,
            TasmanianRule::LocalpBoundary => Basis::LinearBoundary,
        }
    }

    /// Parent slots per dimension in Tasmanian's parents block.
    fn max_parents(self) -> usize {
        match self {
            TasmanianRule::LocalpZero => 1,
            TasmanianRule::LocalpBoundary => 2,
        }
    }

    /// Tasmanian's 1D index `p` as sparsecast's `(level, index)` and
    /// Tasmanian's level, or why it is no point.
    fn point(self, p: i32) -> std::result::Result<(u8, u32, u32), &'static str> {
        if p < 0 {
            return Err("is negative");
        }
        let p = p as u64;
        let (level, index, tasmanian_level) = match self {
            TasmanianRule::LocalpZero => {
                let big = 63 - (p + 1).leading_zeros() as u64;
                (big + 1, 2 * p + 3 - (2 << big), big)
            }
            TasmanianRule::LocalpBoundary => match p {
                0 | 1 => (0, p, 0),
                _ => {
                    let level = 64 - (p - 1).leading_zeros() as u64;
                    (level, 2 * p - (1 << level) - 1, level)
                }
            },
        };
        if level > MAX_LEVEL as u64 {
            return Err("is finer than sparsecast's finest level 20");
        }
        Ok((level as u8, index as u32, tasmanian_level as u32))
    }
}

/// Why a Tasmanian file could not be imported, naming the problem.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TasmanianError {
    #[error("not a Tasmanian grid file: it starts with neither \"TASMANIAN SG\" (ASCII) nor \"TSG\" (binary)")]
    NotTasmanian,
    #[error("binary Tasmanian format version {0:?} is not supported: this build reads \"TSG5\" (Tasmanian 5 to 8.2)")]
    BinaryVersion(char),
    #[error("Tasmanian ASCII format version {0:?} is not supported: this build reads versions 7.0 to 8.x (checked against 8.2)")]
    AsciiVersion(String),
    #[error("the Tasmanian file ends early: expected {0}")]
    Truncated(&'static str),
    #[error("Tasmanian file: {what} {token:?} is not a valid number")]
    Number { what: &'static str, token: String },
    #[error("Tasmanian file: expected {expected}, found {found:?}")]
    Syntax {
        expected: &'static str,
        found: String,
    },
    #[error("the file holds a Tasmanian {0} grid; this build imports local polynomial grids (makeLocalPolynomialGrid) of order 1")]
    GridType(String),
    #[error("the Tasmanian grid is {0}-dimensional; sparsecast imports 3D grids")]
    Dimensions(i32),
    #[error("the Tasmanian grid has {0} outputs; this build imports grids with 1 output")]
    Outputs(i32),
    #[error("the Tasmanian grid has order {0}; this build imports order 1 (piecewise linear)")]
    Order(i32),
    #[error("the Tasmanian rule is {0}; this build imports localp-zero (SG++ linear) and localp-boundary (SG++ linearBoundary) (localp and semi-localp have another hierarchy)")]
    Rule(String),
    #[error("the Tasmanian grid has an asin conformal map (setConformalTransformASIN); this build imports grids without conformal maps")]
    ConformalMap,
    #[error("the Tasmanian grid is under dynamic construction (beginConstruction); call finishConstruction() before writing it")]
    Construction,
    #[error("the Tasmanian grid has no loaded values ({needed} points needed): load them with loadNeededValues() before writing it")]
    NoValues { needed: usize },
    #[error("the Tasmanian grid has {points} loaded points but no hierarchical surpluses")]
    NoSurpluses { points: usize },
    #[error("Tasmanian file: {what} {count} is impossible: {problem}")]
    Count {
        what: &'static str,
        count: i64,
        problem: &'static str,
    },
    #[error("Tasmanian file: {what} is {found}, expected {expected}")]
    Mismatch {
        what: &'static str,
        found: i64,
        expected: i64,
    },
    #[error("Tasmanian point {point}: the 1D index {index} in dimension {dimension} {problem}")]
    Point {
        point: usize,
        dimension: usize,
        index: i32,
        problem: &'static str,
    },
    #[error("Tasmanian point {point} appears twice")]
    Repeated { point: usize },
    #[error("the surplus of Tasmanian point {point} is {value}, not a finite number")]
    Surplus { point: usize, value: f64 },
    #[error("the Tasmanian domain in dimension {axis} is [{lower}, {upper}]: it must be finite with lower < upper")]
    Domain { axis: usize, lower: f64, upper: f64 },
    #[error("{0} bytes follow the end of the Tasmanian grid")]
    Trailing(usize),
    #[error("the Tasmanian points lack {missing}+ hierarchical ancestors, more than the {limit} this import adds (with surplus 0) for {points} points")]
    Ancestors {
        missing: usize,
        limit: usize,
        points: usize,
    },
    #[error(transparent)]
    Adaptive(#[from] AdaptiveError),
}

type Result<T> = std::result::Result<T, TasmanianError>;

/// Rule names by Tasmanian's binary code (`IO::getIntRuleMap`).
const RULES: [&str; 43] = [
    "none",
    "clenshaw-curtis",
    "clenshaw-curtis-zero",
    "chebyshev",
    "chebyshev-odd",
    "gauss-legendre",
    "gauss-legendre-odd",
    "gauss-patterson",
    "leja",
    "leja-odd",
    "rleja",
    "rleja-double2",
    "rleja-double4",
    "rleja-odd",
    "rleja-shifted",
    "rleja-shifted-even",
    "rleja-shifted-double",
    "max-lebesgue",
    "max-lebesgue-odd",
    "min-lebesgue",
    "min-lebesgue-odd",
    "min-delta",
    "min-delta-odd",
    "gauss-chebyshev1",
    "gauss-chebyshev1-odd",
    "gauss-chebyshev2",
    "gauss-chebyshev2-odd",
    "fejer2",
    "gauss-gegenbauer",
    "gauss-gegenbauer-odd",
    "gauss-jacobi",
    "gauss-jacobi-odd",
    "gauss-laguerre",
    "gauss-laguerre-odd",
    "gauss-hermite",
    "gauss-hermite-odd",
    "custom-tabulated",
    "localp",
    "localp-zero",
    "semi-localp",
    "wavelet",
    "fourier",
    "localp-boundary",
];

/// What the grid part of the file reads from, ASCII or binary.
trait Source {
    fn int(&mut self, what: &'static str) -> Result<i32>;
    fn float(&mut self, what: &'static str) -> Result<f64>;
    fn flag(&mut self, what: &'static str) -> Result<bool>;
    fn rule(&mut self) -> Result<String>;
    /// Refuses `count` items of `bytes` bytes each (binary) if the rest of
    /// the file cannot hold them.
    fn room(&self, what: &'static str, count: i64, bytes: usize) -> Result<usize>;
    /// Skips `count` items already checked by [`Source::room`].
    fn skip(&mut self, what: &'static str, count: usize, bytes: usize) -> Result<()>;
}

fn count_problem(what: &'static str, count: i64, problem: &'static str) -> TasmanianError {
    TasmanianError::Count {
        what,
        count,
        problem,
    }
}

struct Ascii<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Ascii<'a> {
    fn token(&mut self, what: &'static str) -> Result<&'a str> {
        let rest = &self.bytes[self.at..];
        let start = rest
            .iter()
            .position(|b| !b.is_ascii_whitespace())
            .ok_or(TasmanianError::Truncated(what))?;
        let len = rest[start..]
            .iter()
            .position(|b| b.is_ascii_whitespace())
            .unwrap_or(rest.len() - start);
        self.at += start + len;
        let token = &rest[start..start + len];
        std::str::from_utf8(token).map_err(|_| TasmanianError::Syntax {
            expected: what,
            found: String::from_utf8_lossy(token).into(),
        })
    }

    fn keyword(&mut self, expected: &'static str) -> Result<()> {
        match self.token(expected)? {
            t if t == expected => Ok(()),
            t => Err(TasmanianError::Syntax {
                expected,
                found: t.into(),
            }),
        }
    }

    fn parse<T: std::str::FromStr>(&mut self, what: &'static str) -> Result<T> {
        let token = self.token(what)?;
        token.parse().map_err(|_| TasmanianError::Number {
            what,
            token: token.chars().take(40).collect(),
        })
    }
}

impl Source for Ascii<'_> {
    fn int(&mut self, what: &'static str) -> Result<i32> {
        self.parse(what)
    }

    fn float(&mut self, what: &'static str) -> Result<f64> {
        self.parse(what)
    }

    fn flag(&mut self, what: &'static str) -> Result<bool> {
        match self.token(what)? {
            "0" => Ok(false),
            "1" => Ok(true),
            t => Err(TasmanianError::Syntax {
                expected: what,
                found: t.chars().take(40).collect(),
            }),
        }
    }

    fn rule(&mut self) -> Result<String> {
        Ok(self.token("the rule")?.chars().take(40).collect())
    }

    fn room(&self, what: &'static str, count: i64, _bytes: usize) -> Result<usize> {
        // Each number is at least one character and a separator.
        let left = (self.bytes.len() - self.at) as i64;
        if count < 0 {
            return Err(count_problem(what, count, "it is negative"));
        }
        if count > (left + 1) / 2 {
            return Err(count_problem(
                what,
                count,
                "the rest of the file is shorter",
            ));
        }
        Ok(count as usize)
    }

    fn skip(&mut self, what: &'static str, count: usize, _bytes: usize) -> Result<()> {
        for _ in 0..count {
            self.token(what)?;
        }
        Ok(())
    }
}

struct Binary<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Binary<'a> {
    fn take<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N]> {
        let chunk = self
            .bytes
            .get(self.at..self.at + N)
            .ok_or(TasmanianError::Truncated(what))?;
        self.at += N;
        Ok(chunk.try_into().expect("N bytes"))
    }

    fn byte(&mut self, what: &'static str) -> Result<u8> {
        Ok(self.take::<1>(what)?[0])
    }
}

impl Source for Binary<'_> {
    fn int(&mut self, what: &'static str) -> Result<i32> {
        Ok(i32::from_le_bytes(self.take(what)?))
    }

    fn float(&mut self, what: &'static str) -> Result<f64> {
        Ok(f64::from_le_bytes(self.take(what)?))
    }

    fn flag(&mut self, what: &'static str) -> Result<bool> {
        match self.byte(what)? {
            b'y' => Ok(true),
            b'n' => Ok(false),
            b => Err(TasmanianError::Syntax {
                expected: what,
                found: (b as char).escape_default().to_string(),
            }),
        }
    }

    fn rule(&mut self) -> Result<String> {
        let code = self.int("the rule")?;
        Ok(match RULES.get(code as usize) {
            Some(name) => name.to_string(),
            None => format!("code {code} (unknown)"),
        })
    }

    fn room(&self, what: &'static str, count: i64, bytes: usize) -> Result<usize> {
        let left = (self.bytes.len() - self.at) as i64;
        if count < 0 {
            return Err(count_problem(what, count, "it is negative"));
        }
        if count > left / bytes as i64 {
            return Err(count_problem(
                what,
                count,
                "the rest of the file is shorter",
            ));
        }
        Ok(count as usize)
    }

    fn skip(&mut self, what: &'static str, count: usize, bytes: usize) -> Result<()> {
        let end = self.at + count * bytes;
        if end > self.bytes.len() {
            return Err(TasmanianError::Truncated(what));
        }
        self.at = end;
        Ok(())
    }
}

/// What the grid part of the file holds that the import needs.
struct Base {
    rule: TasmanianRule,
    /// The loaded points' 1D indices, point-major.
    points: Vec<i32>,
    surpluses: Vec<f64>,
    needed: usize,
}

/// A multi-index set: its `d * n` indices (or, with `keep` false, skipped)
/// and `n`.
fn multi_index(src: &mut impl Source, keep: bool, what: &'static str) -> Result<(Vec<i32>, usize)> {
    let d = src.int("a multi-index set's dimension")?;
    if d != DIM as i32 {
        return Err(TasmanianError::Mismatch {
            what: "a multi-index set's dimension",
            found: d as i64,
            expected: DIM as i64,
        });
    }
    let n = src.int(what)?;
    let n = src.room(what, n as i64, 4 * DIM)?;
    if !keep {
        src.skip(what, n * DIM, 4)?;
        return Ok((Vec::new(), n));
    }
    let indices = (0..n * DIM)
        .map(|_| src.int("a point's 1D index"))
        .collect::<Result<Vec<_>>>()?;
    Ok((indices, n))
}

fn read_surpluses(src: &mut impl Source, points: usize) -> Result<Vec<f64>> {
    if !src.flag("the surpluses flag")? {
        return Ok(Vec::new());
    }
    let n = src.room("the number of surpluses", points as i64, 8)?;
    (0..n).map(|_| src.float("a surplus")).collect()
}

fn read_needed(src: &mut impl Source) -> Result<usize> {
    match src.flag("the needed-points flag")? {
        true => Ok(multi_index(src, false, "the number of needed points")?.1),
        false => Ok(0),
    }
}

fn read_base(src: &mut impl Source, ascii: bool) -> Result<Base> {
    let dims = src.int("the number of dimensions")?;
    let outputs = src.int("the number of outputs")?;
    let order = src.int("the order")?;
    let _top_level = src.int("the top level")?;
    let rule = src.rule()?;
    if dims != DIM as i32 {
        return Err(TasmanianError::Dimensions(dims));
    }
    if outputs != 1 {
        return Err(TasmanianError::Outputs(outputs));
    }
    if order != 1 {
        return Err(TasmanianError::Order(order));
    }
    let rule = match rule.as_str() {
        "localp-zero" => TasmanianRule::LocalpZero,
        "localp-boundary" => TasmanianRule::LocalpBoundary,
        _ => return Err(TasmanianError::Rule(rule)),
    };
    let (points, num_points) = match src.flag("the loaded-points flag")? {
        true => multi_index(src, true, "the number of loaded points")?,
        false => (Vec::new(), 0),
    };
    let (surpluses, needed) = if ascii {
        let s = read_surpluses(src, num_points)?;
        (s, read_needed(src)?)
    } else {
        let n = read_needed(src)?;
        (read_surpluses(src, num_points)?, n)
    };
    if src.flag("the parents flag")? {
        let count = (rule.max_parents() * DIM * num_points) as i64;
        let count = src.room("the number of parents", count, 4)?;
        src.skip("the parents", count, 4)?;
    }
    let tree_points = if num_points == 0 { needed } else { num_points };
    let roots = src.int("the number of roots")?;
    let roots = src.room("the number of roots", roots as i64, 4)?;
    if roots > 0 {
        src.skip("the roots", roots, 4)?;
        // n + 1 offsets, the last of which counts the children.
        let offsets = src.room("the tree offsets", tree_points as i64, 4)?;
        src.skip("the tree offsets", offsets, 4)?;
        let children = src.int("the number of tree children")?;
        let children = src.room("the number of tree children", (children as i64).max(1), 4)?;
        src.skip("the tree children", children, 4)?;
    }
    // The values (nodal, not used: the surpluses are what Tasmanian
    // evaluates).
    let value_outputs = src.int("the values' number of outputs")?;
    if value_outputs != outputs {
        return Err(TasmanianError::Mismatch {
            what: "the values' number of outputs",
            found: value_outputs as i64,
            expected: outputs as i64,
        });
    }
    let values = src.int("the number of values")?;
    if values < 0 {
        return Err(count_problem(
            "the number of values",
            values as i64,
            "it is negative",
        ));
    }
    let values = values as usize;
    if src.flag("the values flag")? {
        src.room("the number of values", values as i64, 8)?;
        src.skip("the values", values, 8)?;
    }
    if num_points == 0 {
        return Err(TasmanianError::NoValues { needed });
    }
    if surpluses.is_empty() {
        return Err(TasmanianError::NoSurpluses { points: num_points });
    }
    if values != num_points {
        return Err(TasmanianError::Mismatch {
            what: "the number of values",
            found: values as i64,
            expected: num_points as i64,
        });
    }
    Ok(Base {
        rule,
        points,
        surpluses,
        needed,
    })
}

const CANONICAL: [[f64; 2]; 3] = [[-1.0, 1.0]; 3];

fn read_ascii(bytes: &[u8]) -> Result<(Base, [[f64; 2]; 3])> {
    let mut src = Ascii { bytes, at: 0 };
    src.keyword("TASMANIAN")?;
    src.keyword("SG")?;
    let version = src.token("the version")?;
    let major = version
        .split_once('.')
        .and_then(|(major, minor)| Some((major.parse::<u32>().ok()?, minor.parse::<u32>().ok()?)))
        .map(|(major, _)| major);
    if !matches!(major, Some(7 | 8)) {
        return Err(TasmanianError::AsciiVersion(
            version.chars().take(40).collect(),
        ));
    }
    for word in ["WARNING:", "do", "not", "edit", "this", "manually"] {
        src.keyword(word)?;
    }
    match src.token("the grid type")? {
        "localpolynomial" => {}
        other => return Err(TasmanianError::GridType(other.chars().take(40).collect())),
    }
    let base = read_base(&mut src, true)?;
    let mut domain = CANONICAL;
    let mut end = false;
    match src.token("the domain (custom or canonical)")? {
        "custom" => {
            for axis in domain.iter_mut() {
                *axis = [
                    src.float("a domain's lower end")?,
                    src.float("a domain's upper end")?,
                ];
            }
        }
        "canonical" => {}
        "TASMANIAN" => end = true,
        other => {
            return Err(TasmanianError::Syntax {
                expected: "the domain (custom or canonical)",
                found: other.chars().take(40).collect(),
            })
        }
    }
    if !end {
        match src.token("the conformal map")? {
            "nonconformal" => {}
            "asinconformal" => return Err(TasmanianError::ConformalMap),
            "TASMANIAN" => end = true,
            other => {
                return Err(TasmanianError::Syntax {
                    expected: "the conformal map (nonconformal)",
                    found: other.chars().take(40).collect(),
                })
            }
        }
    }
    if !end {
        match src.token("the level limits")? {
            "unlimited" => {}
            "limited" => {
                for _ in 0..DIM {
                    src.int("a level limit")?;
                }
            }
            "TASMANIAN" => end = true,
            other => {
                return Err(TasmanianError::Syntax {
                    expected: "the level limits (limited or unlimited)",
                    found: other.chars().take(40).collect(),
                })
            }
        }
    }
    if !end {
        match src.token("the construction state")? {
            "static" => {}
            "constructing" => return Err(TasmanianError::Construction),
            "TASMANIAN" => end = true,
            other => {
                return Err(TasmanianError::Syntax {
                    expected: "the construction state (static)",
                    found: other.chars().take(40).collect(),
                })
            }
        }
    }
    if !end {
        src.keyword("TASMANIAN")?;
    }
    src.keyword("SG")?;
    src.keyword("end")?;
    let rest = &bytes[src.at..];
    if !rest.iter().all(u8::is_ascii_whitespace) {
        return Err(TasmanianError::Trailing(rest.len()));
    }
    Ok((base, domain))
}

fn read_binary(bytes: &[u8]) -> Result<(Base, [[f64; 2]; 3])> {
    let mut src = Binary { bytes, at: 3 };
    match src.byte("the format version")? {
        b'5' => {}
        v => return Err(TasmanianError::BinaryVersion(v as char)),
    }
    match src.byte("the grid type")? {
        b'p' => {}
        t => {
            return Err(TasmanianError::GridType(match t {
                b'g' => "global".into(),
                b's' => "sequence".into(),
                b'w' => "wavelet".into(),
                b'f' => "fourier".into(),
                b'e' => "empty".into(),
                _ => format!("(unknown type byte {:?})", t as char),
            }))
        }
    }
    let base = read_base(&mut src, false)?;
    let mut domain = CANONICAL;
    if src.flag("the domain flag")? {
        for axis in &mut domain {
            axis[0] = src.float("a domain's lower end")?;
        }
        for axis in &mut domain {
            axis[1] = src.float("a domain's upper end")?;
        }
    }
    match src.byte("the conformal map flag")? {
        b'n' => {}
        b'a' => return Err(TasmanianError::ConformalMap),
        b => {
            return Err(TasmanianError::Syntax {
                expected: "the conformal map flag",
                found: (b as char).escape_default().to_string(),
            })
        }
    }
    if src.flag("the level limits flag")? {
        src.skip("the level limits", DIM, 4)?;
    }
    match src.byte("the construction flag")? {
        b's' => match src.byte("the end marker")? {
            b'e' => {}
            b => {
                return Err(TasmanianError::Syntax {
                    expected: "the end marker",
                    found: (b as char).escape_default().to_string(),
                })
            }
        },
        b'e' => {}
        b'c' => return Err(TasmanianError::Construction),
        b => {
            return Err(TasmanianError::Syntax {
                expected: "the construction flag",
                found: (b as char).escape_default().to_string(),
            })
        }
    }
    if src.at != bytes.len() {
        return Err(TasmanianError::Trailing(bytes.len() - src.at));
    }
    Ok((base, domain))
}

/// Imports a Tasmanian grid file (ASCII or binary, told apart as Tasmanian
/// does: binary starts with `TSG`).
pub fn import(bytes: &[u8]) -> Result<TasmanianImport> {
    let binary = bytes.starts_with(b"TSG");
    let (base, domain) = if binary {
        read_binary(bytes)?
    } else if bytes.starts_with(b"TASMANIAN") {
        read_ascii(bytes)?
    } else {
        return Err(TasmanianError::NotTasmanian);
    };
    for (axis, &[lower, upper]) in domain.iter().enumerate() {
        if !(lower.is_finite() && upper.is_finite() && lower < upper) {
            return Err(TasmanianError::Domain { axis, lower, upper });
        }
    }
    let rule = base.rule;
    let basis = rule.basis();
    let mut depth = 0;
    let mut points = Vec::with_capacity(base.surpluses.len());
    for (k, indices) in base.points.chunks_exact(DIM).enumerate() {
        let mut point = GridPoint {
            level: [0; DIM],
            index: [0; DIM],
        };
        let mut sum = 0;
        for (j, &p) in indices.iter().enumerate() {
            let (l, i, tasmanian_level) =
                rule.point(p).map_err(|problem| TasmanianError::Point {
                    point: k,
                    dimension: j,
                    index: p,
                    problem,
                })?;
            (point.level[j], point.index[j]) = (l, i);
            sum += tasmanian_level;
        }
        depth = depth.max(sum);
        points.push(point);
    }
    if let Some(point) = base.surpluses.iter().position(|s| !s.is_finite()) {
        return Err(TasmanianError::Surplus {
            point,
            value: base.surpluses[point],
        });
    }
    let count = points.len();
    let grid = match regular(basis, &points, &base.surpluses)? {
        Some(grid) => Grid::Regular(grid),
        None => {
            let (points, surpluses) = close(basis, points, base.surpluses)?;
            Grid::Adaptive(AdaptiveGrid::from_points(basis, &points, &surpluses)?)
        }
    };
    Ok(TasmanianImport {
        zero_ancestors: grid.num_points() - count,
        grid,
        domain,
        rule,
        depth,
        points: count,
        binary,
        needed: base.needed,
    })
}

/// The regular grid these points are, if they are one.
fn regular(basis: Basis, points: &[GridPoint], surpluses: &[f64]) -> Result<Option<RegularGrid>> {
    let Some(max_sum) = points.iter().map(GridPoint::effective_level_sum).max() else {
        return Ok(None);
    };
    let level = max_sum.saturating_sub(DIM as u32 - 1).max(1);
    if level > MAX_LEVEL || RegularGrid::points_at_level(basis, level) != Ok(points.len()) {
        return Ok(None);
    }
    let shape = RegularGrid::empty(basis, level).expect("level checked");
    let mut ordered = vec![0.0; points.len()];
    let mut seen = vec![false; points.len()];
    for (k, (point, &surplus)) in points.iter().zip(surpluses).enumerate() {
        let Some(position) = shape.position_of(*point) else {
            return Ok(None);
        };
        if std::mem::replace(&mut seen[position], true) {
            return Err(TasmanianError::Repeated { point: k });
        }
        ordered[position] = surplus;
    }
    Ok(Some(
        RegularGrid::from_surpluses(basis, level, ordered).expect("count and values checked"),
    ))
}

/// The points with every missing hierarchical ancestor added (surplus 0),
/// at most 16 per point and 4096 more in all.
fn close(
    basis: Basis,
    mut points: Vec<GridPoint>,
    mut surpluses: Vec<f64>,
) -> Result<(Vec<GridPoint>, Vec<f64>)> {
    let count = points.len();
    let limit = 16 * count + 4096;
    let mut present: HashSet<GridPoint> = HashSet::with_capacity(count);
    for (k, point) in points.iter().enumerate() {
        if !present.insert(*point) {
            return Err(TasmanianError::Repeated { point: k });
        }
    }
    let mut k = 0;
    while k < points.len() {
        for parent in parents(basis, points[k]) {
            if present.insert(parent) {
                if points.len() - count == limit {
                    return Err(TasmanianError::Ancestors {
                        missing: limit + 1,
                        limit,
                        points: count,
                    });
                }
                points.push(parent);
                surpluses.push(0.0);
            }
        }
        k += 1;
    }
    Ok((points, surpluses))
}

#[cfg(test)]
mod tests;
