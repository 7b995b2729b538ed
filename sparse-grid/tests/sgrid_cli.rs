//! The `sgrid` binary end to end: a closed pipe ends it quietly, and a
//! gzip NRRD volume goes to a grid file with its world box and back to
//! its voxel errors in two commands.

use sparse_grid::{file, RegularGrid};
use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Command, ExitStatus, Stdio};

fn scratch(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("sgrid-cli-{}-{name}", std::process::id()))
}

/// `sgrid --force ...`: tests write scratch names that an earlier test (or
/// run) may have left; refusing to replace is `hostile_files.rs`'s test.
fn sgrid() -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_sgrid"));
    command.arg("--force");
    command
}

/// Success, or the end by SIGPIPE that `cat` and `ls` have too (shells
/// take it as a pipeline's normal end): the status a closed pipe leaves.
fn quiet(status: ExitStatus) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        if status.signal() == Some(libc::SIGPIPE) {
            return true;
        }
    }
    status.success()
}

/// `sgrid info F | head -1` and `sgrid eval F --points P | head -1`: the
/// reader goes away (before any output, or after the first line of much
/// more than a pipe buffer) and sgrid ends without a word on stderr;
/// before, `println!` panicked with "failed printing to stdout".
#[test]
fn a_closed_pipe_ends_sgrid_quietly() {
    let grid = scratch("pipe.sgrid");
    file::save(
        &RegularGrid::from_function(4, |x| x[0] + x[1] * x[2]).unwrap(),
        &grid,
    )
    .unwrap();
    let points = scratch("pipe-points.csv");
    let lines: String = (0..200_000)
        .map(|n| format!("{},0.5,0.25\n", n as f64 / 200_000.0))
        .collect();
    std::fs::write(&points, lines).unwrap();
    let runs: [&[&str]; 3] = [
        &["info", grid.to_str().unwrap()],
        &[
            "eval",
            grid.to_str().unwrap(),
            "--points",
            points.to_str().unwrap(),
        ],
        &[
            "eval",
            grid.to_str().unwrap(),
            "--points",
            points.to_str().unwrap(),
            "--gradient",
        ],
    ];
    for args in runs {
        for read_first_line in [false, true] {
            let mut child = sgrid()
                .args(args)
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap();
            let stdout = child.stdout.take().unwrap();
            if read_first_line {
                let mut line = String::new();
                BufReader::new(stdout).read_line(&mut line).unwrap();
                assert!(!line.is_empty());
            } else {
                drop(stdout);
            }
            let output = child.wait_with_output().unwrap();
            let stderr = String::from_utf8_lossy(&output.stderr);
            assert!(stderr.is_empty(), "{args:?}: {stderr}");
            assert!(quiet(output.status), "{args:?}: {:?}", output.status);
        }
    }
    std::fs::remove_file(grid).unwrap();
    std::fs::remove_file(points).unwrap();
}

