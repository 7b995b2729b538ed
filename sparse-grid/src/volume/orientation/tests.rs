use super::super::Volume;

fn scratch(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("sgrid-orientation-{}-{name}", std::process::id()))
}

/// A 4 x 3 x 2 float NRRD of distinct values under `geometry` lines.
fn nrrd(name: &str, geometry: &str) -> Volume {
    let values: Vec<f32> = (0..24).map(|v| (v * v) as f32).collect();
    let header = format!(
        "NRRD0004\ntype: float\ndimension: 3\nsizes: 4 3 2\nencoding: raw\nendian: little\n{geometry}\n\n"
    );
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    let path = scratch(name);
    std::fs::write(&path, [header.as_bytes(), &bytes].concat()).unwrap();
    let volume = Volume::read_nrrd(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    volume
}

fn at(volume: &Volume, [i, j, k]: [usize; 3]) -> f64 {
    let [nx, ny, _] = volume.dims;
    volume.samples.get(i + nx * (j + ny * k))
}

#[test]
fn a_flipped_nrrd_is_the_mirror_of_the_unflipped_one_voxel_for_voxel() {
    let plain = nrrd(
        "plain.nrrd",
        "space: RAS\nspace directions: (1,0,0) (0,2,0) (0,0,3)\nspace origin: (10,20,30)",
    );
    let flipped = nrrd(
        "flipped.nrrd",
        "space: RAS\nspace directions: (-1,0,0) (0,2,0) (0,0,3)\nspace origin: (10,20,30)",
    );
    assert_eq!((plain.dims, flipped.dims), ([4, 3, 2], [4, 3, 2]));
    for k in 0..2 {
        for j in 0..3 {
            for i in 0..4 {
                assert_eq!(at(&flipped, [i, j, k]), at(&plain, [3 - i, j, k]));
            }
        }
    }
    assert_eq!(plain.spacing, [1.0, 2.0, 3.0]);
    assert_eq!(flipped.spacing, plain.spacing);
    assert_eq!(plain.origin, Some([10.0, 20.0, 30.0]));
    // The flipped file's last x voxel is at 10 - 3: the new first one.
    assert_eq!(flipped.origin, Some([7.0, 20.0, 30.0]));
    let o = flipped.orientation.as_ref().unwrap();
    assert_eq!(
        (o.axes, o.file_axes.as_str(), o.source),
        ("RAS", "LAS", "space directions")
    );
    assert!(!o.is_oblique() && flipped.notes().is_empty());
    assert_eq!(plain.orientation.as_ref().unwrap().file_axes, "RAS");
}

#[test]
fn lps_nrrds_become_ras_and_permuted_axes_are_put_in_order() {
    let ras = nrrd(
        "ras.nrrd",
        "space: RAS\nspace directions: (1,0,0) (0,1,0) (0,0,1)\nspace origin: (1,2,3)",
    );
    // LPS (1,0,0) is RAS (-1,0,0): x and y mirror, the origin's x and y negate.
    let lps = nrrd(
        "lps.nrrd",
        "space: left-posterior-superior\nspace directions: (1,0,0) (0,1,0) (0,0,1)\nspace origin: (1,2,3)",
    );
    assert_eq!(lps.orientation.as_ref().unwrap().file_axes, "LPS");
    assert_eq!(lps.origin, Some([-4.0, -4.0, 3.0]));
    for [i, j, k] in [[0, 0, 0], [1, 2, 1], [3, 1, 0]] {
        assert_eq!(at(&lps, [i, j, k]), at(&ras, [3 - i, 2 - j, k]));
    }
    // Index axis 0 runs along y, axis 1 along x: the volume is transposed.
    let swapped = nrrd(
        "swapped.nrrd",
        "space: RAS\nspace directions: (0,2,0) (0.5,0,0) (0,0,1)",
    );
    assert_eq!(swapped.dims, [3, 4, 2]);
    assert_eq!(swapped.spacing, [0.5, 2.0, 1.0]);
    assert_eq!(swapped.orientation.as_ref().unwrap().file_axes, "ARS");
    for [i, j, k] in [[0, 0, 0], [2, 1, 1], [1, 3, 0]] {
        assert_eq!(at(&swapped, [i, j, k]), at(&ras, [j, i, k]));
    }
    // A space without anatomical letters is taken as it is.
    let plain = nrrd(
        "plain-space.nrrd",
        "space: 3D-right-handed\nspace directions: (1,0,0) (0,-1,0) (0,0,1)",
    );
    let o = plain.orientation.as_ref().unwrap();
    assert_eq!((o.axes, o.file_axes.as_str()), ("xyz", "+x-y+z"));
    assert_eq!(plain.origin, Some([0.0, -2.0, 0.0]));
}

#[test]
fn an_oblique_nrrd_is_snapped_to_the_nearest_axes_with_a_note() {
    let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    let oblique = nrrd(
        "oblique.nrrd",
        &format!(
            "space: RAS\nspace directions: ({c},{s},0) ({},{c},0) (0,0,1)\nspace origin: (0,0,0)",
            -s
        ),
    );
    let o = oblique.orientation.as_ref().unwrap();
    assert!((o.obliquity_degrees - 30.0).abs() < 1e-9, "{o:?}");
    let notes = oblique.notes();
    assert!(
        notes[0].contains("space directions is oblique by 30.000 degrees"),
        "{notes:?}"
    );
    assert_eq!(oblique.dims, [4, 3, 2]);
    // The box keeps the affine's centre of the volume.
    let centre = [1.5 * c - s, 1.5 * s + c, 0.5];
    let bounds = oblique.world_bounds();
    for (j, centre) in centre.iter().enumerate() {
        assert!(((bounds.min[j] + bounds.max[j]) / 2.0 - centre).abs() < 1e-12);
    }
    // Degenerate directions are refused by name.
    let path = scratch("degenerate.nrrd");
    let header = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 1 1 1\nencoding: raw\nspace: RAS\nspace directions: (1,0,0) (2,0,0) (0,0,1)\n\n";
    std::fs::write(&path, [header.as_bytes(), &[7u8]].concat()).unwrap();
    let error = Volume::read_nrrd(&path).unwrap_err().to_string();
    assert!(
        error.contains("`space directions`: the affine's axes are degenerate"),
        "{error}"
    );
    std::fs::remove_file(&path).unwrap();
}
