//! Surplus-driven refinement from samples, one pass per point.
//!
//! A point's hierarchical surplus depends only on the samples at its
//! hierarchical ancestors, which a grid closed under 1D parents holds: the
//! dimension-wise transform gives the surplus as `c_2`, where `c_-1` is the
//! sample and `c_j = c_(j-1) - (coarse interpolant along j of the
//! ancestors' c_(j-1))`. [`AdaptiveGrid::refine`] keeps `c_0` and `c_1` of
//! every point, so a new point (whose ancestors are all present, parents
//! being inserted before children) gets its surplus from at most six
//! look-ups, with the same floating-point operations, in the same order, as
//! a full re-hierarchization would do: the surpluses are bit for bit those
//! of hierarchizing the whole grid. Each round only looks at the points of
//! the previous round, since an older point over the tolerance already has
//! its children. Before this, each round re-hierarchized a copy of the
//! whole grid (a sort and a hashed look-up per point and dimension), which
//! took 98 s for the 2 million points of the MNI152 template at tolerance
//! 20.

use super::{children, AdaptiveError, AdaptiveGrid, Refinement};
use crate::basis::Basis;
use crate::regular::{GridPoint, RegularGrid, DIM, MAX_LEVEL};
use crate::GridError;

/// What [`AdaptiveGrid::refine`] builds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefineOptions {
    pub basis: Basis,
    /// The level of the regular grid refinement starts from.
    pub start_level: u32,
    /// Every point whose `|surplus|` times its basis function's peak
    /// exceeds this gets its children; a positive finite number.
    pub tolerance: f64,
    /// Refinement stops before passing this many points.
    pub max_points: usize,
    /// Per dimension, the finest level refinement creates (1 to
    /// [`MAX_LEVEL`]; larger values count as [`MAX_LEVEL`]). The start grid
    /// may hold finer points; it is refined only in the other dimensions.
    /// [`voxel_levels`] gives the level of a volume's voxel spacing.
    pub finest: [u32; DIM],
}

impl RefineOptions {
    /// Down to [`MAX_LEVEL`] in every dimension, with no point limit.
    pub fn new(basis: Basis, start_level: u32, tolerance: f64) -> Self {
        Self {
            basis,
            start_level,
            tolerance,
            max_points: usize::MAX,
            finest: [MAX_LEVEL; DIM],
        }
    }
}

/// Where [`AdaptiveGrid::refine`] is, for a progress bar: called at the
/// start of every round and every 65 536 points.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Progress {
    /// The round: 0 for the start grid, then one per generation of children.
    pub round: u32,
    /// Points so far.
    pub points: usize,
    /// The largest `|l|_1` (level 0 counted as 0) of the points the round
    /// refines.
    pub level_sum: u32,
    /// The finest level in any dimension so far.
    pub finest_level: u32,
}

/// Per dimension, the level whose spacing is about one voxel of a volume of
/// `dims` voxels, the default finest level of refining it: the coarsest
/// `L >= 1` with `2^L >= n`, `ceil(log2 n)`, so the spacing `2^-L` of the
/// finest points is at most one voxel (`1/n` of the unit cube: voxel `i`
/// sits at `(i + 1/2) / n`, see [`crate::volume`]) and more than half of
/// one. The grid then has at least as many points per axis as the volume
/// has voxels; finer levels mostly resolve the kinks that trilinear
/// resampling puts at the voxel centres, which are not dyadic, so no level
/// lands on them and refinement chases them down to the tolerance. For the
/// 197 x 233 x 189 MNI152 template: level 8 in every dimension (256 >= 233).
pub fn voxel_levels(dims: [usize; DIM]) -> [u32; DIM] {
    dims.map(|n| {
        let n = n.max(1) as u64;
        (u64::BITS - (n - 1).leading_zeros()).clamp(1, MAX_LEVEL)
    })
}

/// A grid point as one number: per dimension `2^l + i` (unique: 1 and 2
/// at level 0, odd and in `(2^l, 2^(l+1))` above), 21 bits each.
#[inline]
fn key(point: &GridPoint) -> u64 {
    (0..DIM).fold(0, |key, j| {
        key | ((1u64 << point.level[j]) + point.index[j] as u64) << (21 * j)
    })
}

/// A hasher for [`key`]s: one folded 64 x 64 -> 128-bit multiply, which
/// mixes every bit of the key into the low bits (the bucket) and the high
/// ones (hashbrown's tag). Several times faster than the default SipHash,
/// which dominated the build's look-ups.
#[derive(Clone, Copy, Default)]
struct KeyHasher(u64);

