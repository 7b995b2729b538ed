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
            let slice = &self.values[k * nx * ny..(k + 1) * nx * ny];
            for (value, voxel) in values.iter().zip(slice) {
                let e = (value - voxel).abs();
                max = max.max(e);
                squares += e * e;
            }
        }
        let (low, high) = self
            .values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            });
        VoxelErrors {
            voxels: self.values.len(),
            max,
            rms: (squares / self.values.len() as f64).sqrt(),
            range: high - low,
        }
    }
}
