//! A uniform volume rendered as it is: its voxels' trilinear interpolant
//! ([`Volume::sample`]: voxel `i` at the centre of its cell, `(i + 1/2) /
//! n`, constant beyond the outermost centres), restricted to a ray exactly
//! by the cell walk ([`crate::ray::cells`]), with no sparse-grid
//! conversion.
//!
//! Empty-space skipping: the lattice's cells are grouped into *bricks* of
//! [`BRICK_CELLS`]³ cells, and each brick keeps the exact `[min, max]` of
//! its nodes (a trilinear cell's range is its corners', so this is the
//! field's range over the brick). Along a ray, [`VoxelWalk`] steps from
//! brick to brick (Amanatides and Woo on the brick planes) and runs the
//! cell walk inside each, unless a predicate on the brick's range rules it
//! out: then the brick is one constant segment at its `min`. A constant
//! brick (`min == max`) is exactly such a segment, so skipping it is exact
//! for every use. The outer half-cells, where the field is constant, belong
//! to the first and last brick along each axis.
//!
//! Memory: the voxels in their own sample type (1 byte each for u8), plus
//! 16 bytes of range per brick of 512 cells, about 0.03 bytes per voxel.
//!
//! Tolerances: none; the segments are the interpolant's exact cubics up to
//! rounding (tested at 1e-12 of the value range against Gauss-Legendre
//! quadrature of [`Volume::sample`]).

use super::samples::Samples;
use super::Volume;
use crate::ray::cells::{CellWalk, Lattice, LatticeAxis, NodalValue};
use crate::{Segment, DIM};

/// Cells per brick side.
pub const BRICK_CELLS: usize = 8;

/// A volume's voxels as a field, with its bricks' value ranges.
#[derive(Clone, Debug)]
pub struct VoxelField {
    volume: Volume,
    axes: [LatticeAxis; DIM],
    bricks: BrickRanges,
}

/// The exact value range of every brick, x fastest.
#[derive(Clone, Debug)]
struct BrickRanges {
    counts: [usize; DIM],
    ranges: Vec<[f64; 2]>,
}

impl BrickRanges {
    /// Bricks along an axis of `nodes` nodes: its `nodes - 1` inner cells
    /// in runs of [`BRICK_CELLS`], at least one.
    fn count(nodes: usize) -> usize {
        nodes.saturating_sub(1).div_ceil(BRICK_CELLS).max(1)
    }

    /// The nodes brick `b` spans along an axis of `nodes` nodes.
    fn nodes(b: usize, nodes: usize) -> std::ops::RangeInclusive<usize> {
        let first = b * BRICK_CELLS;
        first..=(first + BRICK_CELLS).min(nodes - 1)
    }

    fn of<T: NodalValue>(values: &[T], dims: [usize; DIM]) -> Self {
        let counts = dims.map(Self::count);
        let mut ranges = Vec::with_capacity(counts.iter().product());
        for bz in 0..counts[2] {
            for by in 0..counts[1] {
                for bx in 0..counts[0] {
                    let mut range = [f64::INFINITY, f64::NEG_INFINITY];
                    for k in Self::nodes(bz, dims[2]) {
                        for j in Self::nodes(by, dims[1]) {
                            let row = dims[0] * (j + dims[1] * k);
                            for &v in &values
                                [row + bx * BRICK_CELLS..=row + *Self::nodes(bx, dims[0]).end()]
                            {
                                let v = v.to_f64();
                                range = [range[0].min(v), range[1].max(v)];
                            }
                        }
                    }
                    ranges.push(range);
                }
            }
        }
        Self { counts, ranges }
    }

    fn range(&self, brick: [usize; DIM]) -> [f64; 2] {
        self.ranges[brick[0] + self.counts[0] * (brick[1] + self.counts[1] * brick[2])]
    }

    fn bytes(&self) -> usize {
        self.ranges.len() * std::mem::size_of::<[f64; 2]>()
    }
}

impl VoxelField {
    pub fn new(volume: Volume) -> Self {
        let axes = volume.dims.map(LatticeAxis::cell_centred);
        let bricks = super::samples::each!(&volume.samples, v => BrickRanges::of(v, volume.dims));
        Self {
            volume,
            axes,
            bricks,
        }
    }

    pub fn volume(&self) -> &Volume {
        &self.volume
    }

    /// The smallest and largest voxel value (the field's range).
    pub fn value_range(&self) -> [f64; 2] {
        self.bricks
            .ranges
            .iter()
            .fold([f64::INFINITY, f64::NEG_INFINITY], |[low, high], r| {
                [low.min(r[0]), high.max(r[1])]
            })
    }

    /// Bricks along each axis.
    pub fn brick_counts(&self) -> [usize; DIM] {
        self.bricks.counts
    }