impl std::hash::Hasher for KeyHasher {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }

    #[inline]
    fn write_u64(&mut self, k: u64) {
        let product = ((self.0 ^ k) as u128) * 0x9e37_79b9_7f4a_7c15_u128;
        self.0 = product as u64 ^ (product >> 64) as u64;
    }

    fn finish(&self) -> u64 {
        self.0
    }
}

type KeyMap = std::collections::HashMap<u64, u32, std::hash::BuildHasherDefault<KeyHasher>>;

/// The grid under construction, in insertion order.
struct Builder {
    basis: Basis,
    points: Vec<GridPoint>,
    /// Per point: the sample, `c_0` and `c_1` (see the module docs).
    stages: Vec<[f64; 3]>,
    surpluses: Vec<f64>,
    position: KeyMap,
}

impl Builder {
    fn len(&self) -> usize {
        self.points.len()
    }

    #[inline]
    fn position_of(&self, point: &GridPoint) -> Option<usize> {
        self.position.get(&key(point)).map(|&p| p as usize)
    }

    /// Appends `point`, known to be new, with its `sample`, and computes its
    /// surplus if its ancestors are all there (`hierarchize`).
    fn push(&mut self, point: GridPoint, sample: f64, hierarchize: bool) {
        let position = self.len();
        self.position.insert(key(&point), position as u32);
        self.points.push(point);
        self.stages.push([sample, 0.0, 0.0]);
        self.surpluses.push(0.0);
        if hierarchize {
            self.hierarchize_point(position);
        }
    }

    /// Computes the surplus of the point at `position` (and its stages)
    /// from its ancestors' stages, as the full transform does: along each
    /// dimension `c -= coarse interpolant`, with absent points read as 0.
    fn hierarchize_point(&mut self, position: usize) {
        let point = self.points[position];
        let mut c = self.stages[position][0];
        for j in 0..DIM {
            let (l, i) = (point.level[j] as u32, point.index[j]);
            let coarse = self.basis.coarse_interpolant(l, i, |level, index| {
                let mut q = point;
                (q.level[j], q.index[j]) = (level as u8, index);
                self.position_of(&q).map_or(0.0, |q| self.stages[q][j])
            });
            c -= coarse;
            if j + 1 < DIM {
                self.stages[position][j + 1] = c;
            }
        }
        self.surpluses[position] = c;
    }

    /// `point` and its missing ancestors, parents before children, in the
    /// order of [`AdaptiveGrid::missing_closure`].
    fn missing_closure(&self, point: GridPoint, missing: &mut Vec<GridPoint>) {
        if self.position_of(&point).is_some() || missing.contains(&point) {
            return;
        }
        for j in 0..DIM {
            let (l, i) = (point.level[j] as u32, point.index[j]);
            let with = |level: u32, index: u32| {
                let mut p = point;
                (p.level[j], p.index[j]) = (level as u8, index);
                p
            };
            match l {
                0 => {}
                1 if self.basis.has_boundary_points() => {
                    self.missing_closure(with(0, 0), missing);
                    self.missing_closure(with(0, 1), missing);
                }
                1 => {}
                _ => {
                    let half = (i - 1) / 2;
                    let parent = if half % 2 == 1 { half } else { half + 1 };
                    self.missing_closure(with(l - 1, parent), missing);
                }
            }
        }
        missing.push(point);
    }
}

/// Whether the children of `point` along `j` are beyond `finest`.
fn floored(point: &GridPoint, j: usize, finest: &[u32; DIM]) -> bool {
    let l = point.level[j] as u32;
    l > 0 && l >= finest[j]
}

/// The largest `|surplus|` times its peak of `point` of `basis`.
fn weight(basis: Basis, point: &GridPoint, surplus: f64) -> f64 {
    let peak: f64 = point.slots().iter().map(|&s| basis.peak(s)).product();
    surplus.abs() * peak
}

