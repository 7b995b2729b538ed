//! The `sgrid` tool as a user runs it: SG++ files in and out, values out,
//! volumes in, damaged input refused with the file and the problem named.

use sparsecast_tests::{bin, Scratch};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// `sgrid ARGS --force`: these tests write outputs again on purpose (with
/// other settings); refusing to replace one is `hostile_files.rs`'s test.
fn sgrid(args: &[&Path]) -> Output {
    Command::new("timeout")
        .args(["-k", "5", "60"])
        .arg(bin("sgrid"))
        .args(args)
        .arg("--force")
        .output()
        .expect("running sgrid")
}

fn p(text: &str) -> &Path {
    Path::new(text)
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../sparse-grid/tests/fixtures")
        .join(name)
}

fn text(output: &Output) -> String {
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    String::from_utf8_lossy(&output.stdout).into_owned()
}

fn failure(output: &Output) -> String {
    assert_eq!(output.status.code(), Some(1));
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// Exported to SG++ text and imported again, a grid file is the same bytes.
fn assert_round_trip(scratch: &Scratch, native: &Path) {
    let (out_grid, out_alpha) = (scratch.path("out.grid"), scratch.path("out.alpha"));
    text(&sgrid(&[p("export-sgpp"), native, &out_grid, &out_alpha]));
    let again = scratch.path("again.sgrid");
    text(&sgrid(&[
        p("import-sgpp"),
        &out_grid,
        &out_alpha,
        p("-o"),
        &again,
    ]));
    assert_eq!(
        std::fs::read(&again).unwrap(),
        std::fs::read(native).unwrap()
    );
}

#[test]
fn sgpp_files_go_in_and_come_out_with_sgpps_values() {
    let scratch = Scratch::new();
    let (grid, alpha) = (fixture("linear-l4.grid"), fixture("linear-l4.alpha"));
    let native = scratch.path("l4.sgrid");
    text(&sgrid(&[p("import-sgpp"), &grid, &alpha, p("-o"), &native]));
    assert!(text(&sgrid(&[p("info"), &native])).contains("points     111"));

    // SG++'s own values, from linear-l4.evals: `x y z value` per line.
    let evals = std::fs::read_to_string(fixture("linear-l4.evals")).unwrap();
    let points = scratch.path("points.csv");
    let csv: String = evals
        .lines()
        .map(|line| {
            line.split_whitespace()
                .take(3)
                .collect::<Vec<_>>()
                .join(",")
                + "\n"
        })
        .collect();
    std::fs::write(&points, csv).unwrap();
    let values = text(&sgrid(&[p("eval"), &native, p("--points"), &points]));
    assert_eq!(values.lines().count(), evals.lines().count());
    for (ours, line) in values.lines().zip(evals.lines()) {
        let sgpp: f64 = line.split_whitespace().nth(3).unwrap().parse().unwrap();
        let ours: f64 = ours.parse().unwrap();
        let scale = sgpp.abs().max(1.0);
        assert!(
            (ours - sgpp).abs() <= 1e-13 * scale,
            "{ours} against SG++ {sgpp}"
        );
    }

    assert_round_trip(&scratch, &native);
    let again = scratch.path("again.sgrid");

    let swapped = failure(&sgrid(&[p("import-sgpp"), &alpha, &grid, p("-o"), &again]));
    assert!(swapped.contains("linear-l4.alpha") && swapped.contains("grid file first"));
    std::fs::write(&points, "0.5,0.5,0.5\n2,0,0\n").unwrap();
    let outside = failure(&sgrid(&[p("eval"), &native, p("--points"), &points]));
    assert!(
        outside.contains("line 2") && outside.contains("outside the unit cube"),
        "{outside}"
    );
}

/// A uniform volume becomes a grid: an NRRD of a linear ramp in x, which the
/// trilinear resampling and the piecewise-linear basis both reproduce at the
/// centre (away from the faces, where the interior basis is 0).
#[test]
fn an_nrrd_volume_is_resampled_onto_a_grid() {
    let scratch = Scratch::new();
    let n = 8usize;
    let header =
        "NRRD0004\ntype: double\ndimension: 3\nsizes: 8 8 8\nencoding: raw\nendian: little\n\n";
    let mut bytes = header.as_bytes().to_vec();
    for v in 0..n * n * n {
        let i = v % n;
        bytes.extend_from_slice(&((i as f64 + 0.5) / n as f64).to_le_bytes());
    }
    let volume = scratch.path("ramp.nrrd");
    std::fs::write(&volume, bytes).unwrap();
    let grid = scratch.path("ramp.sgrid");
    let build = [
        p("build"),
        p("--volume"),
        &volume,
        p("--level"),
        p("5"),
        p("-o"),
        &grid,
    ];
    assert!(text(&sgrid(&build)).contains("[8, 8, 8] voxels"));
    let centre = scratch.path("centre.csv");
    std::fs::write(&centre, "0.5,0.5,0.5\n").unwrap();
    let value: f64 = text(&sgrid(&[p("eval"), &grid, p("--points"), &centre]))
        .trim()
        .parse()
        .unwrap();
    assert!((value - 0.5).abs() < 1e-12, "{value}");
    let error = text(&sgrid(&[
        p("error"),
        &grid,
        p("--function"),
        p("gaussian"),
        p("--samples"),
        p("1000"),
    ]));
    assert!(
        error.contains("max error") && error.contains("1000 random points"),
        "{error}"
    );
    std::fs::write(&volume, b"NRRD0004\ntype: double\n").unwrap();
    assert!(failure(&sgrid(&build)).contains("ramp.nrrd"));
}

/// `--tolerance` picks the coarsest level whose finest surpluses are below
/// it, and says so when no level up to `--max-level` gets there.
#[test]
fn a_tolerance_chooses_the_level_or_names_the_shortfall() {
    let scratch = Scratch::new();
    let grid = scratch.path("blobs.sgrid");
    let built = text(&sgrid(&[
        p("build"),
        p("--function"),
        p("blobs"),
        p("--tolerance"),
        p("1e-2"),
        p("-o"),
        &grid,
    ]));
    let level: u32 = built
        .split("level-")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let info = text(&sgrid(&[p("info"), &grid]));
    // The finest row of the per-level statistics is within the tolerance.
    let finest = info.lines().last().unwrap();
    let largest: f64 = finest.split_whitespace().nth(2).unwrap().parse().unwrap();
    assert!(
        largest <= 1e-2 && (3..=14).contains(&level),
        "{built}\n{info}"
    );
    let short = failure(&sgrid(&[
        p("build"),
        p("--function"),
        p("genz_discontinuous"),
        p("--tolerance"),
        p("1e-3"),
        p("--max-level"),
        p("6"),
        p("-o"),
        &grid,
    ]));
    assert!(
        short.contains("no level up to 6 reaches --tolerance"),
        "{short}"
    );
}

/// SG++'s adaptive grids of every basis come in as adaptive files, evaluate
/// to SG++'s values at the hard points, and go out as SG++ text again, bit
/// for bit; `build --adaptive` refines to a tolerance and `info` and
/// `error` describe what it made.
#[test]
fn adaptive_grids_of_every_basis_go_in_and_out() {
    let scratch = Scratch::new();
    let hard = std::fs::read_to_string(fixture("adaptive-hard-points.csv")).unwrap();
    for basis in ["linear", "linearBoundary", "modlinear"] {
        let (grid, alpha) = (
            fixture(&format!("adaptive-{basis}.grid")),
            fixture(&format!("adaptive-{basis}.alpha")),
        );
        let native = scratch.path(&format!("{basis}.sgrid"));
        let said = text(&sgrid(&[p("import-sgpp"), &grid, &alpha, p("-o"), &native]));
        assert!(
            said.contains(&format!("SG++ {basis} grid, adaptive")),
            "{said}"
        );
        let info = text(&sgrid(&[p("info"), &native]));
        assert!(
            info.contains("storage    adaptive") && info.contains(&format!("basis      {basis} ")),
            "{info}"
        );
        let cases: Vec<(&str, f64)> = hard
            .lines()
            .filter(|l| l.starts_with(&format!("{basis},genz_continuous,")))
            .map(|l| {
                let (point, value) = l.splitn(3, ',').nth(2).unwrap().rsplit_once(',').unwrap();
                (point, value.parse().unwrap())
            })
            .collect();
        assert_eq!(cases.len(), 16);
        let points = scratch.path("hard.csv");
        std::fs::write(
            &points,
            cases
                .iter()
                .map(|c| format!("{}\n", c.0))
                .collect::<String>(),
        )
        .unwrap();
        let values = text(&sgrid(&[p("eval"), &native, p("--points"), &points]));
        for (ours, (x, sgpp)) in values.lines().zip(&cases) {
            let ours: f64 = ours.parse().unwrap();
            assert!(
                (ours - sgpp).abs() <= 1e-12,
                "{basis} at {x}: {ours} against SG++ {sgpp}"
            );
        }
        assert_round_trip(&scratch, &native);
    }
    let built = scratch.path("built.sgrid");
    let said = text(&sgrid(&[
        p("build"),
        p("--function"),
        p("genz_continuous"),
        p("--basis"),
        p("linearBoundary"),
        p("--tolerance"),
        p("1e-3"),
        p("--adaptive"),
        p("--min-level"),
        p("2"),
        p("-o"),
        &built,
    ]));
    assert!(
        said.contains("adaptive (finest level 11) linearBoundary grid: 7476 points"),
        "{said}"
    );
    let error = text(&sgrid(&[
        p("error"),
        &built,
        p("--function"),
        p("genz_continuous"),
    ]));
    let max: f64 = error
        .split("max error ")
        .nth(1)
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(max < 3e-3, "{error}");
    // A command-line mistake: clap's exit code 2, the value named.
    let unknown = sgrid(&[
        p("build"),
        p("--function"),
        p("blobs"),
        p("--basis"),
        p("poly"),
        p("--level"),
        p("3"),
        p("-o"),
        &built,
    ]);
    let stderr = String::from_utf8_lossy(&unknown.stderr);
    assert_eq!(unknown.status.code(), Some(2));
    assert!(stderr.contains("unknown basis \"poly\""), "{stderr}");
}
