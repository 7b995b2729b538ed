//! `viewer --open DATA` as a new user runs it: each kind of data to a
//! complete frame, with no scene file, through the real programs (sgrid
//! prepare, render-node check, mpirun with the relay and render ranks, the
//! headless viewer); the job ends with the viewer and leaves no process.

use sparsecast_tests::{
    bin, blobs_grid, five_dimensional_grid, read_png, sgrid, stdout_of, Image, Scratch,
};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// `viewer --open DATA... EXTRA --headless -o out.png` with its own cache,
/// in its own process group, bounded by `timeout -k`: the output, the
/// frame, and whether any process of the group outlived the viewer.
fn open(scratch: &Scratch, data: &[&Path], extra: &[&str]) -> (Output, Option<Image>) {
    let _alone = sparsecast_tests::one_job_at_a_time();
    let png = scratch.path("open.png");
    let _ = std::fs::remove_file(&png);
    let mut command = Command::new("timeout");
    command
        .args(["-k", "5", "240"])
        .arg(bin("viewer"))
        .arg("--open")
        .args(data)
        .args(extra)
        .args(["--headless", "--timeout", "200", "-o"])
        .arg(&png)
        .env("XDG_CACHE_HOME", scratch.path("cache"))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .process_group(0);
    let child = command.spawn().expect("starting the viewer");
    let group = child.id();
    let output = child.wait_with_output().unwrap();
    // The viewer ended its job: nothing of its process group is left.
    let left = Command::new("kill")
        .args(["-0", "--", &format!("-{group}")])
        .stderr(Stdio::null())
        .status()
        .unwrap()
        .success();
    if left {
        let _ = Command::new("kill")
            .args(["-KILL", "--", &format!("-{group}")])
            .status();
    }
    assert!(!left, "processes of the viewer's job outlived it");
    (output, read_png(&png).ok())
}

/// A complete frame that shows something: neither empty nor one flat
/// colour, as a first look at unknown data must be.
fn assert_shows_the_data(output: &Output, image: Option<Image>) -> Image {
    let stderr = String::from_utf8_lossy(&output.stderr);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("frame complete"), "{stdout}");
    let image = image.expect("the frame was written");
    let grey: Vec<u32> = image
        .rgba
        .chunks(4)
        .map(|p| (p[0] as u32 + p[1] as u32 + p[2] as u32) / 3)
        .collect();
    let lit = grey.iter().filter(|&&g| g > 8).count() as f64 / grey.len() as f64;
    assert!((0.05..0.95).contains(&lit), "{lit} of the pixels are lit");
    let distinct: std::collections::BTreeSet<u32> = grey.iter().copied().collect();
    assert!(distinct.len() > 20, "{} grey levels", distinct.len());
    image
}

/// A smooth volume with values in [100, 300]: a bright ball off centre on
/// a ramp, x fastest, as u16.
fn volume_samples(dims: [usize; 3]) -> Vec<u16> {
    let mut samples = Vec::with_capacity(dims.iter().product());
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let c = [(i, 0), (j, 1), (k, 2)].map(|(n, a)| (n as f64 + 0.5) / dims[a] as f64);
                let r2 = (c[0] - 0.4).powi(2) + (c[1] - 0.55).powi(2) + (c[2] - 0.5).powi(2);
                let value = 100.0 + 60.0 * c[0] + 140.0 * (-r2 / 0.03).exp();
                samples.push(value.round() as u16);
            }
        }
    }
    samples
}

fn write_nrrd(path: &Path, dims: [usize; 3], spacing: [f64; 3], gzip: bool) {
    let samples = volume_samples(dims);
    let bytes: Vec<u8> = samples.iter().flat_map(|v| v.to_le_bytes()).collect();
    let header = format!(
        "NRRD0004\n# made by sparsecast's tests\ntype: uint16\ndimension: 3\nsizes: {} {} {}\nspacing: {} {} {}\nendian: little\nencoding: {}\n\n",
        dims[0], dims[1], dims[2], spacing[0], spacing[1], spacing[2],
        if gzip { "gzip" } else { "raw" }
    );
    let mut file = header.into_bytes();
    if gzip {
        let mut gz = Command::new("gzip")
            .arg("-c")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .expect("gzip");
        std::io::Write::write_all(gz.stdin.as_mut().unwrap(), &bytes).unwrap();
        drop(gz.stdin.take());
        file.extend(gz.wait_with_output().unwrap().stdout);
    } else {
        file.extend(bytes);
    }
    std::fs::write(path, file).unwrap();
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../sparse-grid/tests/fixtures")
        .join(name)
}

