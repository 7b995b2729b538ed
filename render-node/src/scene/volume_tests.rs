//! Scenes whose dataset is a volume (NRRD, NIfTI): read as voxels, whatever the
//! file's name, with the volume's world box, the facts of its voxels, and
//! a named error for hostile files.

use super::*;
use crate::shading::Trace;

/// A fresh folder for one test.
fn folder(name: &str) -> PathBuf {
    let folder =
        std::env::temp_dir().join(format!("sparsecast-volume-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&folder).unwrap();
    folder
}

/// An NRRD of `sizes` u8 voxels (x fastest, value `i + 2 j + 3 k`), 2 mm
/// spacing, its first centre at `(10, 20, 30)`.
fn nrrd(sizes: [usize; 3]) -> Vec<u8> {
    let header = format!(
        "NRRD0004\ntype: uchar\ndimension: 3\nsizes: {} {} {}\nspacings: 2 2 2\nspace origin: (10,20,30)\nencoding: raw\n\n",
        sizes[0], sizes[1], sizes[2]
    );
    let voxels = (0..sizes.iter().product::<usize>()).map(|v| {
        let (i, j, k) = (
            v % sizes[0],
            v / sizes[0] % sizes[1],
            v / sizes[0] / sizes[1],
        );
        (i + 2 * j + 3 * k) as u8
    });
    header.bytes().chain(voxels).collect()
}

#[test]
fn an_nrrd_dataset_renders_its_voxels_in_the_volumes_world_box() {
    let folder = folder("voxels");
    // Named as neither: the first bytes tell.
    std::fs::write(folder.join("brain.data"), nrrd([6, 5, 4])).unwrap();
    let scene = Scene::from_bytes_in(b"dataset = \"brain.data\"\n", Some(&folder)).unwrap();
    assert_eq!(scene.world_box.min, [9.0, 19.0, 29.0]);
    assert_eq!(scene.world_box.max, [21.0, 29.0, 37.0]);
    let model = scene.build_model().unwrap();
    let facts = model.facts(scene.description());
    assert_eq!(facts.storage, "voxels");
    assert_eq!(facts.points, 120);
    assert_eq!(facts.value_range, [0.0, 5.0 + 8.0 + 9.0]);
    assert!(scene
        .build_grid()
        .unwrap_err()
        .to_string()
        .contains("voxels, not a sparse grid"));
    // The default transfer function and iso-surface come from the voxels.
    let iso = scene.shading.isosurfaces[0].value;
    assert!(iso > 0.0 && iso < 22.0, "{iso}");
    // The field is linear: along x through the centre plane's middle the
    // integral is the mean value times the chord.
    let ray = crate::camera::Ray {
        origin: glam::DVec3::new(0.0, 24.0, 33.0),
        direction: glam::DVec3::X,
    };
    let xray = crate::shading::Shading {
        mode: crate::shading::Mode::Xray,
        ..scene.shading.clone()
    };
    // y = 24, z = 33 are voxel coordinates 2 and 1.5; x runs over 12 mm,
    // half a voxel constant at each end: mean i is 2.5.
    let expected = 12.0 * (2.5 + 2.0 * 2.0 + 3.0 * 1.5);
    let value = xray.trace(&model, &ray).value;
    assert!(
        (value - expected).abs() < 1e-12 * expected,
        "{value} vs {expected}"
    );
}

/// What the viewer's "Save view" writes for an opened NRRD (the dataset
/// made absolute) renders: a scene naming the NRRD.
#[test]
fn a_saved_view_of_an_nrrd_reads_back_and_renders() {
    let folder = folder("saved");
    std::fs::write(folder.join("v.nrrd"), nrrd([4, 4, 4])).unwrap();
    let scene = Scene::from_bytes_in(b"dataset = \"v.nrrd\"\n", Some(&folder)).unwrap();
    let file = SceneFile::of_frame(
        &scene.data_source(),
        Some(scene.world_box),
        &scene.view,
        &scene.rendering(),
    );
    let written = toml::to_string(&file).unwrap();
    let read = Scene::from_bytes(written.as_bytes()).unwrap();
    assert_eq!(read, scene, "{written}");
    let frame =
        crate::render::render_frame(&read.build_model().unwrap(), &read.shading, &read.view, 1);
    assert!(frame.is_ok());
}

/// Hostile volumes as a scene's dataset: each refused with the file and
/// the problem named, before anything large is allocated.
#[test]
fn hostile_nrrd_datasets_are_refused_by_name() {
    let folder = folder("hostile");
    let error = |name: &str, bytes: Option<&[u8]>| {
        if let Some(bytes) = bytes {
            std::fs::write(folder.join(name), bytes).unwrap();
        }
        let text = format!("dataset = \"{name}\"\n");
        format!(
            "{:#}",
            Scene::from_bytes_in(text.as_bytes(), Some(&folder)).unwrap_err()
        )
    };
    let header = |sizes: &str| {
        format!("NRRD0004\ntype: float\ndimension: 3\nsizes: {sizes}\nencoding: raw\nendian: little\n\n")
    };
    // Declared far larger than the default limit.
    let huge = error("huge.nrrd", Some(header("99999 99999 99999").as_bytes()));
    assert!(
        huge.contains("huge.nrrd") && huge.contains("more than the at most"),
        "{huge}"
    );
    // Truncated data.
    let short = [header("4 4 4").as_bytes(), &[0u8; 100]].concat();
    let truncated = error("short.nrrd", Some(&short));
    assert!(
        truncated.contains("short.nrrd") && truncated.contains("100 bytes"),
        "{truncated}"
    );
    // A detached data file away from its header.
    let away = format!(
        "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 1 1 1\nencoding: raw\ndata file: {}\n\n",
        std::env::temp_dir().join("elsewhere.raw").display()
    );
    let detached = error("away.nhdr", Some(away.as_bytes()));
    assert!(detached.contains("away.nhdr"), "{detached}");
    // A FIFO is refused at once, not waited on.
    let fifo = folder.join("fifo.nrrd");
    let _ = std::fs::remove_file(&fifo);
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    let piped = error("fifo.nrrd", None);
    assert!(
        piped.contains("fifo.nrrd") && piped.contains("FIFO"),
        "{piped}"
    );
}

/// A NIfTI dataset (nibabel's fixture, LPS-ish: x and y flipped, int16
/// scaled by 0.5 and -10) renders its voxels in RAS+ order, in the world box
/// nibabel's affine gives (first centre (22.5, 32, -7), spacing 1.5, 2,
/// 2.5, 6 x 5 x 4 voxels), and a PNG named as a dataset is refused as one.
#[test]
fn a_nifti_dataset_renders_its_voxels_in_its_affines_world_box() {
    let fixtures =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../sparse-grid/tests/fixtures/nifti");
    let folder = folder("nifti");
    std::fs::copy(
        fixtures.join("lps-i16-scaled.nii.gz"),
        folder.join("x.nii.gz"),
    )
    .unwrap();
    let scene = Scene::from_bytes_in(b"dataset = \"x.nii.gz\"\n", Some(&folder)).unwrap();
    assert_eq!(scene.world_box.min, [21.75, 31.0, -8.25]);
    assert_eq!(scene.world_box.max, [30.75, 41.0, 1.75]);
    assert!(
        scene.description().contains("(voxels)"),
        "{}",
        scene.description()
    );
    let model = scene.build_model().unwrap();
    let facts = model.facts(scene.description());
    assert_eq!((facts.storage.as_str(), facts.points), ("voxels", 120));
    std::fs::write(folder.join("shot.png"), b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR").unwrap();
    let error = Scene::from_bytes_in(b"dataset = \"shot.png\"\n", Some(&folder)).unwrap_err();
    assert!(
        format!("{error:#}").contains("this is a PNG image"),
        "{error:#}"
    );
}
