//! The three piecewise-linear bases of SG++, one dimension at a time, and
//! the slots that let every basis share one storage layout.
//!
//! - `linear`: the hat `max(1 - |2^l x - i|, 0)`, levels `l >= 1`, odd `i`;
//!   zero on the boundary (the paper's basis).
//! - `linearBoundary`: the hats plus level 0, the two functions `1 - x`
//!   (`i = 0`) and `x` (`i = 1`), so boundary values are represented. Its
//!   regular grid of level `n` counts level 0 as level 1 in `|l|_1`.
//! - `modlinear`: the hats, except that level 1 is the constant 1 and the
//!   outermost function of each level `l >= 2` extrapolates linearly to the
//!   boundary: `2 - 2^l x` on `[0, 2^(1-l)]` for `i = 1`, mirrored for
//!   `i = 2^l - 1`. Same points as `linear`; no boundary points, yet
//!   non-zero boundary values.
//!
//! A *slot* names which functions of one dimension a subspace uses such
//! that exactly one of them is non-zero (or the one that matters) at any
//! `x`: level `l >= 1` is slot `l` (its `2^(l-1)` functions have disjoint
//! supports), and level 0 has two slots, [`LEFT`] (`1 - x`) and [`RIGHT`]
//! (`x`), because both of its functions are non-zero almost everywhere.
//! A subspace of the storage is a slot per dimension, so evaluation and ray
//! walks stay "one basis function per subspace" for every basis.

use crate::regular::MAX_LEVEL;

/// A piecewise-linear basis of SG++, by its SG++ name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Basis {
    Linear,
    LinearBoundary,
    ModLinear,
}

/// Level 0, index 0: the function `1 - x`.
pub(crate) const LEFT: u8 = 0;
/// Level 0, index 1: the function `x`.
pub(crate) const RIGHT: u8 = MAX_LEVEL as u8 + 1;
/// Size of per-slot tables: slots `0..=MAX_LEVEL + 1`.
pub(crate) const SLOTS: usize = MAX_LEVEL as usize + 2;

/// The level a slot stands for (0 for the two boundary slots).
pub(crate) fn slot_level(slot: u8) -> u32 {
    if slot == RIGHT {
        0
    } else {
        slot as u32
    }
}

/// Bits of a slot's function index in a packed position: `l - 1` for the
/// `2^(l-1)` functions of level `l`, none for a single function.
pub(crate) fn slot_bits(slot: u8) -> u32 {
    slot_level(slot).saturating_sub(1)
}

/// The slot of the 1D point `(level, index)`.
pub(crate) fn slot_of(level: u8, index: u32) -> u8 {
    match (level, index) {
        (0, 0) => LEFT,
        (0, _) => RIGHT,
        (l, _) => l,
    }
}

/// One dimension's factor of a basis function at a point: its value, its
/// slope `d/dx`, and the packed index `k` of the function (`i = 2k + 1`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Factor {
    pub value: f64,
    pub slope: f64,
    pub packed: usize,
}

impl Basis {
    pub const ALL: [Basis; 3] = [Basis::Linear, Basis::LinearBoundary, Basis::ModLinear];

