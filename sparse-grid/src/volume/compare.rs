//! How well a grid reproduces the volume it was built from: the errors at
//! every voxel centre, where the build sampled the volume's own values.

use super::Volume;
use crate::Grid;

/// Errors of an interpolant against a volume's voxels, over every voxel
/// centre ([`Volume::voxel_centre`], the mapping `sgrid build` samples).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VoxelErrors {
    pub voxels: usize,
    /// `max |grid - voxel|`.
    pub max: f64,
    /// `sqrt(mean (grid - voxel)^2)`.
    pub rms: f64,
    /// The voxels' value range, `max - min`: the PSNR's peak.
    pub range: f64,
}

impl VoxelErrors {
    /// Peak signal-to-noise ratio in dB, `20 log10(range / rms)`: infinite
    /// for an exact grid, `None` for a constant volume (no range).
    pub fn psnr(&self) -> Option<f64> {
        (self.range > 0.0).then(|| 20.0 * (self.range / self.rms).log10())
    }
}

impl Volume {
    /// The errors of `grid` at every voxel centre, evaluated `threads` at
    /// a time (a z-slice per batch, so memory stays one slice of points).
    pub fn errors_of(&self, grid: &Grid, threads: usize) -> VoxelErrors {
        let [nx, ny, nz] = self.dims;
        let (mut max, mut squares) = (0.0f64, 0.0f64);
        let mut points = Vec::with_capacity(nx * ny);
        for k in 0..nz {
            points.clear();
            for j in 0..ny {
                for i in 0..nx {
                    points.push(self.voxel_centre([i, j, k]));
                }
            }
            let values = grid.evaluate_batch(&points, threads);
            let slice = self.values_in(k * nx * ny..(k + 1) * nx * ny);
            for (value, voxel) in values.iter().zip(slice) {
                let e = (value - voxel).abs();
                max = max.max(e);
                squares += e * e;
            }
        }
        let (low, high) = self.value_range();
        VoxelErrors {
            voxels: self.voxels(),
            max,
            rms: (squares / self.voxels() as f64).sqrt(),
            range: high - low,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Basis, RegularGrid};

    /// A 4 x 2 x 4 volume of a trilinear field of the voxel-centre
    /// coordinates. Its centres are dyadic (levels 3, 2, 3) and
    /// [`Volume::sample`] is the field, clamped per axis beyond the outer
    /// centres: a sum of tensor products of 1D piecewise-linear functions
    /// with kinks at levels 3, 2, 3. A `linearBoundary` regular grid holding
    /// subspace (3, 2, 3), `|l|_1 = 8`, i.e. level 6 and up, reproduces it
    /// exactly everywhere, not only at the voxel centres (which are then
    /// grid points).
    fn trilinear() -> Volume {
        let dims = [4, 2, 4];
        let centres = Volume::new(dims, vec![0.0; 32]);
        let mut values = vec![0.0; 32];
        for k in 0..4 {
            for j in 0..2 {
                for i in 0..4 {
                    let [x, y, z] = centres.voxel_centre([i, j, k]);
                    values[i + 4 * (j + 2 * k)] = 10.0 + 3.0 * x - 7.0 * y + 2.0 * z + 5.0 * x * y
                        - 4.0 * y * z
                        + 8.0 * x * y * z;
                }
            }
        }
        Volume::new(dims, values)
    }

    fn build(volume: &Volume, basis: Basis, level: u32) -> Grid {
        let grid = RegularGrid::sample(basis, level, |x| volume.sample(x), |_, _| {}).unwrap();
        Grid::Regular(grid)
    }

    /// Tolerance: exact up to rounding, 1e-12 of the value range.
    #[test]
    fn a_trilinear_volume_is_reproduced_exactly_at_every_voxel() {
        let volume = trilinear();
        for level in [6, 7] {
            let errors = volume.errors_of(&build(&volume, Basis::LinearBoundary, level), 2);
            assert_eq!(errors.voxels, 32);
            assert!(
                errors.max <= 1e-12 * errors.range,
                "level {level}: {errors:?}"
            );
            assert!(errors.psnr().unwrap() > 240.0, "{errors:?}");
            let grid = build(&volume, Basis::LinearBoundary, level);
            for n in 0..1000 {
                let x = [
                    n as f64 / 999.0,
                    (n * 7 % 1000) as f64 / 999.0,
                    (n * 13 % 1000) as f64 / 999.0,
                ];
                let e = (grid.evaluate(x) - volume.sample(x)).abs();
                assert!(e <= 1e-12 * errors.range, "level {level} at {x:?}: {e}");
            }
        }
        // The same grid as an adaptive one, evaluated on 3 threads: the
        // same errors, bit for bit, as one thread and as the regular grid.
        let regular = build(&volume, Basis::LinearBoundary, 5);
        let Grid::Regular(g) = &regular else {
            unreachable!()
        };
        let adaptive = Grid::Adaptive(crate::AdaptiveGrid::from_regular(g));
        let (one, three) = (
            volume.errors_of(&adaptive, 1),
            volume.errors_of(&adaptive, 3),
        );
        assert_eq!(one, three);
        assert_eq!(one, volume.errors_of(&regular, 2));
        // One level short of subspace (3, 2, 3): no longer exact.
        let coarse = volume.errors_of(&build(&volume, Basis::LinearBoundary, 5), 1);
        assert!(coarse.max > 1e-6, "{coarse:?}");
    }

    /// Known errors: the zero grid against voxels 0 and 4 (2 x 1 x 1):
    /// max 4, RMS sqrt((0 + 16) / 2) = 2 sqrt 2, range 4, PSNR
    /// 20 log10(4 / 2 sqrt 2) = 10 log10 2 = 3.0103 dB.
    #[test]
    fn known_errors_and_psnr() {
        let volume = Volume::new([2, 1, 1], vec![0.0, 4.0]);
        let zero = Grid::Regular(RegularGrid::from_function(1, |_| 0.0).unwrap());
        let errors = volume.errors_of(&zero, 1);
        assert_eq!(errors.voxels, 2);
        assert_eq!(errors.max, 4.0);
        assert!((errors.rms - 8f64.sqrt()).abs() < 1e-15);
        assert_eq!(errors.range, 4.0);
        assert!((errors.psnr().unwrap() - 10.0 * 2f64.log10()).abs() < 1e-12);
        // Exact: infinite PSNR; constant voxels: none.
        let exact = VoxelErrors { rms: 0.0, ..errors };
        assert_eq!(exact.psnr(), Some(f64::INFINITY));
        let flat = Volume::new([2, 1, 1], vec![3.0, 3.0]).errors_of(&zero, 1);
        assert_eq!((flat.max, flat.range, flat.psnr()), (3.0, 0.0, None));
    }
}
