//! A field that is trilinear in each cell of a uniform lattice, restricted
//! to a ray exactly: one cubic per cell the ray crosses.
//!
//! Two kinds of data are such a field. A uniform volume's voxels with
//! their trilinear interpolant (voxel `i` at the centre of its cell,
//! `(i + 1/2) / n`, constant beyond the outermost centres). And a sparse
//! grid's interpolant inside a dyadic brick: every kept basis function of
//! level `l_j <= L_j` has its kinks on the planes `k 2^-l_j`, a subset of
//! the planes `k 2^-L_j`, so on the brick's full grid of the finest kept
//! levels `L` the interpolant is trilinear in every cell and its values at
//! the lattice's nodes say everything (a "nodal brick").
//!
//! Inside one cell, with the cell's local coordinates `f_j = a_j + b_j u`
//! (`u` the ray parameter past the segment's start), the trilinear field is
//! `k0 + k_x f_x + k_y f_y + k_z f_z + k_xy f_x f_y + k_xz f_x f_z +
//! k_yz f_y f_z + k_xyz f_x f_y f_z`, whose coefficients are the corners'
//! finite differences; expanding in `u` gives the segment's cubic. The walk
//! steps from cell to cell by the next plane crossing (Amanatides and Woo),
//! with the crossings computed from the planes' positions, not
//! accumulated, and each cell's `a_j` from the ray's position at the
//! segment's start, so rounding neither drifts nor depends on the path.
//! Where two planes are crossed at once (an edge, a corner) the walk yields
//! nothing for the zero-length cell between. A ray in a plane (a zero
//! direction component) stays in the cell it started in along that axis:
//! both cells agree on the plane, the field being continuous.

use super::Segment;
use crate::DIM;

/// A stored nodal value, read as f64 (f64 nodal bricks; f32 ones at half
/// the memory; voxels in their own sample type).
pub trait NodalValue: Copy + Send + Sync {
    fn to_f64(self) -> f64;
}

macro_rules! nodal_value {
    ($($t:ty),*) => {$(
        impl NodalValue for $t {
            #[inline]
            fn to_f64(self) -> f64 {
                self as f64
            }
        }
    )*};
}
nodal_value!(u8, i8, u16, i16, u32, i32, f32, f64);

/// One axis of a lattice: node `k` (of `nodes`, at least one) lies at
/// `offset + k spacing`; before the first node and past the last the field
/// is constant along this axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LatticeAxis {
    pub offset: f64,
    pub spacing: f64,
    pub nodes: usize,
}

impl LatticeAxis {
    /// `nodes` voxel centres spread over `[0, 1]`, each at the centre of
    /// its cell: `(k + 1/2) / nodes`.
    pub fn cell_centred(nodes: usize) -> Self {
        let spacing = 1.0 / nodes as f64;
        Self {
            offset: 0.5 * spacing,
            spacing,
            nodes,
        }
    }

    /// The nodes `low + k (high - low) / cells` for `k = 0..=cells`: a
    /// brick's full grid, its faces on nodes.
    pub fn spanning(low: f64, high: f64, cells: usize) -> Self {
        Self {
            offset: low,
            spacing: (high - low) / cells as f64,
            nodes: cells + 1,
        }
    }

    /// Position of plane (node) `k`.
    fn plane(&self, k: i64) -> f64 {
        self.offset + k as f64 * self.spacing
    }

    /// The cell `x` lies in, from -1 (before the first node) to `nodes - 1`
    /// (past the last); on a plane, the cell a ray moving along `step`
    /// enters.
    fn cell_of(&self, x: f64, step: i64) -> i64 {
        let last = self.nodes as i64 - 1;
        let scaled = (x - self.offset) / self.spacing;
        if scaled.is_nan() || scaled < 0.0 {
            return -1;
        }
        if scaled >= last as f64 {
            // On the last node moving back, the last inner cell.
            return if step < 0 && scaled == last as f64 && last > 0 {
                last - 1
            } else {
                last
            };
        }
        let mut cell = scaled.floor() as i64;
        if step < 0 && cell as f64 == scaled {
            cell -= 1;
        }
        cell
    }

    /// The nodes that bound cell `cell` (the same one twice beyond the ends)
    /// and the local coordinate's origin, the lower node's position.
    #[inline(always)]
    fn cell_nodes(&self, cell: i64) -> (usize, usize, Option<f64>) {
        let last = self.nodes as i64 - 1;
        if cell < 0 {
            (0, 0, None)
        } else if cell >= last {
            (last as usize, last as usize, None)
        } else {
            (cell as usize, cell as usize + 1, Some(self.plane(cell)))
        }
    }
}

/// Nodal values on a lattice, `values[strides · node]`.
#[derive(Clone, Copy, Debug)]
pub struct Lattice<'a, T> {
    pub values: &'a [T],
    pub strides: [usize; DIM],
    pub axes: [LatticeAxis; DIM],
}