    /// Bytes held: the voxels in their sample type and the brick ranges.
    pub fn bytes(&self) -> usize {
        self.volume.voxels() * self.volume.sample_type().size() + self.bricks.bytes()
    }

    fn lattice<'a, T: NodalValue>(&self, values: &'a [T]) -> Lattice<'a, T> {
        Lattice::dense(values, self.axes)
    }

    /// The interpolant at `x` in the unit cube.
    pub fn evaluate(&self, x: [f64; DIM]) -> f64 {
        super::samples::each!(&self.volume.samples, v => self.lattice(v).at(x))
    }

    /// The interpolant and its gradient (unit-cube coordinates) at `x`.
    pub fn evaluate_with_gradient(&self, x: [f64; DIM]) -> (f64, [f64; DIM]) {
        super::samples::each!(&self.volume.samples, v => self.lattice(v).at_with_gradient(x))
    }

    /// The exact segments along `origin + s direction` for `s` in `[enter,
    /// leave]`, every cell walked.
    pub fn walk(
        &self,
        origin: [f64; DIM],
        direction: [f64; DIM],
        enter: f64,
        leave: f64,
    ) -> VoxelWalk<'_> {
        walk_of(self, Ray::new(origin, direction, enter, leave), None)
    }

    /// As [`VoxelField::walk`], but every constant brick (exactly one
    /// segment) and every brick whose range `[low, high]` `skip` rules out
    /// is yielded as one constant segment at `low` (see the module docs).
    /// The predicate is asked once per non-constant brick, when the ray
    /// reaches it, so it may depend on what the caller has seen so far
    /// (MIP: a brick whose `high` cannot beat the running maximum).
    pub fn walk_skipping<'a>(
        &'a self,
        origin: [f64; DIM],
        direction: [f64; DIM],
        enter: f64,
        leave: f64,
        skip: &'a dyn Fn(f64, f64) -> bool,
    ) -> VoxelWalk<'a> {
        walk_of(self, Ray::new(origin, direction, enter, leave), Some(skip))
    }
}

/// A ray's parameters, as the walks take them.
#[derive(Clone, Copy)]
struct Ray {
    origin: [f64; DIM],
    direction: [f64; DIM],
    enter: f64,
    leave: f64,
}

impl Ray {
    fn new(origin: [f64; DIM], direction: [f64; DIM], enter: f64, leave: f64) -> Self {
        Self {
            origin,
            direction,
            enter,
            leave,
        }
    }
}

/// The walk over one sample type's lattice, and [`VoxelWalk`] over all:
/// one variant per sample type, so a ray's walk lives on the stack.
macro_rules! voxel_walk_types {
    ($($variant:ident($t:ty)),*) => {
        /// A ray's segments through a [`VoxelField`], whatever the voxels'
        /// sample type.
        pub enum VoxelWalk<'a> {
            $($variant(BrickWalk<'a, $t>),)*
        }

        impl VoxelWalk<'_> {
            /// Cells walked plus bricks skipped: the walk's deterministic
            /// cost.
            pub fn cells(&self) -> u64 {
                match self {
                    $(VoxelWalk::$variant(w) => w.cells(),)*
                }
            }

            /// Calls `f` with every remaining segment, in order: the sample
            /// type is dispatched once per ray, not once per segment.
            #[inline]
            pub fn for_each_segment(&mut self, f: impl FnMut(Segment)) {
                match self {
                    $(VoxelWalk::$variant(w) => w.by_ref().for_each(f),)*
                }
            }
        }

        impl Iterator for VoxelWalk<'_> {
            type Item = Segment;

            #[inline]
            fn next(&mut self) -> Option<Segment> {
                match self {
                    $(VoxelWalk::$variant(w) => w.next(),)*
                }
            }
        }

        /// The walk of `ray` through `field`'s lattice of its sample type.
        fn walk_of<'a>(
            field: &'a VoxelField,
            ray: Ray,
            skip: Option<&'a dyn Fn(f64, f64) -> bool>,
        ) -> VoxelWalk<'a> {
            match &field.volume.samples {
                $(Samples::$variant(v) => VoxelWalk::$variant(BrickWalk::new(
                    field.lattice(v),
                    &field.bricks,
                    ray,
                    skip,
                )),)*
            }
        }
    };
}
voxel_walk_types!(
    U8(u8),
    I8(i8),
    U16(u16),
    I16(i16),
    U32(u32),
    I32(i32),
    F32(f32),
    F64(f64)
);