/// A 4 x 2 x 4 gzip NRRD of a trilinear field, spacing (0.5, 2, 1.25),
/// origin (10, 20, 30): `build` without `--basis` takes linearBoundary and
/// records the box [9.75, 11.75] x [19, 23] x [29.375, 34.375]; `info`
/// prints it; `error --volume` finds it exact at level 6 (every voxel
/// centre, 1e-12) and not at level 3.
#[test]
fn a_gzip_volume_is_built_with_its_world_box_and_its_errors_measured() {
    let mut values = Vec::new();
    for k in 0..4 {
        for j in 0..2 {
            for i in 0..4 {
                let (x, y, z) = (i as f64, j as f64, k as f64);
                values.push(100.0 + 3.0 * x - 7.0 * y + 2.0 * z + 5.0 * x * y * z);
            }
        }
    }
    let data: Vec<u8> = values
        .iter()
        .flat_map(|v: &f64| (*v as f32).to_le_bytes())
        .collect();
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    gz.write_all(&data).unwrap();
    let header = "NRRD0005\ntype: float\ndimension: 3\nsizes: 4 2 4\nencoding: gzip\nendian: little\nspacings: 0.5 2 1.25\nspace origin: (10,20,30)\n\n";
    let volume = scratch("volume.nrrd");
    std::fs::write(&volume, [header.as_bytes(), &gz.finish().unwrap()].concat()).unwrap();
    let run = |args: &[&str]| {
        let output = sgrid().args(args).output().unwrap();
        let text = String::from_utf8_lossy(&output.stdout).to_string()
            + &String::from_utf8_lossy(&output.stderr);
        (output.status.success(), text)
    };
    let (v, out6, out3) = (
        volume.to_str().unwrap(),
        scratch("l6.sgrid"),
        scratch("l3.sgrid"),
    );
    for (level, out) in [("6", &out6), ("3", &out3)] {
        let (ok, text) = run(&[
            "build",
            "--volume",
            v,
            "--level",
            level,
            "-o",
            out.to_str().unwrap(),
        ]);
        assert!(ok, "{text}");
        assert!(text.contains("linearBoundary grid"), "{text}");
    }
    let world = file::load_dataset(&out6).unwrap().world.unwrap();
    assert_eq!(world.min, [9.75, 19.0, 29.375]);
    assert_eq!(world.max, [11.75, 23.0, 34.375]);
    let (ok, info) = run(&["info", out6.to_str().unwrap()]);
    assert!(ok, "{info}");
    assert!(
        info.contains("world box  [9.75, 11.75] x [19, 23] x [29.375, 34.375]"),
        "{info}"
    );
    assert!(info.contains("linearBoundary"), "{info}");
    assert!(info.contains("format version 2"), "{info}");
    let max_error = |text: &str| -> f64 {
        let after = text.split("max error ").nth(1).expect("a max error");
        after.split(',').next().unwrap().parse().unwrap()
    };
    let (ok, exact) = run(&["error", out6.to_str().unwrap(), "--volume", v]);
    assert!(ok, "{exact}");
    assert!(exact.contains("at 32 voxel centres"), "{exact}");
    assert!(max_error(&exact) <= 1e-12 * 105.0, "{exact}");
    assert!(exact.contains("PSNR inf dB"), "{exact}");
    let (ok, coarse) = run(&["error", out3.to_str().unwrap(), "--volume", v]);
    assert!(ok, "{coarse}");
    assert!(max_error(&coarse) > 1e-3, "{coarse}");
    // The volume itself handed to `info`: described as a volume.
    let (ok, described) = run(&["info", v]);
    assert!(ok, "{described}");
    assert!(
        described.contains("voxels of") && described.contains("world box"),
        "{described}"
    );
    // `error` needs exactly one reference.
    let (ok, neither) = run(&["error", out6.to_str().unwrap()]);
    assert!(!ok && neither.contains("--function"), "{neither}");
    for path in [volume, out6, out3] {
        std::fs::remove_file(path).unwrap();
    }
}

/// `sgrid upgrade` rewrites a version-1 file (here made from a version-2
/// one: no flags byte, version 1, checksum redone) in version 2, same
/// grid; the world box of a version-2 file is kept.
#[test]
fn upgrade_rewrites_a_version_1_file_in_version_2() {
    let grid = RegularGrid::from_function(3, |x| x[0] * x[1] + x[2]).unwrap();
    let v2 = file::encode(&grid);
    let mut v1 = v2[..24].to_vec();
    v1[8..12].copy_from_slice(&1u32.to_le_bytes());
    v1.extend_from_slice(&v2[25..v2.len() - 4]);
    let checksum = crc32fast::hash(&v1);
    v1.extend_from_slice(&checksum.to_le_bytes());
    let (old, new) = (scratch("old.sgrid"), scratch("new.sgrid"));
    std::fs::write(&old, &v1).unwrap();
    let output = sgrid()
        .args([
            "upgrade",
            old.to_str().unwrap(),
            "-o",
            new.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(output.status.success(), "{output:?}");
    assert!(String::from_utf8_lossy(&output.stdout).contains("in format version 2"));
    assert_eq!(std::fs::read(&new).unwrap(), v2);
    let boxed = file::Dataset {
        grid: grid.into(),
        world: Some(file::WorldBounds {
            min: [0.0, -1.0, 2.0],
            max: [1.0, 1.0, 3.0],
        }),
    };
    file::save_dataset(&boxed, &old).unwrap();
    let output = sgrid()
        .args([
            "upgrade",
            old.to_str().unwrap(),
            "-o",
            new.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(output.status.success(), "{output:?}");
    assert_eq!(file::load_dataset(&new).unwrap().world, boxed.world);
    for path in [old, new] {
        std::fs::remove_file(path).unwrap();
    }
}
