//! NIfTI volumes against nibabel: the fixtures of `tests/fixtures/nifti`,
//! written by nibabel 5.3 (`scripts/nifti-fixtures.py`), read here must give
//! nibabel's RAS+ data (`as_closest_canonical`) and world placement within
//! 1e-6; damaged headers made from them are refused by name.

use serde_json::Value;
use sparse_grid::volume::{Limits, Volume};
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/nifti")
}

mod nifti_facts;
use nifti_facts::{close, numbers};

#[test]
fn every_fixture_reads_as_nibabel_reads_it_in_ras_order() {
    let text = std::fs::read_to_string(fixtures().join("expected.json")).unwrap();
    let cases: Vec<Value> = serde_json::from_str(&text).unwrap();
    assert_eq!(cases.len(), 7);
    for case in &cases {
        let name = case["file"].as_str().unwrap();
        let path = fixtures().join(name);
        let volume = Volume::read_any_within(&path, &Limits::default()).unwrap();
        assert_eq!(volume, Volume::read_nifti(&path).unwrap(), "{name}");
        let dims: Vec<usize> = numbers(&case["dims"]).iter().map(|&d| d as usize).collect();
        assert_eq!(volume.dims.to_vec(), dims, "{name}");
        let values: Vec<f64> = volume.values().collect();
        close(
            &values,
            &numbers(&case["values"]),
            &format!("{name} values"),
        );
        close(
            &volume.spacing,
            &numbers(&case["spacing"]),
            &format!("{name} spacing"),
        );
        let orientation = volume.orientation.clone().expect("placed by its affine");
        assert_eq!(orientation.axes, "RAS", "{name}");
        assert_eq!(
            orientation.file_axes,
            case["file_axes"].as_str().unwrap(),
            "{name}"
        );
        let oblique = case["obliquity_degrees"].as_f64().unwrap();
        assert!(
            (orientation.obliquity_degrees - oblique).abs() < 1e-4,
            "{name}: {orientation:?}"
        );
        let origin = volume.origin.expect("an origin");
        let centre: Vec<f64> = (0..3)
            .map(|j| origin[j] + volume.spacing[j] * (volume.dims[j] - 1) as f64 / 2.0)
            .collect();
        close(
            &centre,
            &numbers(&case["centre"]),
            &format!("{name} centre"),
        );
        // Where the affine is axis-aligned, every voxel is where nibabel
        // puts it: the first voxel's centre, then the spacing.
        if oblique == 0.0 {
            close(
                &origin,
                &numbers(&case["first_centre"]),
                &format!("{name} origin"),
            );
            assert!(volume.notes().is_empty(), "{name}");
        } else {
            let notes = volume.notes();
            assert!(
                notes.len() == 1 && notes[0].contains("sform is oblique by 10.000 degrees"),
                "{name}: {notes:?}"
            );
        }
    }
}

#[test]
fn unsupported_niftis_are_refused_by_name() {
    let refused = |name: &str| {
        Volume::read_any_within(&fixtures().join(name), &Limits::default())
            .unwrap_err()
            .to_string()
    };
    let series = refused("series-refused.nii.gz");
    assert!(
        series.contains("dim[4] is 3: a series of 3 volumes"),
        "{series}"
    );
    let int64 = refused("int64-refused.nii");
    assert!(
        int64.contains("datatype 1024 (int64) is not read"),
        "{int64}"
    );
}

/// A copy of `ras-f32.nii` (NIfTI-1, 5 x 4 x 3 float32, little-endian)
/// with `damage` done to its bytes, read back.
fn damaged(name: &str, damage: impl Fn(&mut Vec<u8>)) -> String {
    let mut bytes = std::fs::read(fixtures().join("ras-f32.nii")).unwrap();
    damage(&mut bytes);
    let path = std::env::temp_dir().join(format!("sgrid-nifti-{}-{name}", std::process::id()));
    std::fs::write(&path, &bytes).unwrap();
    let error = Volume::read_any_within(&path, &Limits::default())
        .map(|v| format!("read {:?}", v.dims))
        .unwrap_or_else(|e| e.to_string());
    std::fs::remove_file(&path).unwrap();
    error
}

fn set_i16(bytes: &mut [u8], at: usize, value: i16) {
    bytes[at..at + 2].copy_from_slice(&value.to_le_bytes());
}

#[test]
fn damaged_headers_are_refused_by_name() {
    let said = |error: String, words: &str| assert!(error.contains(words), "{error}");
    said(
        damaged("truncated.nii", |b| b.truncate(200)),
        "ends inside its NIfTI header: 200 of its 348 bytes",
    );
    said(
        damaged("past.nii", |b| {
            b[108..112].copy_from_slice(&1e6f32.to_le_bytes())
        }),
        "vox_offset 1000000 lies past the end of the file (592 bytes)",
    );
    said(
        damaged("inside.nii", |b| {
            b[108..112].copy_from_slice(&100f32.to_le_bytes())
        }),
        "vox_offset 100 is not a whole number of bytes from 348 on",
    );
    said(
        damaged("zero.nii", |b| set_i16(b, 44, 0)),
        "dim[2] is 0, but each size must be at least 1",
    );
    said(
        damaged("negative.nii", |b| set_i16(b, 42, -3)),
        "dim[1] is -3",
    );
    said(damaged("rank.nii", |b| set_i16(b, 40, 9)), "dim[0] is 9");
    said(
        damaged("huge.nii", |b| {
            [42, 44, 46].iter().for_each(|&at| set_i16(b, at, i16::MAX))
        }),
        "more than the at most 268435456 accepted",
    );
    said(
        damaged("datatype.nii", |b| set_i16(b, 70, 99)),
        "datatype 99 (unknown) is not read",
    );
    said(
        damaged("short.nii", |b| b.truncate(500)),
        "the data is 148 bytes, but [5, 4, 3] voxels of f32 take 240",
    );
    said(
        damaged("nan.nii", |b| {
            b[352..356].copy_from_slice(&f32::NAN.to_le_bytes())
        }),
        "voxel 0 is NaN",
    );
    said(
        damaged("magic.nii", |b| b[344..348].copy_from_slice(b"xyz\0")),
        "not a volume",
    );
}