impl<'a, T: NodalValue> Lattice<'a, T> {
    /// A lattice stored x fastest, without gaps.
    ///
    /// # Panics
    /// If `values` does not hold one value per node.
    pub fn dense(values: &'a [T], axes: [LatticeAxis; DIM]) -> Self {
        let nodes = axes.map(|a| a.nodes);
        assert_eq!(values.len(), nodes.iter().product::<usize>());
        Self {
            values,
            strides: [1, nodes[0], nodes[0] * nodes[1]],
            axes,
        }
    }

    /// The field at `x` (the cell's trilinear interpolant; constant beyond
    /// the outer nodes).
    pub fn at(&self, x: [f64; DIM]) -> f64 {
        let mut corners = [[0usize; 2]; DIM];
        let mut f = [0.0; DIM];
        for j in 0..DIM {
            let axis = &self.axes[j];
            let (lo, hi, origin) = axis.cell_nodes(axis.cell_of(x[j], 1));
            corners[j] = [lo, hi];
            f[j] = origin.map_or(0.0, |o| (x[j] - o) / axis.spacing);
        }
        let k = self.coefficients(corners);
        k.value(f)
    }

    /// The field and its gradient (in the lattice's coordinates) at `x`:
    /// the gradient of the trilinear interpolant of the cell `x` lies in
    /// (on a plane, the cell above it), zero along an axis beyond its
    /// outer nodes, where the field is constant.
    pub fn at_with_gradient(&self, x: [f64; DIM]) -> (f64, [f64; DIM]) {
        let mut corners = [[0usize; 2]; DIM];
        let mut f = [0.0; DIM];
        let mut scale = [0.0; DIM];
        for j in 0..DIM {
            let axis = &self.axes[j];
            let (lo, hi, origin) = axis.cell_nodes(axis.cell_of(x[j], 1));
            corners[j] = [lo, hi];
            if let Some(o) = origin {
                f[j] = (x[j] - o) / axis.spacing;
                scale[j] = 1.0 / axis.spacing;
            }
        }
        let k = self.coefficients(corners);
        let [fx, fy, fz] = f;
        let gradient = [
            scale[0] * (k.x + k.xy * fy + k.xz * fz + k.xyz * fy * fz),
            scale[1] * (k.y + k.xy * fx + k.yz * fz + k.xyz * fx * fz),
            scale[2] * (k.z + k.xz * fx + k.yz * fy + k.xyz * fx * fy),
        ];
        (k.value(f), gradient)
    }

    /// The trilinear coefficients of the cell with corner nodes `corners`.
    #[inline(always)]
    fn coefficients(&self, corners: [[usize; 2]; DIM]) -> Trilinear {
        let [sx, sy, sz] = self.strides;
        let v = |i: usize, j: usize, k: usize| {
            self.values[corners[0][i] * sx + corners[1][j] * sy + corners[2][k] * sz].to_f64()
        };
        let (v000, v100, v010, v110) = (v(0, 0, 0), v(1, 0, 0), v(0, 1, 0), v(1, 1, 0));
        let (v001, v101, v011, v111) = (v(0, 0, 1), v(1, 0, 1), v(0, 1, 1), v(1, 1, 1));
        Trilinear {
            k0: v000,
            x: v100 - v000,
            y: v010 - v000,
            z: v001 - v000,
            xy: v110 - v010 - v100 + v000,
            xz: v101 - v001 - v100 + v000,
            yz: v011 - v001 - v010 + v000,
            xyz: v111 - v011 - v101 - v110 + v100 + v010 + v001 - v000,
        }
    }

    /// The exact cubic segments of the field along `origin + s direction`
    /// for `s` in `[enter, leave]` (an empty or inverted interval, or NaN
    /// bounds, yield nothing).
    pub fn walk(
        &self,
        origin: [f64; DIM],
        direction: [f64; DIM],
        enter: f64,
        leave: f64,
    ) -> CellWalk<'a, T> {
        CellWalk::new(*self, origin, direction, enter, leave)
    }
}

/// A cell's field in its local coordinates `f` in `[0, 1]^3`.
#[derive(Clone, Copy, Debug)]
struct Trilinear {
    k0: f64,
    x: f64,
    y: f64,
    z: f64,
    xy: f64,
    xz: f64,
    yz: f64,
    xyz: f64,
}

impl Trilinear {
    fn value(&self, [fx, fy, fz]: [f64; DIM]) -> f64 {
        self.k0
            + self.x * fx
            + self.y * fy
            + self.z * fz
            + self.xy * fx * fy
            + self.xz * fx * fz
            + self.yz * fy * fz
            + self.xyz * fx * fy * fz
    }

    /// The cubic in `u` of the field at `f = a + b u`.
    #[inline(always)]
    fn along(&self, [ax, ay, az]: [f64; DIM], [bx, by, bz]: [f64; DIM]) -> [f64; 4] {
        let c1 = bx * (self.x + self.xy * ay + self.xz * az + self.xyz * ay * az)
            + by * (self.y + self.xy * ax + self.yz * az + self.xyz * ax * az)
            + bz * (self.z + self.xz * ax + self.yz * ay + self.xyz * ax * ay);
        let c2 = bx * by * (self.xy + self.xyz * az)
            + bx * bz * (self.xz + self.xyz * ay)
            + by * bz * (self.yz + self.xyz * ax);
        let c3 = self.xyz * bx * by * bz;
        [self.value([ax, ay, az]), c1, c2, c3]
    }
}