impl AdaptiveGrid {
    /// Surplus-based adaptive construction from samples of `f`: from the
    /// regular grid of `options.start_level`, every point whose `|surplus|`
    /// times its basis function's peak exceeds `options.tolerance` gets its
    /// children in every dimension (with their missing ancestors), except
    /// along a dimension where it is at `options.finest` or [`MAX_LEVEL`],
    /// until no new point exceeds the tolerance or the next child would
    /// pass `options.max_points`. Refines in rounds, one generation of
    /// children each, the children of a round in the order of their level
    /// and index vectors; each new point's surplus comes from its ancestors
    /// alone (module docs), exactly as hierarchizing the whole grid would
    /// give it. Refuses a tolerance that is not a positive number, NaN and
    /// infinite samples, and surpluses that overflow, naming the point.
    pub fn refine(
        options: RefineOptions,
        f: impl Fn([f64; DIM]) -> f64,
        mut progress: impl FnMut(Progress),
    ) -> Result<(Self, Refinement), AdaptiveError> {
        let RefineOptions {
            basis,
            start_level,
            tolerance,
            max_points,
            finest,
        } = options;
        if !(tolerance > 0.0 && tolerance.is_finite()) {
            return Err(AdaptiveError::Tolerance(tolerance));
        }
        let finest = finest.map(|l| l.clamp(1, MAX_LEVEL));
        let start = RegularGrid::empty(basis, start_level)?;
        let mut b = Builder {
            basis,
            points: Vec::new(),
            stages: Vec::new(),
            surpluses: Vec::new(),
            position: KeyMap::default(),
        };
        for position in 0..start.num_points() {
            let point = start.point_at(position);
            b.push(point, f(point.coordinates()), false);
        }
        // Ancestors have smaller level sums: hierarchize coarse to fine.
        let level_sum = |p: &GridPoint| p.level.iter().map(|&l| l as u32).sum::<u32>();
        let mut order: Vec<usize> = (0..b.len()).collect();
        order.sort_by_key(|&p| level_sum(&b.points[p]));
        for p in order {
            b.hierarchize_point(p);
        }
        let finest_of = |p: &GridPoint| p.level.iter().map(|&l| l as u32).max().unwrap_or(0);
        let mut finest_level = b.points.iter().map(finest_of).max().unwrap_or(0);
        let mut fresh = 0..b.len();
        // The largest |surplus| x peak over the tolerance: of any point, of
        // one at MAX_LEVEL in some dimension, of one kept by `finest`.
        let (mut over_any, mut over_at_max, mut over_at_floor) = (0.0f64, 0.0f64, 0.0f64);
        let (mut rounds, mut capped) = (0, false);
        let mut wanted = Vec::new();
        loop {
            let points = &b.points[fresh.clone()];
            let report = Progress {
                round: rounds,
                points: b.len(),
                level_sum: points.iter().map(level_sum).max().unwrap_or(0),
                finest_level,
            };
            progress(report);
            if let Some(k) = fresh.clone().find(|&k| !b.stages[k][0].is_finite()) {
                let point = b.points[k];
                return Err(AdaptiveError::Grid(GridError::NonFiniteValue {
                    x: point.coordinates(),
                    level: point.level,
                    index: point.index,
                    value: b.stages[k][0],
                }));
            }
            if let Some(k) = fresh.clone().find(|&k| !b.surpluses[k].is_finite()) {
                let point = b.points[k];
                return Err(AdaptiveError::Overflow {
                    point,
                    x: point.coordinates(),
                    value: b.surpluses[k],
                });
            }
            wanted.clear();
            for (point, &surplus) in points.iter().zip(&b.surpluses[fresh.clone()]) {
                let over = weight(basis, point, surplus);
                if over <= tolerance {
                    continue;
                }
                over_any = over_any.max(over);
                if (0..DIM).any(|j| children(*point, j).next().is_none()) {
                    over_at_max = over_at_max.max(over);
                } else if (0..DIM).any(|j| floored(point, j, &finest)) {
                    over_at_floor = over_at_floor.max(over);
                }
                for j in (0..DIM).filter(|&j| !floored(point, j, &finest)) {
                    wanted.extend(children(*point, j).filter(|c| b.position_of(c).is_none()));
                }
            }
            wanted.sort_unstable_by_key(|c| (c.level, c.index));
            wanted.dedup();
            if wanted.is_empty() || capped {
                let unresolved = if capped { over_any } else { over_at_max };
                let mut grid = Self::new(basis);
                for (&point, &surplus) in b.points.iter().zip(&b.surpluses) {
                    grid.push(point, surplus);
                }
                return Ok((
                    grid,
                    Refinement {
                        rounds,
                        unresolved,
                        floored: over_at_floor,
                    },
                ));
            }
            let first = b.len();
            let mut missing = Vec::new();
            for &child in &wanted {
                missing.clear();
                b.missing_closure(child, &mut missing);
                if missing.len() > max_points.saturating_sub(b.len()) {
                    capped = true;
                    break;
                }
                for &p in &missing {
                    b.push(p, f(p.coordinates()), true);
                    finest_level = finest_level.max(finest_of(&p));
                    if b.len().is_multiple_of(65_536) {
                        progress(Progress {
                            points: b.len(),
                            finest_level,
                            ..report
                        });
                    }
                }
            }
            fresh = first..b.len();
            rounds += 1;
        }
    }
}