    /// The type name SG++ writes first in a serialized grid.
    pub fn sgpp_name(self) -> &'static str {
        match self {
            Basis::Linear => "linear",
            Basis::LinearBoundary => "linearBoundary",
            Basis::ModLinear => "modlinear",
        }
    }

    pub fn from_sgpp_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|b| b.sgpp_name() == name)
    }

    /// The code of the basis in the native file format.
    pub fn code(self) -> u8 {
        self as u8
    }

    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.get(code as usize).copied()
    }

    pub fn has_boundary_points(self) -> bool {
        self == Basis::LinearBoundary
    }

    /// Whether the basis has the 1D point `(level, index)`: an odd index
    /// below `2^level` at levels 1 to [`MAX_LEVEL`], and index 0 or 1 at
    /// level 0 with boundary points.
    pub fn has_point(self, level: u64, index: u64) -> bool {
        match level {
            0 => self.has_boundary_points() && index <= 1,
            l => l <= MAX_LEVEL as u64 && index % 2 == 1 && index < 1 << l,
        }
    }

    /// The slots of one dimension of a grid whose finest level is `n`,
    /// coarse to fine (the boundary slots first).
    pub(crate) fn slots(self, n: u32) -> impl Iterator<Item = u8> + Clone {
        let boundary: &[u8] = if self.has_boundary_points() {
            &[LEFT, RIGHT]
        } else {
            &[]
        };
        boundary.iter().copied().chain(1..=n as u8)
    }

    /// The largest value of a slot's functions: 2 for modlinear's
    /// extrapolating ones (at the boundary), else 1. Bounds of the
    /// interpolant from surpluses need it.
    pub(crate) fn peak(self, slot: u8) -> f64 {
        if self == Basis::ModLinear && slot_level(slot) >= 2 {
            2.0
        } else {
            1.0
        }
    }

    /// The factor of `slot` at `x` in `[0, 1]`: the one function of the
    /// slot whose support holds `x + 0` (`x - 0` at `x = 1`), and the
    /// one-sided slope there.
    #[inline]
    pub(crate) fn factor(self, slot: u8, x: f64) -> Factor {
        match slot {
            LEFT => return factor(1.0 - x, -1.0, 0),
            RIGHT => return factor(x, 1.0, 0),
            _ => {}
        }
        let l = slot as u32;
        if self != Basis::ModLinear {
            return hat(l, x);
        }
        if l == 1 {
            return factor(1.0, 0.0, 0);
        }
        let hat = hat(l, x);
        let scale = (1u64 << l) as f64;
        let (k, last) = (hat.packed, (1usize << (l - 1)) - 1);
        // 2 - hat on the half that faces the boundary: 1 -+ (2^l x - i).
        let offset = x * scale - (2 * k + 1) as f64;
        match k {
            0 => factor(1.0 - offset, -scale, k),
            _ if k == last => factor(1.0 + offset, scale, k),
            _ => hat,
        }
    }

    /// The interpolant of the levels below `l` at the 1D point `(l, i)`,
    /// given `value(level, index)`, the nodal values of the coarser points
    /// of the same pole: the mean of the two neighbours `x -+ 2^-l` (a
    /// boundary neighbour is 0, or the level-0 point with boundary points),
    /// or modlinear's linear extrapolation next to the boundary. A grid
    /// closed under 1D parents has every point this reads.
    pub(crate) fn coarse_interpolant(self, l: u32, i: u32, value: impl Fn(u32, u32) -> f64) -> f64 {
        let node = |i: u32| {
            if i == 0 || i == 1 << l {
                match self.has_boundary_points() {
                    true => value(0, (i != 0) as u32),
                    false => 0.0,
                }
            } else {
                let zeros = i.trailing_zeros();
                value(l - zeros, i >> zeros)
            }
        };
        let last = (1u32 << l).wrapping_sub(1);
        match (self, l) {
            (_, 0) | (Basis::ModLinear, 1) => 0.0,
            (Basis::ModLinear, 2) => value(1, 1),
            (Basis::ModLinear, _) if i == 1 => 1.5 * value(l - 1, 1) - 0.5 * value(l - 2, 1),
            (Basis::ModLinear, _) if i == last => {
                1.5 * value(l - 1, last >> 1) - 0.5 * value(l - 2, last >> 2)
            }
            _ => 0.5 * (node(i - 1) + node(i + 1)),
        }
    }

    /// The 1D hierarchical parents of the point `(l, i)`: the coarser
    /// neighbour one level up; with boundary points, level 1 has the two
    /// level-0 points (none for level 0). What every dimension of a grid
    /// closed under parents must hold.
    pub(crate) fn parents_1d(self, l: u32, i: u32) -> impl Iterator<Item = (u32, u32)> {
        let boundary: &[(u32, u32)] = match l == 1 && self.has_boundary_points() {
            true => &[(0, 0), (0, 1)],
            false => &[],
        };
        let coarser = (l >= 2).then(|| {
            let half = (i - 1) / 2;
            (l - 1, if half % 2 == 1 { half } else { half + 1 })
        });
        boundary.iter().copied().chain(coarser)
    }

    /// The integral over `[0, 1]` of the function of `slot` with packed
    /// index `k`: `2^-l` for a hat, 1/2 for each level-0 function, 1 for
    /// modlinear's constant and `2^(1-l)` for its extrapolating ones.
    pub(crate) fn integral(self, slot: u8, k: usize) -> f64 {
        let l = slot_level(slot);
        match l {
            0 => 0.5,
            1 if self == Basis::ModLinear => 1.0,
            _ if self.extrapolates(slot, k) => 2.0 / (1u64 << l) as f64,
            _ => 1.0 / (1u64 << l) as f64,
        }
    }

    /// `d/dx` of the function of `slot` with packed index `k` on the half
    /// of its support left (`rising`) or right of its grid point.
    pub(crate) fn slope(self, slot: u8, k: usize, rising: bool) -> f64 {
        let l = match slot {
            LEFT => return -1.0,
            RIGHT => return 1.0,
            l => l as u32,
        };
        let scale = (1u64 << l) as f64;
        let last = (1usize << (l - 1)) - 1;
        match self {
            Basis::ModLinear if l == 1 => 0.0,
            Basis::ModLinear if k == 0 => -scale,
            Basis::ModLinear if k == last => scale,
            _ if rising => scale,
            _ => -scale,
        }
    }

    /// Is the function of `slot` with packed index `k` one of modlinear's
    /// extrapolating ones, `2 - hat` on the half of its support that
    /// faces the boundary?
    pub(crate) fn extrapolates(self, slot: u8, k: usize) -> bool {
        let l = slot_level(slot);
        self == Basis::ModLinear && l >= 2 && (k == 0 || k == (1 << (l - 1)) - 1)
    }
}

