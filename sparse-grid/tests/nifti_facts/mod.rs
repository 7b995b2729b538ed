//! Comparing what sparse-grid reads with nibabel's facts (JSON written by
//! `scripts/nifti-fixtures.py`): shared by `tests/nifti.rs` and
//! `examples/nifti_against_nibabel.rs`.

use serde_json::Value;

/// A JSON array of numbers.
pub fn numbers(value: &Value) -> Vec<f64> {
    value
        .as_array()
        .expect("an array")
        .iter()
        .map(|v| v.as_f64().expect("a number"))
        .collect()
}

/// `a` equals nibabel's `b` within 1e-6 in every entry.
pub fn close(a: &[f64], b: &[f64], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: {a:?} against {b:?}");
    for (x, y) in a.iter().zip(b) {
        assert!(
            (x - y).abs() <= 1e-6,
            "{what}: {a:?} against nibabel's {b:?}"
        );
    }
}
