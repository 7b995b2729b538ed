//! Version 3 files: round trips in every dimension, 3D kept as version 2,
//! and every lie a header or a point table can tell, named.

use super::super::tests::{damage, encode_version_1, resealed};
use super::super::{decode_any, decode_dataset, encode, load_any, HEADER_LEN};
use super::*;
use crate::nd::functions::{genz_gaussian, moving_gaussian};
use crate::{analytic, Basis, RegularGrid};

fn regular(dim: usize, basis: Basis, level: u32) -> NdGrid {
    NdGrid::regular(dim, basis, level)
        .unwrap()
        .sample(genz_gaussian)
        .unwrap()
}

fn adaptive(dim: usize, basis: Basis) -> NdGrid {
    let (grid, _) =
        NdGrid::refine_to_tolerance(dim, basis, 2, moving_gaussian_or_genz(dim), 5e-3, 4000)
            .unwrap();
    assert!(
        grid.regular_level().is_none(),
        "{dim}D {basis} came out regular"
    );
    grid
}

fn moving_gaussian_or_genz(dim: usize) -> fn(&[f64]) -> f64 {
    match dim >= 4 {
        true => moving_gaussian,
        false => genz_gaussian,
    }
}

/// Same dimension, basis, points (in order) and surpluses (bit for bit).
fn assert_same(a: &NdGrid, b: &NdGrid) {
    assert_eq!((a.dim(), a.basis()), (b.dim(), b.basis()));
    assert_eq!(a.regular_level(), b.regular_level());
    assert_eq!(a.points(), b.points());
    let bits = |g: &NdGrid| {
        g.coefficients()
            .iter()
            .map(|c| c.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(a), bits(b));
}

#[test]
fn grids_of_every_dimension_and_basis_survive_a_file_bit_for_bit() {
    for basis in Basis::ALL {
        for (dim, level) in [(2, 5), (4, 4), (6, 3), (10, 2)] {
            let grid = regular(dim, basis, level);
            let bytes = encode_nd(&grid);
            assert_eq!(bytes[8..12], VERSION_ND.to_le_bytes());
            // A regular grid: header, surpluses, checksum; nothing else.
            assert_eq!(bytes.len(), HEADER_LEN + 8 * grid.num_points() + 4);
            assert_same(&decode_nd(&bytes).unwrap(), &grid);
            assert_eq!(dimension_of(&bytes[..HEADER_LEN]).unwrap(), dim);
        }
        for dim in [2, 4, 5] {
            let grid = adaptive(dim, basis);
            let bytes = encode_nd(&grid);
            let back = decode_nd(&bytes).unwrap();
            assert_eq!(back.num_points(), grid.num_points());
            for (point, &c) in grid.points().iter().zip(grid.coefficients()) {
                let p = back.position_of(point).expect("every point read back");
                assert_eq!(back.coefficients()[p].to_bits(), c.to_bits());
            }
            let x = vec![0.3; dim];
            assert_eq!(back.evaluate(&x).unwrap(), grid.evaluate(&x).unwrap());
        }
    }
    let path = std::env::temp_dir().join(format!("sgrid-nd-{}.sgrid", std::process::id()));
    let grid = adaptive(6, Basis::Linear);
    save_nd(&grid, &path).unwrap();
    let loaded = load_nd(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    assert_eq!(loaded.num_points(), grid.num_points());
}

/// What a point costs in a version-3 adaptive file (besides its surplus).
#[test]
fn an_adaptive_point_takes_a_few_bits_besides_its_surplus() {
    for dim in [4, 6, 10] {
        let (grid, _) = NdGrid::refine_to_tolerance(
            dim,
            Basis::Linear,
            2,
            moving_gaussian_or_genz(dim),
            1e-3,
            60_000,
        )
        .unwrap();
        let bytes = encode_nd(&grid);
        let per_point = bytes.len() as f64 / grid.num_points() as f64;
        println!(
            "{dim}D adaptive, {} points in {} subspaces: {per_point:.2} bytes a point",
            grid.num_points(),
            grid.num_subspaces()
        );
        assert!(per_point < 8.0 + 3.0, "{per_point}");
    }
}

#[test]
fn a_3d_grid_is_still_written_as_version_2_and_read_back_as_3d() {
    for grid in [
        regular(3, Basis::LinearBoundary, 4),
        adaptive(3, Basis::ModLinear),
    ] {
        let bytes = encode_nd(&grid);
        assert_eq!(bytes[8..12], 2u32.to_le_bytes());
        let three = decode_any(&bytes).unwrap();
        assert_eq!(
            matches!(three, Grid::Regular(_)),
            grid.regular_level().is_some()
        );
        assert_eq!(dimension_of(&bytes).unwrap(), 3);
        let back = decode_nd(&bytes).unwrap();
        assert_eq!(back.dim(), 3);
        for x in [[0.1, 0.5, 0.9], [0.3, 0.3, 0.7]] {
            let value = grid.evaluate(&x).unwrap();
            assert!((three.evaluate(x) - value).abs() <= 1e-14);
            assert!((back.evaluate(&x).unwrap() - value).abs() <= 1e-14);
        }
    }
    // Version 1 and 2 files of the 3D types, as NdGrids.
    let three = RegularGrid::from_function(4, analytic::genz_continuous).unwrap();
    for bytes in [
        encode(&three),
        encode_version_1(&Grid::Regular(three.clone())),
    ] {
        let back = decode_nd(&bytes).unwrap();
        assert_eq!((back.dim(), back.regular_level()), (3, Some(4)));
        let x = [0.2, 0.6, 0.4];
        assert!((back.evaluate(&x).unwrap() - three.evaluate(x)).abs() <= 1e-14);
    }
}

#[test]
fn the_3d_readers_refuse_a_version_3_file_by_name() {
    let bytes = encode_nd(&regular(6, Basis::Linear, 3));
    let expected = "this file holds a 6-dimensional grid: choose three volume axes (a scene's `reduction`, or `sgrid reduce`)";
    assert_eq!(decode_any(&bytes).unwrap_err().to_string(), expected);
    assert_eq!(decode_dataset(&bytes).unwrap_err().to_string(), expected);
    let path = std::env::temp_dir().join(format!("sgrid-nd-3d-{}.sgrid", std::process::id()));
    // Told from the header alone: the rest of the file may be missing.
    std::fs::write(&path, &bytes[..HEADER_LEN]).unwrap();
    let error = load_any(&path).unwrap_err().to_string();
    std::fs::remove_file(&path).unwrap();
    assert_eq!(error, expected);
    assert_eq!(
        super::super::kind_of(&bytes),
        super::super::FileKind::NdGrid
    );
}

#[test]
fn a_lying_version_3_header_is_refused_by_name() {
    let regular_file = encode_nd(&regular(4, Basis::Linear, 4));
    let adaptive_file = encode_nd(&adaptive(5, Basis::LinearBoundary));
    let error = |bytes: &[u8], edit: &dyn Fn(&mut Vec<u8>)| {
        let mut bytes = bytes.to_vec();
        edit(&mut bytes);
        decode_nd(&resealed(bytes)).unwrap_err().to_string()
    };
    for file in [&regular_file, &adaptive_file] {
        for dim in [0u8, 1, 3, 11, 255] {
            let said = error(file, &|b| b[14] = dim);
            assert!(said.contains(&format!("dimension code {dim}")), "{said}");
        }
        // A point count past what the file holds: refused by length,
        // before anything is allocated for it.
        let said = error(file, &|b| {
            b[16..24].copy_from_slice(&(1u64 << 40).to_le_bytes())
        });
        assert!(
            said.contains("truncated") || said.contains("a level-4 regular grid has"),
            "{said}"
        );
        let said = error(file, &|b| b[24] = 1);
        assert!(said.contains("flags code 1"), "{said}");
        let said = error(file, &|b| b[15] = 40);
        assert!(said.contains("level 40"), "{said}");
        let said = error(file, &|b| b[12] = 7);
        assert!(said.contains("basis code 7"), "{said}");
    }
    // The regular file's dimension changed: its count is another grid's.
    let said = error(&regular_file, &|b| b[14] = 5);
    assert!(said.contains("a level-4 regular grid has"), "{said}");
    // The adaptive file's dimension changed: its table no longer parses
    // (slots run into counts), or its points are refused.
    for dim in [2u8, 4, 6, 10] {
        let said = error(&adaptive_file, &|b| b[14] = dim);
        assert!(said.contains("point"), "{dim}: {said}");
    }
    // A finest level that is not the points' one.
    let said = error(&adaptive_file, &|b| b[15] += 1);
    assert!(said.contains("finest level"), "{said}");
    // Damage without resealing: the checksum.
    let mut flipped = adaptive_file.clone();
    flipped[HEADER_LEN + 3] ^= 0x10;
    assert!(decode_nd(&flipped)
        .unwrap_err()
        .to_string()
        .contains("checksum"));
    for cut in 0..regular_file.len() {
        assert!(decode_nd(&regular_file[..cut]).is_err(), "cut at {cut}");
    }
}

mod hostile {
    use super::*;
    use proptest::prelude::*;

    /// Valid version-3 files: regular and adaptive, several dimensions.
    fn files() -> Vec<Vec<u8>> {
        vec![
            encode_nd(&regular(4, Basis::Linear, 3)),
            encode_nd(&regular(2, Basis::LinearBoundary, 4)),
            encode_nd(&adaptive(5, Basis::ModLinear)),
            encode_nd(&adaptive(2, Basis::LinearBoundary)),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// Byte edits anywhere, a cut, junk appended, resealed or not: a
        /// grid or a named error from every reader, never a panic.
        #[test]
        fn a_mutated_version_3_file_is_ok_or_a_named_error(
            which in 0usize..4,
            damage in damage(),
        ) {
            let bytes = damage.apply(files()[which].clone());
            if let Err(error) = decode_nd(&bytes) {
                prop_assert!(!error.to_string().is_empty());
            }
            let _ = decode_dataset(&bytes);
            let _ = dimension_of(&bytes);
        }

        /// Random header fields (dimension, level, count, flags) and table
        /// bytes, checksum fixed, so that every check behind them runs.
        #[test]
        fn a_lying_version_3_header_or_table_is_ok_or_a_named_error(
            which in 0usize..4,
            header in proptest::collection::vec(any::<u8>(), 13),
            table in proptest::collection::vec(any::<u8>(), 0..24),
        ) {
            let mut bytes = files()[which].clone();
            bytes[12..HEADER_LEN].copy_from_slice(&header);
            bytes[12] %= 4;
            bytes[13] %= 3;
            let end = (HEADER_LEN + table.len()).min(bytes.len() - 4);
            bytes[HEADER_LEN..end].copy_from_slice(&table[..end - HEADER_LEN]);
            if let Err(error) = decode_nd(&resealed(bytes)) {
                prop_assert!(!error.to_string().is_empty());
            }
        }
    }
}