#[test]
fn a_grid_file_opens_to_a_complete_frame() {
    let scratch = Scratch::new();
    let grid = sparsecast_tests::genz_gaussian_grid(&scratch, 6);
    let (output, image) = open(&scratch, &[&grid], &[]);
    assert_shows_the_data(&output, image);
}

#[test]
fn a_five_dimensional_grid_file_opens_to_its_first_three_axes() {
    let scratch = Scratch::new();
    let grid = five_dimensional_grid(&scratch, 4);
    let (output, image) = open(&scratch, &[&grid], &[]);
    assert_shows_the_data(&output, image);
}

#[test]
fn an_sgpp_pair_opens_to_a_complete_frame() {
    let scratch = Scratch::new();
    let (grid, alpha) = (
        fixture("adaptive-linearBoundary.grid"),
        fixture("adaptive-linearBoundary.alpha"),
    );
    let (output, image) = open(&scratch, &[&grid, &alpha], &["--ranks", "3"]);
    assert_shows_the_data(&output, image);
    // Without its coefficients, the grid file is named and what to add.
    let (output, _) = open(&scratch, &[&grid], &[]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(stderr.contains("coefficient file"), "{stderr}");
}

/// Every `.sgrid` file under `folder`, at any depth.
fn grid_files(folder: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(folder) else {
        return Vec::new();
    };
    entries
        .flatten()
        .flat_map(|entry| {
            let path = entry.path();
            match path.is_dir() {
                true => grid_files(&path),
                false => Vec::from_iter(
                    path.extension()
                        .is_some_and(|e| e == "sgrid")
                        .then_some(path),
                ),
            }
        })
        .collect()
}

/// An NRRD opens as its voxels, passed straight to the ranks: no `sgrid
/// prepare`, no grid file anywhere. The scene a "Save view" of it writes
/// (the dataset as the ranks report it, absolute) renders offline.
#[test]
fn an_nrrd_volume_opens_as_its_voxels_with_no_grid_file_made() {
    let scratch = Scratch::new();
    let nrrd = scratch.path("ball.nrrd");
    write_nrrd(&nrrd, [24, 20, 12], [1.0, 1.0, 2.5], false);
    let (output, image) = open(&scratch, &[&nrrd], &[]);
    assert_shows_the_data(&output, image);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!stderr.contains("sgrid prepare"), "{stderr}");
    assert_eq!(grid_files(&scratch.path("")), Vec::<PathBuf>::new());
    let data = protocol::scene_file::DataSource {
        dataset: Some(std::path::absolute(&nrrd).unwrap()),
        ..Default::default()
    };
    let view = protocol::View {
        camera: protocol::Camera {
            eye: [60.0, 50.0, 40.0],
            target: [12.0, 10.0, 15.0],
            up: [0.0, 0.0, 1.0],
            vertical_fov_deg: 30.0,
            orthographic_height: None,
        },
        width: 48,
        height: 40,
        pixel_format: Default::default(),
    };
    let text =
        viewer::view_file::scene_text(&data, None, &view, &protocol::Rendering::default()).unwrap();
    let saved = scratch.path("saved.toml");
    std::fs::write(&saved, text).unwrap();
    let png = scratch.path("saved.png");
    let rendered = Command::new("timeout")
        .args(["-k", "5", "60"])
        .arg(bin("render-node"))
        .args(["render", "--force", "--scene"])
        .arg(&saved)
        .arg("-o")
        .arg(&png)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&rendered.stdout);
    assert!(
        rendered.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&rendered.stderr)
    );
    assert!(stdout.contains("voxel walk"), "{stdout}");
    assert_eq!(read_png(&png).unwrap().width, 48);
}

/// A NIfTI volume (.nii.gz, x flipped in its sform: LAS) opens as its
/// voxels, like an NRRD, with no grid file made.
#[test]
fn a_nifti_volume_opens_as_its_voxels_with_no_grid_file_made() {
    let scratch = Scratch::new();
    let dims = [24, 20, 12];
    let data: Vec<u8> = volume_samples(dims)
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let sform = [
        [-1.0, 0.0, 0.0, 23.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 2.5, 0.0],
    ];
    let nifti = sparsecast_tests::nifti1([24, 20, 12], 512, 16, sform, &data);
    let path = scratch.path("ball.nii.gz");
    let mut encoder = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    std::io::Write::write_all(&mut encoder, &nifti).unwrap();
    std::fs::write(&path, encoder.finish().unwrap()).unwrap();
    let (output, image) = open(&scratch, &[&path], &[]);
    assert_shows_the_data(&output, image);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!stderr.contains("sgrid prepare"), "{stderr}");
    assert_eq!(grid_files(&scratch.path("")), Vec::<PathBuf>::new());
}

