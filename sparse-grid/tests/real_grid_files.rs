//! The version-2 point set on the project's real adaptive grids
//! (`/work/data`, not in the repository; ignored by default):
//! `cargo test -p sparse-grid --release --test real_grid_files -- --ignored --nocapture`.

use sparse_grid::{file, AdaptiveGrid, Grid, GridPoint};
use std::collections::HashMap;
use std::path::Path;
use std::time::Instant;

/// Converting a version-1 file to version 2 keeps every point with its
/// surplus bit for bit and evaluation bit for bit (and, with `rays`, the
/// ray walks' segments), in at most 12 bytes a point.
fn check(path: &str, rays: bool) {
    let path = Path::new(path);
    if !path.exists() {
        eprintln!("{} is not here: skipped", path.display());
        return;
    }
    let started = Instant::now();
    let dataset = file::load_dataset(path).unwrap();
    let load_v1 = started.elapsed().as_secs_f64();
    let Grid::Adaptive(v1) = &dataset.grid else {
        panic!("{} is not adaptive", path.display());
    };
    let started = Instant::now();
    let bytes = file::encode_dataset(&dataset);
    let encode = started.elapsed().as_secs_f64();
    let started = Instant::now();
    let back = file::decode_dataset(&bytes).unwrap();
    let decode_v2 = started.elapsed().as_secs_f64();
    let Grid::Adaptive(v2) = &back.grid else {
        panic!("not adaptive");
    };
    let map = |g: &AdaptiveGrid| -> HashMap<GridPoint, u64> {
        g.points()
            .iter()
            .zip(g.coefficients())
            .map(|(p, c)| (*p, c.to_bits()))
            .collect()
    };
    assert_eq!(v2.num_points(), v1.num_points());
    assert_eq!(map(v2), map(v1));
    assert_eq!(v2.num_subspaces(), v1.num_subspaces());
    assert_eq!(v2.finest_level(), v1.finest_level());
    assert_eq!(back.world, dataset.world);
    let mut state = 1u64;
    for _ in 0..2000 {
        let x = std::array::from_fn(|_| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        });
        assert_eq!(v2.evaluate(x).to_bits(), v1.evaluate(x).to_bits());
    }
    if rays {
        // The renderer's global walk: the same segments.
        let started = Instant::now();
        let (a, b) = (&dataset.grid, &back.grid);
        let (ta, tb) = (a.ray_tables(0.0), b.ray_tables(0.0));
        for r in 0..3 {
            let t = r as f64 / 3.0;
            let origin = [-0.5, 0.1 + 0.8 * t, 0.3 + 0.4 * (1.0 - t)];
            let direction = [1.0, 0.2 * (t - 0.5), 0.1];
            let walk = |g: &Grid, tables| {
                g.ray_segments_with(tables, origin, direction, 0.5, 1.5)
                    .collect::<Vec<_>>()
            };
            assert_eq!(walk(a, &ta), walk(b, &tb), "ray {r}");
        }
        eprintln!("3 rays alike in {:.2} s", started.elapsed().as_secs_f64());
    }
    let old = std::fs::metadata(path).unwrap().len();
    let n = v1.num_points() as f64;
    eprintln!(
        "{}: {} points; version 1 {} bytes ({:.2} a point), version 2 {} bytes ({:.2} a point); load v1 {load_v1:.2} s, encode v2 {encode:.2} s, decode v2 {decode_v2:.2} s",
        path.display(),
        v1.num_points(),
        old,
        old as f64 / n,
        bytes.len(),
        bytes.len() as f64 / n
    );
    assert!(bytes.len() as f64 / n <= 12.0);
}

#[test]
#[ignore = "needs /work/data; 1 to 3 minutes"]
fn real_adaptive_grids_convert_to_version_2_identically_in_12_bytes_a_point() {
    check("/work/data/gd-adaptive-1e-2.sgrid", true);
    check("/work/data/mni-adaptive-20.sgrid", false);
}