/// The 1D children of the point `(l, i)`, none past [`MAX_LEVEL`]:
/// `(l + 1, 2i -+ 1)`, and `(1, 1)` for a level-0 point.
pub(crate) fn children_1d(l: u32, i: u32) -> impl Iterator<Item = (u32, u32)> {
    let children: &[u32] = match l {
        0 => &[1],
        _ if l >= MAX_LEVEL => &[],
        _ => &[0, 1],
    };
    children.iter().map(move |&k| match l {
        0 => (1, 1),
        _ => (l + 1, 2 * i - 1 + 2 * k),
    })
}

/// The hat of level `l >= 1` whose support holds `x + 0` (`x - 0` at
/// `x = 1`): `max(1 - |2^l x - i|, 0)` with `i = 2k + 1`, its one-sided
/// slope, and `k`.
#[inline]
pub(crate) fn hat(l: u32, x: f64) -> Factor {
    let scale = (1u64 << l) as f64;
    let scaled = x * scale; // exact: a power of two
    let k = ((scaled * 0.5) as usize).min((1 << (l - 1)) - 1);
    let offset = scaled - (2 * k + 1) as f64;
    factor(
        (1.0 - offset.abs()).max(0.0),
        if offset < 0.0 { scale } else { -scale },
        k,
    )
}

fn factor(value: f64, slope: f64, packed: usize) -> Factor {
    Factor {
        value,
        slope,
        packed,
    }
}

impl std::fmt::Display for Basis {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.sgpp_name())
    }
}

impl std::str::FromStr for Basis {
    type Err = String;

    fn from_str(name: &str) -> Result<Self, String> {
        Self::from_sgpp_name(name).ok_or_else(|| {
            format!("unknown basis {name:?}: the bases are linear, linearBoundary and modlinear")
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The definitions of ../shared/notes/toolchain.md, written out.
    fn reference(basis: Basis, level: u32, index: u32, x: f64) -> f64 {
        let hat = (1.0 - ((1u64 << level) as f64 * x - index as f64).abs()).max(0.0);
        match (basis, level) {
            (_, 0) if index == 0 => 1.0 - x,
            (_, 0) => x,
            (Basis::ModLinear, 1) => 1.0,
            (Basis::ModLinear, l) if index == 1 && x <= 2.0 / (1u64 << l) as f64 => {
                2.0 - (1u64 << l) as f64 * x
            }
            (Basis::ModLinear, l)
                if index == (1 << l) - 1 && x >= 1.0 - 2.0 / (1u64 << l) as f64 =>
            {
                (1u64 << l) as f64 * x - index as f64 + 1.0
            }
            _ => hat,
        }
    }

    #[test]
    fn factors_are_the_sgpp_functions_and_one_per_slot_is_nonzero() {
        for basis in Basis::ALL {
            for slot in basis.slots(6) {
                let l = slot_level(slot);
                let indices: Vec<u32> = if l == 0 {
                    vec![(slot == RIGHT) as u32]
                } else {
                    (1..1 << l).step_by(2).collect()
                };
                for step in 0..=256 {
                    let x = step as f64 / 256.0;
                    let got = basis.factor(slot, x);
                    let want = if l == 0 {
                        indices[0]
                    } else {
                        2 * got.packed as u32 + 1
                    };
                    assert_eq!(
                        got.value,
                        reference(basis, l, want, x),
                        "{basis} slot {slot} x {x}"
                    );
                    for &i in &indices {
                        if i != want {
                            assert_eq!(reference(basis, l, i, x), 0.0, "{basis} ({l}, {i}) at {x}");
                        }
                    }
                    assert!(got.value <= basis.peak(slot));
                }
            }
        }
    }

    #[test]
    fn names_and_codes_round_trip() {
        for basis in Basis::ALL {
            assert_eq!(Basis::from_sgpp_name(basis.sgpp_name()), Some(basis));
            assert_eq!(Basis::from_code(basis.code()), Some(basis));
            assert_eq!(basis.to_string().parse::<Basis>(), Ok(basis));
        }
        assert_eq!(Basis::from_code(3), None);
        assert!("poly".parse::<Basis>().unwrap_err().contains("poly"));
    }
}