#[test]
fn an_anisotropic_nrrd_volume_as_a_sparse_grid_opens_in_its_shape_and_a_second_open_converts_nothing(
) {
    let scratch = Scratch::new();
    let nrrd = scratch.path("ball.nrrd");
    write_nrrd(&nrrd, [24, 20, 12], [1.0, 1.0, 2.5], false);
    let (output, image) = open(&scratch, &[&nrrd], &["--as-sparse-grid"]);
    assert_shows_the_data(&output, image);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("sgrid prepare: sgrid build"), "{stderr}");
    // The second open finds the converted grid in the cache.
    let (output, image) = open(&scratch, &[&nrrd], &["--as-sparse-grid"]);
    assert_shows_the_data(&output, image);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!stderr.contains("sgrid prepare: sgrid build"), "{stderr}");
}

#[test]
fn a_raw_volume_opens_with_its_dims_and_type() {
    let scratch = Scratch::new();
    let raw = scratch.path("ball.raw");
    let dims = [16, 16, 16];
    let bytes: Vec<u8> = volume_samples(dims)
        .iter()
        .flat_map(|v| v.to_be_bytes())
        .collect();
    std::fs::write(&raw, bytes).unwrap();
    let flags = ["--dims", "16,16,16", "--type", "u16", "--big-endian"];
    let (output, image) = open(&scratch, &[&raw], &flags);
    assert_shows_the_data(&output, image);
    // Without them, sgrid says what the file is not and what to give,
    // once, and the viewer adds no "sgrid failed" line of its own.
    let (output, _) = open(&scratch, &[&raw], &[]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(stderr.matches("--dims and --type").count(), 1, "{stderr}");
    assert!(!stderr.contains("failed ("), "{stderr}");
    assert_eq!(output.status.code(), Some(1), "{stderr}");
}

/// An output the viewer cannot write is refused before anything starts,
/// not after the frame has rendered.
#[test]
fn an_unwritable_output_is_refused_before_the_job_starts() {
    let scratch = Scratch::new();
    let grid = blobs_grid(&scratch, "g.sgrid", 4);
    let started = std::time::Instant::now();
    let output = Command::new("timeout")
        .args(["-k", "5", "60"])
        .arg(bin("viewer"))
        .arg("--open")
        .arg(&grid)
        .args(["--headless", "-o"])
        .arg(scratch.path("frame.jpg"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(
        stderr.contains("frame.jpg: the viewer writes .png or .exr files"),
        "{stderr}"
    );
    assert!(!stderr.contains("sgrid prepare"), "{stderr}");
    assert!(started.elapsed() < std::time::Duration::from_secs(5));
    // The window refuses -o (it saves with --screenshot-when-done).
    let output = Command::new(bin("viewer"))
        .args(["--connect", "127.0.0.1:9", "--token", "t", "-o", "x.png"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&output.stderr).contains("add --headless"));
}

/// The world box `render-node check --dataset` makes of a prepared file.
fn checked_world_box(scratch: &Scratch, data: &[&Path]) -> String {
    let mut args: Vec<String> = vec!["prepare".into()];
    args.extend(data.iter().map(|p| p.display().to_string()));
    args.extend([
        "--cache".into(),
        scratch.path("cache").display().to_string(),
    ]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let prepared = sgrid(&args);
    let grid = prepared.lines().last().unwrap().trim().to_string();
    let text = stdout_of(Command::new(bin("render-node")).args(["check", "--dataset", &grid]));
    text.split("world box ")
        .nth(1)
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .to_string()
}

#[test]
fn a_gzip_nrrd_with_anisotropic_spacing_opens_in_its_shape() {
    let scratch = Scratch::new();
    let nrrd = scratch.path("ball-gz.nrrd");
    write_nrrd(&nrrd, [24, 20, 12], [1.0, 1.0, 2.5], true);
    let (output, image) = open(&scratch, &[&nrrd], &[]);
    assert_shows_the_data(&output, image);
    // Cells of 1 x 1 x 2.5: a box of 24 x 20 x 30 world units.
    assert_eq!(
        checked_world_box(&scratch, &[&nrrd]),
        "[0.0, 0.0, 0.0] to [24.0, 20.0, 30.0]"
    );
}

#[test]
fn tasmanian_ascii_and_binary_files_open_on_their_domain() {
    let scratch = Scratch::new();
    for name in ["tasmanian-boundary-d2.txt", "tasmanian-zero-d4.bin"] {
        let (output, image) = open(&scratch, &[&fixture(name)], &[]);
        assert_shows_the_data(&output, image);
    }
    // The shifted domain of boundary-d2 is the world box.
    let world = checked_world_box(&scratch, &[&fixture("tasmanian-boundary-d2.txt")]);
    assert_ne!(world, "[0.0, 0.0, 0.0] to [1.0, 1.0, 1.0]", "{world}");
}