/// The segments of a [`Lattice`]'s field along a ray; see the module docs.
pub struct CellWalk<'a, T> {
    lattice: Lattice<'a, T>,
    /// The ray re-based at its entry, and the entry.
    origin: [f64; DIM],
    direction: [f64; DIM],
    entry: f64,
    /// Re-based parameters of the current cell's start and of the exit.
    start: f64,
    leave: f64,
    cell: [i64; DIM],
    step: [i64; DIM],
    /// Re-based parameter of the next plane crossing per axis.
    next: [f64; DIM],
    /// Per axis, `1 / direction` and the local coordinate's rate,
    /// `direction / spacing`: the same for every cell.
    inverse_direction: [f64; DIM],
    rate: [f64; DIM],
    cells: u64,
    done: bool,
}

impl<'a, T: NodalValue> CellWalk<'a, T> {
    fn new(
        lattice: Lattice<'a, T>,
        origin: [f64; DIM],
        direction: [f64; DIM],
        enter: f64,
        leave: f64,
    ) -> Self {
        let based: [f64; DIM] = std::array::from_fn(|j| origin[j] + enter * direction[j]);
        let step = direction.map(|d| (d > 0.0) as i64 - (d < 0.0) as i64);
        let cell = std::array::from_fn(|j| lattice.axes[j].cell_of(based[j], step[j]));
        let mut walk = Self {
            lattice,
            origin: based,
            direction,
            entry: enter,
            start: 0.0,
            leave: leave - enter,
            cell,
            step,
            next: [f64::INFINITY; DIM],
            inverse_direction: direction.map(|d| 1.0 / d),
            rate: std::array::from_fn(|j| direction[j] / lattice.axes[j].spacing),
            cells: 0,
            done: leave.partial_cmp(&enter) != Some(std::cmp::Ordering::Greater),
        };
        for j in 0..DIM {
            walk.next[j] = walk.crossing(j);
        }
        walk
    }

    /// Cells walked so far: the walk's deterministic cost.
    pub fn cells(&self) -> u64 {
        self.cells
    }

    /// Walks on past the end, to `leave` (the ray's parameter), as if the
    /// walk had been made for that interval: a walk over consecutive parts
    /// of a ray without starting anew for each (the part's end splits a
    /// segment there, nothing else). Only once the walk has yielded
    /// everything up to its end; a `leave` before it changes nothing.
    pub fn extend(&mut self, leave: f64) {
        let leave = leave - self.entry;
        if self.done && leave > self.leave && self.leave > self.start {
            self.start = self.leave;
            self.leave = leave;
            self.done = false;
        }
    }

    /// Re-based parameter where the ray leaves its current cell along `j`.
    fn crossing(&self, j: usize) -> f64 {
        let axis = &self.lattice.axes[j];
        let cell = self.cell[j];
        let plane = match self.step[j] {
            1 if cell < axis.nodes as i64 - 1 => cell + 1,
            -1 if cell >= 0 => cell,
            _ => return f64::INFINITY,
        };
        ((axis.plane(plane) - self.origin[j]) * self.inverse_direction[j]).max(self.start)
    }
}

impl<T: NodalValue> Iterator for CellWalk<'_, T> {
    type Item = Segment;

    #[inline]
    fn next(&mut self) -> Option<Segment> {
        while !self.done {
            // The axis crossed first (the crossings are never NaN: each is
            // at least the current start).
            let [nx, ny, nz] = self.next;
            let j = if nx <= ny {
                if nx <= nz {
                    0
                } else {
                    2
                }
            } else if ny <= nz {
                1
            } else {
                2
            };
            let end = self.next[j].min(self.leave);
            let start = self.start;
            let cell = self.cell;
            if end >= self.leave {
                self.done = true;
            } else {
                self.cell[j] += self.step[j];
                self.start = end;
                self.next[j] = self.crossing(j);
            }
            if end <= start {
                continue;
            }
            self.cells += 1;
            let mut corners = [[0usize; 2]; DIM];
            let (mut a, mut b) = ([0.0; DIM], [0.0; DIM]);
            for k in 0..DIM {
                let axis = &self.lattice.axes[k];
                let (lo, hi, low) = axis.cell_nodes(cell[k]);
                corners[k] = [lo, hi];
                if let Some(low) = low {
                    let x = self.origin[k] + start * self.direction[k];
                    a[k] = (x - low) / axis.spacing;
                    b[k] = self.rate[k];
                }
            }
            let cubic = self.lattice.coefficients(corners).along(a, b);
            return Some(Segment {
                start: self.entry + start,
                length: end - start,
                cubic,
            });
        }
        None
    }
}

#[cfg(test)]
pub(crate) mod tests;
