//! `sgrid` with grids of 2 and 4 to 10 dimensions, the real binary end to
//! end: build, info, eval and reduce, and every bad input refused by name.

use sparse_grid::file;
use sparse_grid::nd::{Axis, Reduction};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn scratch(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("sgrid-nd-{}-{name}", std::process::id()))
}

/// `sgrid ARGS --force`: outputs are written again with other settings.
fn sgrid(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sgrid"))
        .args(args)
        .arg("--force")
        .output()
        .unwrap()
}

/// Standard output of a run that must succeed.
fn ok(args: &[&str]) -> String {
    let out = sgrid(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{args:?}: {stderr}");
    String::from_utf8(out.stdout).unwrap()
}

/// Standard error of a run that must fail.
fn refused(args: &[&str]) -> String {
    let out = sgrid(args);
    assert!(!out.status.success(), "{args:?} succeeded");
    String::from_utf8(out.stderr).unwrap()
}

fn eval(file: &Path, input: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_sgrid"))
        .args(["eval", file.to_str().unwrap(), "--points", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

fn s(path: &Path) -> &str {
    path.to_str().unwrap()
}

#[test]
fn a_4d_and_a_6d_grid_are_built_described_evaluated_and_reduced() {
    let four = scratch("four.sgrid");
    let said = ok(&[
        "build",
        "--function",
        "moving_gaussian",
        "--dim",
        "4",
        "--level",
        "5",
        "-o",
        s(&four),
    ]);
    assert!(
        said.contains("level-5 regular 4-dimensional linear grid: 769 points"),
        "{said}"
    );
    let info = ok(&["info", s(&four)]);
    for line in [
        "dimension  4",
        "format version 3",
        "finest     [5, 5, 5, 5] per axis",
        "points     769",
    ] {
        assert!(info.contains(line), "{line}: {info}");
    }
    let six = scratch("six.sgrid");
    let said = ok(&[
        "build",
        "--function",
        "genz_gaussian",
        "--dim",
        "6",
        "--tolerance",
        "1e-2",
        "--adaptive",
        "--max-points",
        "20000",
        "--basis",
        "modlinear",
        "-o",
        s(&six),
    ]);
    assert!(said.contains("adaptive (finest level"), "{said}");
    let info = ok(&["info", s(&six)]);
    assert!(
        info.contains("dimension  6") && info.contains("adaptive, a point set"),
        "{info}"
    );

    // eval: d columns, the library's values to the last digit.
    let grid = file::load_nd(&six).unwrap();
    let points = [
        [0.5, 0.4, 0.3, 0.2, 0.1, 0.9],
        [0.0, 1.0, 0.25, 0.75, 0.5, 0.5],
    ];
    let input: String = points
        .iter()
        .map(|p| p.map(|c| c.to_string()).join(",") + "\n")
        .collect();
    let out = eval(&six, &input);
    assert!(out.status.success());
    let values: Vec<f64> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| l.parse().unwrap())
        .collect();
    for (x, v) in points.iter().zip(&values) {
        let expected = grid.evaluate(x).unwrap();
        assert!(
            (v - expected).abs() <= 1e-15 * expected.abs().max(1e-300),
            "{v} {expected}"
        );
    }
    let out = eval(&six, "0.5,0.5,0.5\n");
    let said = String::from_utf8(out.stderr).unwrap();
    assert!(
        said.contains("line 1: expected 6 coordinates for a 6-dimensional grid, got 3"),
        "{said}"
    );
    let said = refused(&["eval", s(&six), "--points", "-", "--gradient"]);
    assert!(said.contains("--gradient is for 3D grids"), "{said}");

    // reduce: a slice and a marginal, to version-2 3D files whose values
    // are the reductions the library makes.
    let reduced = scratch("reduced.sgrid");
    for (axes, reduction) in [
        (
            "x,y,z,0.5",
            vec![Axis::X, Axis::Y, Axis::Z, Axis::Slice(0.5)],
        ),
        (
            "marginal,z,y,x",
            vec![Axis::Marginal, Axis::Z, Axis::Y, Axis::X],
        ),
    ] {
        let said = ok(&["reduce", s(&four), "--axes", axes, "-o", s(&reduced)]);
        assert!(
            said.contains("reduced to the 3D level-5 regular grid"),
            "{said}"
        );
        let bytes = std::fs::read(&reduced).unwrap();
        assert_eq!(bytes[8..12], 2u32.to_le_bytes());
        let drawn = file::load_any(&reduced).unwrap();
        let expected = file::load_nd(&four)
            .unwrap()
            .reduce(&Reduction::new(reduction).unwrap())
            .unwrap();
        for x in [[0.2, 0.4, 0.6], [0.5, 0.5, 0.5]] {
            assert_eq!(drawn.evaluate(x), expected.evaluate(x));
        }
    }
    let said = ok(&[
        "reduce",
        s(&six),
        "--axes",
        "0.25,x,marginal,y,z,1",
        "-o",
        s(&reduced),
    ]);
    assert!(said.contains("6-dimensional"), "{said}");
    assert!(ok(&["info", s(&reduced)]).contains("dimension  3"));

    // The 3D tools refuse a d-dimensional file by name.
    let said = refused(&["error", s(&four), "--function", "genz_gaussian"]);
    assert!(
        said.contains("4-dimensional grid: choose three volume axes"),
        "{said}"
    );
    for path in [four, six, reduced] {
        std::fs::remove_file(path).unwrap();
    }
}

#[test]
fn bad_reductions_are_refused_by_name() {
    let four = scratch("bad-four.sgrid");
    ok(&[
        "build",
        "--function",
        "genz_gaussian",
        "--dim",
        "4",
        "--level",
        "3",
        "-o",
        s(&four),
    ]);
    let out = scratch("bad-out.sgrid");
    for (axes, expected) in [
        ("x,x,z,0.5", "axes 0 and 1 are both the volume's x axis"),
        ("x,y,z,1.5", "axis 3 is fixed at 1.5, outside [0, 1]"),
        ("x,y,z,-0.5", "axis 3 is fixed at -0.5, outside [0, 1]"),
        (
            "x,y,z,nan",
            "axis 3 is fixed at NaN, not a number in [0, 1]",
        ),
        ("x,y,z", "the reduction names 3 axes but the grid has 4"),
        (
            "x,y,z,0.5,0.5",
            "the reduction names 5 axes but the grid has 4",
        ),
        ("x,y,0.5,0.5", "no volume z axis"),
        (
            "x,y,z,0,0,0,0,0,0,0,0",
            "--axes has 11 entries, but grids have at most 10 dimensions",
        ),
        (
            "x,y,z,w",
            "--axes entry 3 (\"w\") is not x, y, z, marginal or a number in [0, 1]",
        ),
    ] {
        let said = refused(&["reduce", s(&four), "--axes", axes, "-o", s(&out)]);
        assert!(said.contains(expected), "{axes}: {said}");
    }
    assert!(!out.exists());
    std::fs::remove_file(four).unwrap();
}

#[test]
fn bad_nd_builds_are_refused_by_name() {
    let out = scratch("never.sgrid");
    let build = |extra: &[&str]| {
        let mut args = vec!["build", "-o", s(&out)];
        args.extend_from_slice(extra);
        refused(&args)
    };
    let said = build(&[
        "--function",
        "moving_gaussian",
        "--dim",
        "2",
        "--level",
        "3",
    ]);
    assert!(
        said.contains("function moving_gaussian needs at least 4 dimensions"),
        "{said}"
    );
    assert!(said.contains("genz_gaussian"), "{said}");
    for dim in ["0", "1", "11"] {
        let said = build(&["--function", "genz_gaussian", "--dim", dim, "--level", "3"]);
        assert!(
            said.contains(&format!("dimension {dim} is not supported")),
            "{said}"
        );
    }
    let said = build(&["--function", "blobs", "--dim", "5", "--level", "3"]);
    assert!(
        said.contains("unknown function \"blobs\"") && said.contains("moving_gaussian"),
        "{said}"
    );
    let said = build(&[
        "--function",
        "genz_gaussian",
        "--dim",
        "4",
        "--tolerance",
        "0.1",
    ]);
    assert!(said.contains("--tolerance needs --adaptive"), "{said}");
    let said = build(&["--volume", "v.nrrd", "--dim", "4", "--level", "3"]);
    assert!(said.contains("volumes are 3D"), "{said}");
    let said = build(&[
        "--function",
        "genz_gaussian",
        "--dim",
        "10",
        "--level",
        "20",
    ]);
    assert!(said.contains("more than the"), "{said}");
    assert!(!out.exists());
    // --dim 3 is today's build: the 3D function names.
    let said = build(&[
        "--function",
        "moving_gaussian",
        "--dim",
        "3",
        "--level",
        "3",
    ]);
    assert!(said.contains("the built-in ones are"), "{said}");
}

#[test]
fn a_5d_grid_goes_to_sgpp_text_and_back_unchanged() {
    let dir = scratch("sgpp");
    std::fs::create_dir_all(&dir).unwrap();
    let (grid, text, alpha, back) = (
        dir.join("five.sgrid"),
        dir.join("five.grid"),
        dir.join("five.alpha"),
        dir.join("back.sgrid"),
    );
    let regular = ["--level", "3"];
    let adaptive = ["--adaptive", "--tolerance", "1e-2", "--max-points", "3000"];
    for extra in [&regular[..], &adaptive[..]] {
        let mut args = vec!["build", "--function", "genz_gaussian", "--dim", "5"];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["--basis", "modlinear", "-o", s(&grid)]);
        ok(&args);
        ok(&["export-sgpp", s(&grid), s(&text), s(&alpha)]);
        let said = ok(&["import-sgpp", s(&text), s(&alpha), "-o", s(&back)]);
        assert!(said.contains("SG++ 5-dimensional modlinear grid"), "{said}");
        let (a, b) = (file::load_nd(&grid).unwrap(), file::load_nd(&back).unwrap());
        assert_eq!(a.points(), b.points());
        let same = a
            .coefficients()
            .iter()
            .zip(b.coefficients())
            .all(|(x, y)| x.to_bits() == y.to_bits());
        assert!(same, "surpluses changed on the way through SG++'s text");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