/// The bricks along a ray, each walked cell by cell or skipped whole.
pub struct BrickWalk<'a, T> {
    lattice: Lattice<'a, T>,
    bricks: &'a BrickRanges,
    skip: Option<&'a dyn Fn(f64, f64) -> bool>,
    ray: Ray,
    /// The ray's position at its entry; the walk's parameters are re-based
    /// there (`s - enter`).
    based: [f64; DIM],
    start: f64,
    leave: f64,
    brick: [usize; DIM],
    step: [i64; DIM],
    /// Re-based parameter of the next brick-plane crossing per axis.
    next: [f64; DIM],
    /// The cell walk of the current run of walked bricks.
    cells: Option<CellWalk<'a, T>>,
    /// Cells of the finished runs' walks and bricks skipped.
    walked: u64,
    done: bool,
}

impl<'a, T: NodalValue> BrickWalk<'a, T> {
    fn new(
        lattice: Lattice<'a, T>,
        bricks: &'a BrickRanges,
        ray: Ray,
        skip: Option<&'a dyn Fn(f64, f64) -> bool>,
    ) -> Self {
        let based: [f64; DIM] =
            std::array::from_fn(|j| ray.origin[j] + ray.enter * ray.direction[j]);
        let step = ray.direction.map(|d| (d > 0.0) as i64 - (d < 0.0) as i64);
        let brick = std::array::from_fn(|j| {
            brick_of(&lattice.axes[j], bricks.counts[j], based[j], step[j])
        });
        let mut walk = Self {
            lattice,
            bricks,
            skip,
            ray,
            based,
            start: 0.0,
            leave: ray.leave - ray.enter,
            brick,
            step,
            next: [f64::INFINITY; DIM],
            cells: None,
            walked: 0,
            done: ray.leave.partial_cmp(&ray.enter) != Some(std::cmp::Ordering::Greater),
        };
        for j in 0..DIM {
            walk.next[j] = walk.crossing(j);
        }
        walk
    }

    /// Cells walked plus bricks skipped so far.
    pub fn cells(&self) -> u64 {
        self.walked + self.cells.as_ref().map_or(0, CellWalk::cells)
    }

    /// Re-based parameter where the ray leaves its brick along `j`.
    fn crossing(&self, j: usize) -> f64 {
        let brick = self.brick[j];
        let plane = match self.step[j] {
            1 if brick + 1 < self.bricks.counts[j] => brick + 1,
            -1 if brick > 0 => brick,
            _ => return f64::INFINITY,
        };
        let axis = &self.lattice.axes[j];
        let x = axis.offset + (plane * BRICK_CELLS) as f64 * axis.spacing;
        ((x - self.based[j]) / self.ray.direction[j]).max(self.start)
    }

    /// The next brick's re-based interval and range, stepping past it.
    fn next_brick(&mut self) -> Option<(f64, f64, [f64; 2])> {
        while !self.done {
            let j = (0..DIM)
                .min_by(|&a, &b| self.next[a].total_cmp(&self.next[b]))
                .unwrap_or(0);
            let end = self.next[j].min(self.leave);
            let (start, brick) = (self.start, self.brick);
            if end >= self.leave {
                self.done = true;
            } else {
                self.brick[j] = (self.brick[j] as i64 + self.step[j]) as usize;
                self.start = end;
                self.next[j] = self.crossing(j);
            }
            if end > start {
                return Some((start, end, self.bricks.range(brick)));
            }
        }
        None
    }
}

/// The brick `x` lies in along `axis` (of `count` bricks); on a brick
/// plane, the one a ray moving along `step` enters.
fn brick_of(axis: &LatticeAxis, count: usize, x: f64, step: i64) -> usize {
    let scaled = (x - axis.offset) / (BRICK_CELLS as f64 * axis.spacing);
    if scaled.is_nan() || scaled <= 0.0 {
        return 0;
    }
    let brick = scaled.floor();
    let brick = if step < 0 && brick == scaled {
        brick - 1.0
    } else {
        brick
    };
    (brick as usize).min(count - 1)
}

impl<T: NodalValue> Iterator for BrickWalk<'_, T> {
    type Item = Segment;

    #[inline]
    fn next(&mut self) -> Option<Segment> {
        loop {
            if let Some(segment) = self.cells.as_mut().and_then(Iterator::next) {
                return Some(segment);
            }
            let (start, end, [low, high]) = self.next_brick()?;
            if self.skip.is_some_and(|skip| low == high || skip(low, high)) {
                if let Some(cells) = self.cells.take() {
                    self.walked += cells.cells();
                }
                self.walked += 1;
                return Some(Segment {
                    start: self.ray.enter + start,
                    length: end - start,
                    cubic: [low, 0.0, 0.0, 0.0],
                });
            }
            let Ray {
                origin,
                direction,
                enter,
                ..
            } = self.ray;
            match &mut self.cells {
                // The run of walked bricks goes on: so does its cell walk.
                Some(cells) => cells.extend(enter + end),
                None => {
                    self.cells =
                        Some(
                            self.lattice
                                .walk(origin, direction, enter + start, enter + end),
                        )
                }
            }
        }
    }
}

#[cfg(test)]
mod tests;
