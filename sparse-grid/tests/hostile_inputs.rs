//! Mutated SG++ files, raw volumes and NIfTI files (the formats whose readers have no
//! property tests of their own beside them): every result is a grid or an
//! error that names the problem, never a panic, and nothing is allocated
//! beyond what the input's length allows. (The grid file, NRRD and
//! Tasmanian readers have theirs in `file/tests.rs`, `volume/nrrd/tests.rs`
//! and `tasmanian/tests.rs`.)

use proptest::prelude::*;
use sparse_grid::sgpp;
use sparse_grid::volume::{SampleType, Volume};

const GRIDS: [(&str, &str); 3] = [
    (
        include_str!("fixtures/linear-l4.grid"),
        include_str!("fixtures/linear-l4.alpha"),
    ),
    (
        include_str!("fixtures/adaptive-linearBoundary.grid"),
        include_str!("fixtures/adaptive-linearBoundary.alpha"),
    ),
    (
        include_str!("fixtures/adaptive-modlinear.grid"),
        include_str!("fixtures/adaptive-modlinear.alpha"),
    ),
];

/// Grids of 4, 6 and 10 dimensions as SG++ wrote them, for `import_nd`.
const ND_GRIDS: [(&str, &str); 3] = [
    (
        include_str!("fixtures/nd/d4-linearBoundary-adaptive-genz_discontinuous.grid"),
        include_str!("fixtures/nd/d4-linearBoundary-adaptive-genz_discontinuous.alpha"),
    ),
    (
        include_str!("fixtures/nd/d6-modlinear-regular.grid"),
        include_str!("fixtures/nd/d6-modlinear-regular-genz_gaussian.alpha"),
    ),
    (
        include_str!("fixtures/nd/d10-linear-adaptive-genz_gaussian.grid"),
        include_str!("fixtures/nd/d10-linear-adaptive-genz_gaussian.alpha"),
    ),
];

/// `text` with bytes replaced, and cut short.
fn mutate(
    text: &str,
    edits: &[(prop::sample::Index, u8)],
    cut: Option<prop::sample::Index>,
) -> String {
    let mut bytes = text.as_bytes().to_vec();
    for (at, byte) in edits {
        let i = at.index(bytes.len());
        bytes[i] = *byte;
    }
    if let Some(cut) = cut {
        bytes.truncate(cut.index(bytes.len() + 1));
    }
    String::from_utf8_lossy(&bytes).into_owned()
}

/// A numeric token of `text` replaced by `number` (a lying count, level,
/// index or flag).
fn edit_token(text: &str, at: prop::sample::Index, number: &str) -> String {
    let k = at.index(text.split_whitespace().count());
    replace_token(text, k, number)
}

/// Token `k` of `text` (or the last one) replaced by `number`.
fn replace_token(text: &str, k: usize, number: &str) -> String {
    let mut out: Vec<&str> = text.split_whitespace().collect();
    let k = k.min(out.len() - 1);
    out[k] = number;
    out.join(" ")
}

fn import_both(grid: &str, alpha: &str) {
    for result in [
        sgpp::import(grid, alpha).map(|_| ()),
        sgpp::import_adaptive(grid, alpha).map(|_| ()),
    ] {
        if let Err(error) = result {
            assert!(!error.to_string().is_empty());
        }
    }
}

/// A d-dimensional import: a grid within what the text can hold, or a
/// named error.
fn import_nd(grid: &str, alpha: &str) {
    match sgpp::import_nd(grid, alpha) {
        Ok(imported) => {
            assert!(imported.num_points() <= grid.len() / (2 + 4 * imported.dim()));
            assert!((2..=sparse_grid::nd::MAX_DIM).contains(&imported.dim()));
        }
        Err(error) => assert!(!error.to_string().is_empty()),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// 3D files through both 3D imports, d-dimensional ones through
    /// `import_nd`.
    #[test]
    fn mutated_sgpp_files_are_grids_or_named_errors(
        which in 0..GRIDS.len() + ND_GRIDS.len(),
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..6),
        cut in proptest::option::of(any::<prop::sample::Index>()),
        in_alpha in any::<bool>(),
    ) {
        let ((grid, alpha), import): (_, fn(&str, &str)) = match which.checked_sub(GRIDS.len()) {
            None => (GRIDS[which], import_both),
            Some(nd) => (ND_GRIDS[nd], import_nd),
        };
        match in_alpha {
            false => import(&mutate(grid, &edits, cut), alpha),
            true => import(grid, &mutate(alpha, &edits, cut)),
        }
    }

    #[test]
    fn lying_sgpp_numbers_are_named(
        which in 0..GRIDS.len(),
        at in any::<prop::sample::Index>(),
        number in prop::sample::select(vec![
            "0", "1", "2", "3", "30", "31", "255", "4294967295", "4294967296",
            "18446744073709551615", "99999999999999999999", "-1", "nan", "inf", "1e308",
        ]),
    ) {
        let (grid, alpha) = GRIDS[which];
        import_both(&edit_token(grid, at, number), alpha);
    }

    #[test]
    fn lying_sgpp_nd_numbers_are_named(
        which in 0..ND_GRIDS.len(),
        at in any::<prop::sample::Index>(),
        number in prop::sample::select(vec![
            "0", "1", "2", "3", "4", "10", "11", "30", "31", "255", "4294967295", "4294967296",
            "18446744073709551615", "99999999999999999999", "-1", "nan", "inf", "1e308",
        ]),
        header in proptest::option::of(0usize..10),
    ) {
        let (grid, alpha) = ND_GRIDS[which];
        // The header's ten tokens (name, version, dimension, count, box
        // flag, the first box entries) are where lies do the most harm.
        let lying = match header {
            Some(k) => replace_token(grid, k, number),
            None => edit_token(grid, at, number),
        };
        import_nd(&lying, alpha);
    }

    #[test]
    fn raw_volumes_of_the_wrong_size_or_absurd_dims_are_named(
        length in 0usize..600,
        dims in prop::array::uniform3(prop::sample::select(vec![0usize, 1, 2, 5, 8, 1 << 20, usize::MAX])),
        kind in prop::sample::select(vec!["u8", "i16", "f32", "f64"]),
    ) {
        let path = std::env::temp_dir().join(format!("sparsecast-hostile-raw-{}-{length}", std::process::id()));
        std::fs::write(&path, vec![7u8; length]).unwrap();
        let sample = SampleType::parse(kind).unwrap();
        match Volume::read_raw(&path, dims, sample, false) {
            Ok(volume) => prop_assert_eq!(volume.voxels() * sample.size(), length),
            Err(error) => prop_assert!(!error.to_string().is_empty()),
        }
        let _ = std::fs::remove_file(&path);
    }
}

