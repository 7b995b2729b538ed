//! Saved views round-trip, unique names never overwrite, and every bad
//! scene file is an error naming the problem.

use super::*;
use protocol::Camera;
use std::time::{Duration, UNIX_EPOCH};

fn view() -> View {
    View {
        camera: Camera {
            eye: [2.1, 1.5, 2.6],
            target: [0.5; 3],
            up: [0.0, 1.0, 0.0],
            vertical_fov_deg: 26.0,
            orthographic_height: None,
        },
        width: 200,
        height: 120,
        pixel_format: Default::default(),
    }
}

fn blobs() -> DataSource {
    DataSource {
        function: Some("blobs".into()),
        level: Some(6),
        ..Default::default()
    }
}

/// A fresh folder for one test.
fn folder(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sparsecast-view-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn timestamps_are_utc_calendar_dates() {
    assert_eq!(utc_timestamp(UNIX_EPOCH), "19700101-000000");
    // 2026-12-16 20:15:30 UTC.
    let then = UNIX_EPOCH + Duration::from_secs(1797452130);
    assert_eq!(utc_timestamp(then), "20261216-201530");
    // A leap day and the last second of a year.
    assert_eq!(
        utc_timestamp(UNIX_EPOCH + Duration::from_secs(951782400)),
        "20000229-000000"
    );
    assert_eq!(
        utc_timestamp(UNIX_EPOCH + Duration::from_secs(1798761599)),
        "20261231-235959"
    );
}

#[test]
fn saved_names_carry_the_data_and_time_and_never_overwrite() {
    let dir = folder("names");
    let then = UNIX_EPOCH + Duration::from_secs(1797452130);
    let first = unique_path(&dir, Some(&blobs()), "png", then).unwrap();
    assert_eq!(
        first.file_name().unwrap(),
        "sparsecast-blobs-20261216-201530.png"
    );
    std::fs::write(&first, b"kept").unwrap();
    let second = unique_path(&dir, Some(&blobs()), "png", then).unwrap();
    let third = unique_path(&dir, Some(&blobs()), "png", then).unwrap();
    assert_eq!(
        second.file_name().unwrap(),
        "sparsecast-blobs-20261216-201530-2.png"
    );
    assert_eq!(
        third.file_name().unwrap(),
        "sparsecast-blobs-20261216-201530-3.png"
    );
    assert_eq!(std::fs::read(&first).unwrap(), b"kept");
    // A grid file's stem, made safe; no data at all.
    let file = DataSource {
        dataset: Some("/data/my head (T1).sgrid".into()),
        ..Default::default()
    };
    let named = unique_path(&dir, Some(&file), "exr", then).unwrap();
    assert_eq!(
        named.file_name().unwrap(),
        "sparsecast-my_head__T1_-20261216-201530.exr"
    );
    let unnamed = unique_path(&dir, None, "toml", then).unwrap();
    assert_eq!(
        unnamed.file_name().unwrap(),
        "sparsecast-view-20261216-201530.toml"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_saved_view_opens_as_the_same_view_and_rendering() {
    let dir = folder("round-trip");
    let path = dir.join("view.toml");
    let mut rendering = Rendering::default();
    rendering.shading.exposure = 3.25;
    rendering.shading.transfer = vec![
        protocol::rendering::ControlPoint {
            value: 0.0,
            color: [0.1, 0.2, 0.3],
            density: 0.0,
        },
        protocol::rendering::ControlPoint {
            value: 1.0,
            color: [1.0, 0.5, 0.0],
            density: 4.0,
        },
    ];
    let world = WorldBox {
        min: [-1.0, 0.0, 0.0],
        max: [1.0, 1.0, 0.5],
    };
    save(&path, &blobs(), Some(world), &view(), &rendering).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("function = \"blobs\""), "{text}");
    let file = read(&path).unwrap();
    assert!(!file.needs_data(), "a saved view gives every field");
    // Opened over another view and rendering: the file's win.
    let mut other = view();
    other.width = 64;
    other.camera.eye = [0.0, 0.0, 5.0];
    let opened = apply(
        &file,
        &dir,
        &other,
        &Rendering::default(),
        (Some(&blobs()), Some(world)),
    )
    .unwrap();
    assert_eq!(opened.change.view, view());
    assert_eq!(opened.change.rendering, Some(rendering));
    assert_eq!(opened.other_data, None);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_view_of_other_data_is_applied_and_says_the_data_stay() {
    let file = parse(b"function = \"marschner_lobb\"\nlevel = 7\n[view]\nwidth = 32\n").unwrap();
    let here = Path::new("/tmp");
    let job = (Some(&blobs()), Some(WorldBox::default()));
    let opened = apply(&file, here, &view(), &Rendering::default(), job).unwrap();
    assert_eq!(opened.change.view.width, 32);
    // What the file leaves out stays as it was.
    assert_eq!(opened.change.view.camera, view().camera);
    let said = opened.other_data.unwrap();
    assert!(
        said.contains("marschner_lobb level 7") && said.contains("blobs level 6"),
        "{said}"
    );
    // A relative grid file is relative to the scene file's folder.
    let file = parse(b"dataset = \"head.sgrid\"\n").unwrap();
    let head = DataSource {
        dataset: Some("/tmp/head.sgrid".into()),
        ..Default::default()
    };
    let same = apply(
        &file,
        here,
        &view(),
        &Rendering::default(),
        (Some(&head), None),
    )
    .unwrap();
    assert_eq!(same.other_data, None);
    // No data named: nothing differs; another box does.
    let boxed = parse(b"[world_box]\nmin = [0.0, 0.0, 0.0]\nmax = [2.0, 1.0, 1.0]\n").unwrap();
    let moved = apply(&boxed, here, &view(), &Rendering::default(), job).unwrap();
    assert!(moved.other_data.unwrap().contains("world box"));
}

/// Every way a file can be wrong gives an error naming it, never a panic.
#[test]
fn hostile_scene_files_are_refused_by_name() {
    let dir = folder("hostile");
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("not-utf8.toml", b"\xff\xfe mode".to_vec(), "not UTF-8"),
        (
            "malformed.toml",
            b"[view\nwidth = ".to_vec(),
            "is not a scene file",
        ),
        (
            "unknown.toml",
            b"colour = 3\n".to_vec(),
            "unknown field `colour`",
        ),
        (
            "unknown-nested.toml",
            b"[shading]\nglow = 1.0\n".to_vec(),
            "unknown field `glow`",
        ),
        (
            "wrong-type.toml",
            b"[view]\nwidth = \"wide\"\n".to_vec(),
            "width",
        ),
        (
            "negative-size.toml",
            b"[view]\nwidth = -3\n".to_vec(),
            "width",
        ),
    ];
    for (name, bytes, needle) in cases {
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        let error = read(&path).unwrap_err().to_string();
        assert!(
            error.contains(needle) && error.contains(name),
            "{name}: {error}"
        );
    }
    // A huge file is refused before it is read whole.
    let huge = dir.join("huge.toml");
    let file = std::fs::File::create(&huge).unwrap();
    file.set_len(1 << 40).unwrap(); // sparse: a terabyte of nothing
    let error = read(&huge).unwrap_err().to_string();
    assert!(error.contains("larger than 1048576 bytes"), "{error}");
    let error = read(&dir.join("absent.toml")).unwrap_err().to_string();
    assert!(
        error.contains("cannot read") && error.contains("absent.toml"),
        "{error}"
    );
    std::fs::remove_dir_all(&dir).unwrap();

    // Files that parse, with values no rank can render: refused by field.
    let job = (Some(&blobs()), None);
    let unrenderable = [
        ("[view]\nwidth = 0\n", "view: image size 0x120 is empty"),
        ("[view]\nheight = 100000\n", "exceeds the limit"),
        (
            "[view.camera]\neye = [nan, 0.0, 1.0]\ntarget = [0.5, 0.5, 0.5]\nup = [0.0, 1.0, 0.0]\nvertical_fov_deg = 26.0\n",
            "non-finite",
        ),
        (
            "[view.camera]\neye = [0.5, 0.5, 0.5]\ntarget = [0.5, 0.5, 0.5]\nup = [0.0, 1.0, 0.0]\nvertical_fov_deg = 26.0\n",
            "nowhere",
        ),
        (
            "[view.camera]\neye = [2.0, 0.5, 0.5]\ntarget = [0.5, 0.5, 0.5]\nup = [0.0, 1.0, 0.0]\nvertical_fov_deg = inf\n",
            "field of view",
        ),
        ("[shading]\nexposure = nan\n", "exposure"),
        ("[shading]\nstep = inf\n", "step"),
        ("[shading]\nstep = 0.0\n", "step"),
        ("[shading]\nsaturation = 2.0\n", "saturation"),
        ("tolerance = -1.0\n", "tolerance"),
        ("display_tolerance = inf\n", "display_tolerance"),
        ("[shading]\nbackground = [0.0, 2.0, 0.0]\n", "background"),
        ("[shading]\nmode = \"volume\"\ntransfer = []\n", "transfer is empty"),
        (
            "[world_box]\nmin = [0.0, 0.0, 0.0]\nmax = [1.0, -inf, 1.0]\n",
            "world_box",
        ),
    ];
    for (text, needle) in unrenderable {
        let parsed = parse(text.as_bytes());
        let error = parsed
            .and_then(|file| {
                apply(&file, Path::new("/"), &view(), &Rendering::default(), job).map(|_| ())
            })
            .unwrap_err();
        assert!(error.contains(needle), "{text:?}: {error}");
    }
}
