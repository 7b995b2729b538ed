//! `sgrid build --adaptive` from the command line: bad tolerances and NaN
//! voxels refused by name, the voxel floor by default and `--below-voxels`.

use std::path::PathBuf;
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sgrid-build-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Runs `sgrid` with `args`: success, stdout, stderr.
fn sgrid(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_sgrid"))
        .args(args)
        .output()
        .unwrap();
    let text = |b: Vec<u8>| String::from_utf8(b).unwrap();
    (out.status.success(), text(out.stdout), text(out.stderr))
}

/// A 12 x 10 x 9 f32 raw volume: a ball of 100 in zeros, and a NaN at
/// voxel `nan` if given.
fn raw_volume(name: &str, nan: Option<usize>) -> PathBuf {
    let path = scratch(name);
    let mut bytes = Vec::new();
    for k in 0..9 {
        for j in 0..10 {
            for i in 0..12 {
                let r2 =
                    (i as f32 - 5.5).powi(2) + (j as f32 - 4.5).powi(2) + (k as f32 - 4.0).powi(2);
                let mut v = if r2 < 9.0 { 100.0f32 } else { 0.0 };
                if nan == Some(i + 12 * (j + 10 * k)) {
                    v = f32::NAN;
                }
                bytes.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    std::fs::write(&path, bytes).unwrap();
    path
}

#[test]
fn bad_tolerances_and_nan_voxels_are_refused_by_name() {
    let volume = raw_volume("ball.raw", None);
    let output = scratch("bad.sgrid");
    let (volume, output) = (volume.to_str().unwrap(), output.to_str().unwrap());
    let raw = [
        "build", "--raw", volume, "--dims", "12,10,9", "--type", "f32",
    ];
    for tolerance in ["0", "-1", "NaN", "inf", "--tolerance=-inf", "1e-400"] {
        let flag = match tolerance.starts_with("--") {
            true => vec![tolerance],
            false => vec!["--tolerance", tolerance],
        };
        for adaptive in [true, false] {
            let mut args = raw.to_vec();
            args.extend(&flag);
            args.extend(["-o", output]);
            if adaptive {
                args.push("--adaptive");
            }
            let (ok, _, stderr) = sgrid(&args);
            assert!(!ok, "{tolerance}");
            assert!(
                stderr.contains("--tolerance must be a positive number, got"),
                "{tolerance}: {stderr}"
            );
        }
    }
    let nan = raw_volume("nan.raw", Some(7 + 12 * (3 + 10 * 2)));
    let mut args = raw.to_vec();
    args[2] = nan.to_str().unwrap();
    args.extend(["--adaptive", "--tolerance", "1", "-o", output]);
    let (ok, _, stderr) = sgrid(&args);
    assert!(!ok);
    assert!(
        stderr.contains("voxel 283 is NaN, not a finite number"),
        "{stderr}"
    );
    assert!(!std::path::Path::new(output).exists());
}

#[test]
fn adaptive_volume_builds_stop_at_the_voxel_spacing_unless_told() {
    let volume = raw_volume("ball2.raw", None);
    let volume = volume.to_str().unwrap();
    let (floored, free) = (scratch("floored.sgrid"), scratch("free.sgrid"));
    let build = |output: &PathBuf, extra: &[&str]| {
        let mut args = vec![
            "build",
            "--raw",
            volume,
            "--dims",
            "12,10,9",
            "--type",
            "f32",
            "--basis",
            "linearBoundary",
            "--adaptive",
            "--tolerance",
            "0.5",
            "-o",
        ];
        args.push(output.to_str().unwrap());
        // The same outputs are built again with other flags.
        args.push("--force");
        args.extend(extra);
        let (ok, stdout, stderr) = sgrid(&args);
        assert!(ok, "{stderr}");
        (stdout, stderr)
    };
    // 12, 10 and 9 voxels: level 4 (16 points) in every dimension.
    let (stdout, stderr) = build(&floored, &[]);
    assert!(stdout.contains("adaptive (finest level 4)"), "{stdout}");
    assert!(
        stderr.contains("refined down to the voxel spacing, levels [4, 4, 4]")
            && stderr.contains("--below-voxels refines further"),
        "{stderr}"
    );
    // Not a terminal: no progress bar in the output.
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    let (stdout, stderr) = build(&free, &["--below-voxels"]);
    assert!(!stdout.contains("finest level 4)"), "{stdout}");
    assert!(stderr.is_empty(), "{stderr}");
    let points = |stdout: &str| -> usize {
        let before = stdout.split(" points in ").next().unwrap();
        before.rsplit(' ').next().unwrap().parse().unwrap()
    };
    let floored_points = points(&build(&floored, &[]).0);
    assert!(floored_points < points(&build(&free, &["--below-voxels"]).0));
    // The flag needs --adaptive.
    let (ok, _, stderr) = sgrid(&[
        "build",
        "--function",
        "genz_gaussian",
        "--tolerance",
        "1",
        "--below-voxels",
        "-o",
        free.to_str().unwrap(),
    ]);
    assert!(!ok && stderr.contains("--adaptive"), "{stderr}");
}