/// A small raw-encoded NRRD with spacings.
fn raw_nrrd() -> Vec<u8> {
    let mut bytes = b"NRRD0004\ntype: uint16\ndimension: 3\nsizes: 3 4 2\nspacings: 1 1.5 2\nendian: little\nencoding: raw\n\n".to_vec();
    bytes.extend((0u16..24).flat_map(|v| (100 + 7 * v).to_le_bytes()));
    bytes
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn mutated_raw_nrrd_files_are_volumes_or_named_errors(
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..6),
        cut in proptest::option::of(any::<prop::sample::Index>()),
        field in prop::sample::select(vec!["sizes: 3 4 2", "spacings: 1 1.5 2", "type: uint16", "dimension: 3"]),
        lie in prop::sample::select(vec![
            "sizes: 4294967296 4294967296 2", "sizes: 0 4 2", "sizes: 3 4", "spacings: nan 1 1",
            "spacings: -1 1 1", "spacings: 0 1 1", "type: float128", "dimension: 4", "",
        ]),
    ) {
        let text = String::from_utf8_lossy(&raw_nrrd()).replace(field, lie);
        let mut bytes = if lie.is_empty() { raw_nrrd() } else { text.into_bytes() };
        for (at, byte) in &edits {
            let i = at.index(bytes.len());
            bytes[i] = *byte;
        }
        if let Some(cut) = cut {
            bytes.truncate(cut.index(bytes.len() + 1));
        }
        let path = std::env::temp_dir().join(format!(
            "sparsecast-hostile-nrrd-{}-{:x}.nrrd",
            std::process::id(),
            bytes.iter().fold(0u64, |h, &b| h.wrapping_mul(31).wrapping_add(b as u64))
        ));
        std::fs::write(&path, &bytes).unwrap();
        match Volume::read_nrrd(&path) {
            Ok(volume) => prop_assert_eq!(volume.voxels(), volume.dims.iter().product::<usize>()),
            Err(error) => prop_assert!(!error.to_string().is_empty()),
        }
        let _ = std::fs::remove_file(&path);
    }
}

/// The nibabel fixtures (`fixtures/nifti`): NIfTI-1 and -2, raw and gzip,
/// sform, qform, big-endian.
const NIFTIS: [&[u8]; 5] = [
    include_bytes!("fixtures/nifti/ras-f32.nii"),
    include_bytes!("fixtures/nifti/permuted-u8.nii"),
    include_bytes!("fixtures/nifti/qform-u16.nii"),
    include_bytes!("fixtures/nifti/big-endian-i32.nii"),
    include_bytes!("fixtures/nifti/lps-i16-scaled.nii.gz"),
];

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// Bytes of a NIfTI header (or, gzip'd, of the stream) changed at
    /// random, or the file cut: a volume of its declared size, or a named
    /// error, never a panic. Edits land in the header (the first 352 bytes)
    /// twice as often as elsewhere.
    #[test]
    fn mutated_nifti_files_are_volumes_or_named_errors(
        which in 0..NIFTIS.len(),
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<bool>(), any::<u8>()), 0..6),
        cut in proptest::option::of(any::<prop::sample::Index>()),
    ) {
        let mut bytes = NIFTIS[which].to_vec();
        for (at, header, byte) in &edits {
            let span = if *header { bytes.len().min(352) } else { bytes.len() };
            let i = at.index(span);
            bytes[i] = *byte;
        }
        if let Some(cut) = cut {
            bytes.truncate(cut.index(bytes.len() + 1));
        }
        let path = std::env::temp_dir().join(format!(
            "sparsecast-hostile-nifti-{}-{:x}.nii",
            std::process::id(),
            bytes.iter().fold(0u64, |h, &b| h.wrapping_mul(31).wrapping_add(b as u64))
        ));
        std::fs::write(&path, &bytes).unwrap();
        match Volume::read_any_within(&path, &sparse_grid::volume::Limits::default()) {
            Ok(volume) => {
                prop_assert_eq!(volume.voxels(), volume.dims.iter().product::<usize>());
                let bounds = volume.world_bounds();
                prop_assert!(bounds.min.iter().chain(&bounds.max).all(|v| !v.is_nan()));
            }
            Err(error) => prop_assert!(!error.to_string().is_empty()),
        }
        let _ = std::fs::remove_file(&path);
    }
}
