//! Real NIfTI volumes (the nilearn wheel's MNI152 T1 and NeuroVault map,
//! say) against nibabel's facts of them: dims, spacing, the first voxel's
//! centre, the file's axes, the sum and first moments of the RAS+ data and
//! sampled voxels. A check to run by hand where the files and nibabel are
//! (not part of the test suite, which has no real data):
//!
//! ```text
//! python3 scripts/nifti-fixtures.py --real OUT.json FILE...
//! cargo run --release -p sparse-grid --example nifti_against_nibabel -- OUT.json
//! ```

#[path = "../tests/nifti_facts/mod.rs"]
mod nifti_facts;

use nifti_facts::{close, numbers};
use serde_json::Value;
use sparse_grid::volume::{Limits, Volume};
use std::path::Path;

fn main() {
    let path = std::env::args()
        .nth(1)
        .expect("usage: nifti_against_nibabel FACTS.json (scripts/nifti-fixtures.py --real)");
    let facts: Vec<Value> = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    for fact in &facts {
        let name = fact["file"].as_str().unwrap();
        let volume = Volume::read_any_within(Path::new(name), &Limits::default()).unwrap();
        let dims: Vec<f64> = volume.dims.iter().map(|&d| d as f64).collect();
        assert_eq!(dims, numbers(&fact["dims"]), "{name}");
        close(&volume.spacing, &numbers(&fact["spacing"]), name);
        close(
            &volume.origin.unwrap(),
            &numbers(&fact["first_centre"]),
            name,
        );
        let o = volume.orientation.as_ref().unwrap();
        assert_eq!(o.file_axes, fact["file_axes"].as_str().unwrap(), "{name}");
        let [nx, ny, _] = volume.dims;
        let (mut sum, mut moments) = (0.0, [0.0; 3]);
        for (n, v) in volume.values().enumerate() {
            let index = [n % nx, n / nx % ny, n / (nx * ny)];
            sum += v;
            for a in 0..3 {
                moments[a] += v * index[a] as f64;
            }
        }
        let relative = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1.0);
        assert!(
            relative(sum, fact["sum"].as_f64().unwrap()),
            "{name}: sum {sum}"
        );
        for (a, m) in numbers(&fact["moments"]).iter().enumerate() {
            assert!(
                relative(moments[a], *m),
                "{name}: moment {a} {} vs {m}",
                moments[a]
            );
        }
        for voxel in fact["voxels"].as_array().unwrap() {
            let v = numbers(voxel);
            let n = v[0] as usize + nx * (v[1] as usize + ny * v[2] as usize);
            let value = volume.values_in(n..n + 1).next().unwrap();
            assert!((value - v[3]).abs() <= 1e-6, "{name} at {v:?}: {value}");
        }
        eprintln!(
            "{name}: {:?} voxels as nibabel reads them ({} to RAS)",
            volume.dims, o.file_axes
        );
    }
}
