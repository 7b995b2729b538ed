use super::*;
use proptest::prelude::*;
use std::collections::HashMap;

macro_rules! fixture {
    ($name:literal) => {
        (
            $name,
            include_bytes!(concat!("../../tests/fixtures/", $name)) as &[u8],
        )
    };
}

/// Every grid Tasmanian 8.2 wrote (scripts/tasmanian-fixtures.py).
const GRIDS: [(&str, &[u8]); 9] = [
    fixture!("tasmanian-zero-d3.txt"),
    fixture!("tasmanian-zero-d4.bin"),
    fixture!("tasmanian-boundary-d3.bin"),
    fixture!("tasmanian-boundary-d2.txt"),
    fixture!("tasmanian-boundary-d4.txt"),
    fixture!("tasmanian-adaptive-zero.bin"),
    fixture!("tasmanian-adaptive-boundary.txt"),
    fixture!("tasmanian-pruned-zero.bin"),
    fixture!("tasmanian-pending.txt"),
];
/// The first three grids in the other format.
const TWINS: [(&str, &[u8]); 3] = [
    fixture!("twin-tasmanian-zero-d3.bin"),
    fixture!("twin-tasmanian-zero-d4.txt"),
    fixture!("twin-tasmanian-boundary-d3.txt"),
];
const POINTS: &str = include_str!("../../tests/fixtures/tasmanian-points.csv");
const TABLE: &str = include_str!("../../tests/fixtures/tasmanian-grids.csv");

fn rows(csv: &str) -> impl Iterator<Item = Vec<&str>> {
    csv.lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| l.split(',').collect())
}

/// The worst `|ours - Tasmanian| / range` per grid, `range` the spread of
/// Tasmanian's values at the grid's points in the CSV.
fn worst_errors() -> Vec<(&'static str, f64, usize)> {
    let imported: HashMap<&str, TasmanianImport> = GRIDS
        .iter()
        .map(|(name, bytes)| (*name, import(bytes).unwrap()))
        .collect();
    let mut by_grid: HashMap<&str, Vec<([f64; 3], f64)>> = HashMap::new();
    for row in rows(POINTS) {
        let x = [1, 2, 3].map(|k| row[k].parse::<f64>().unwrap());
        by_grid
            .entry(row[0])
            .or_default()
            .push((x, row[4].parse().unwrap()));
    }
    GRIDS
        .iter()
        .map(|(name, _)| {
            let points = &by_grid[name];
            let high = points.iter().map(|p| p.1).fold(f64::MIN, f64::max);
            let low = points.iter().map(|p| p.1).fold(f64::MAX, f64::min);
            let range = (high - low).max(f64::MIN_POSITIVE);
            let grid = &imported[name];
            let worst = points
                .iter()
                .map(|&(x, tasmanian)| (grid.evaluate(x) - tasmanian).abs() / range)
                .fold(0.0, f64::max);
            (*name, worst, points.len())
        })
        .collect()
}

/// Tasmanian's evaluate at random and hard points (grid points, faces,
/// edges, corners, dyadic planes, next to the centre and to the upper
/// face) of each grid's domain, against the imported grid's at the same
/// points mapped to the unit cube: within 1e-14 of the value range.
#[test]
fn imported_grids_evaluate_as_tasmanian_does() {
    let mut checked = 0;
    for (name, worst, count) in worst_errors() {
        eprintln!("{name}: worst error {worst:.3e} of the value range at {count} points");
        assert!(worst <= 1e-14, "{name}: {worst:e}");
        checked += count;
    }
    assert_eq!(checked, rows(POINTS).count());
}

#[test]
fn imported_grids_have_tasmanians_points_rule_and_storage() {
    for row in rows(TABLE) {
        let bytes = GRIDS.iter().find(|g| g.0 == row[0]).unwrap().1;
        let imported = import(bytes).unwrap();
        assert_eq!(imported.rule.name(), row[1], "{}", row[0]);
        assert_eq!(
            imported.points,
            row[2].parse::<usize>().unwrap(),
            "{}",
            row[0]
        );
        assert_eq!(
            imported.needed,
            row[3].parse::<usize>().unwrap(),
            "{}",
            row[0]
        );
        assert_eq!(imported.binary, row[0].ends_with(".bin"));
        assert_eq!(
            imported.grid.num_points(),
            imported.points + imported.zero_ancestors
        );
        assert_eq!(imported.grid.basis(), imported.rule.basis());
        let regular = matches!(imported.grid, Grid::Regular(_));
        assert_eq!(regular, row[0].starts_with("tasmanian-zero"), "{}", row[0]);
        // Regular grids have every ancestor; classic refinement and
        // pruning leave some out.
        let partial = row[0].contains("pruned") || row[0].contains("adaptive");
        assert_eq!(imported.zero_ancestors > 0, partial, "{}", row[0]);
    }
    let depth = |name: &str| import(GRIDS.iter().find(|g| g.0 == name).unwrap().1).unwrap();
    let zero = depth("tasmanian-zero-d4.bin");
    assert_eq!((zero.depth, zero.grid.level()), (4, 5));
    assert_eq!(zero.domain, [[-2.0, 3.0], [0.0, 1.0], [10.0, 10.5]]);
    let boundary = depth("tasmanian-boundary-d3.bin");
    assert_eq!((boundary.depth, boundary.grid.level()), (3, 3));
    assert_eq!(boundary.domain, [[-1.0, 1.0]; 3]);
    assert_eq!(
        depth("tasmanian-boundary-d2.txt").domain,
        [[0.0, 1.0], [-1.0, 2.0], [-0.5, 0.25]]
    );
}

/// Tasmanian's nodes (tsgRuleLocalPolynomial.hpp's getNode and getLevel),
/// on [-1, 1], against the imported points' coordinates.
#[test]
fn one_dimensional_indices_map_to_tasmanians_nodes() {
    let int2log2 = |i: i64| 1i64 << (63 - i.leading_zeros());
    for p in 0..5000i32 {
        let q = p as i64;
        let zero = (2 * q + 3) as f64 / int2log2(q + 1) as f64 - 3.0;
        let boundary = match p {
            0 => -1.0,
            1 => 1.0,
            2 => 0.0,
            _ => (2 * q - 1) as f64 / int2log2(q - 1) as f64 - 3.0,
        };
        for (rule, node, level) in [
            (
                TasmanianRule::LocalpZero,
                zero,
                63 - (q + 1).leading_zeros(),
            ),
            (
                TasmanianRule::LocalpBoundary,
                boundary,
                if p <= 1 {
                    0
                } else {
                    64 - (q - 1).leading_zeros()
                },
            ),
        ] {
            let (l, i, tasmanian_level) = rule.point(p).unwrap();
            assert!(rule.basis().has_point(l as u64, i as u64), "{rule:?} {p}");
            assert_eq!(
                2.0 * i as f64 / (1u64 << l) as f64 - 1.0,
                node,
                "{rule:?} {p}"
            );
            assert_eq!(tasmanian_level, level, "{rule:?} {p}");
        }
    }
    assert!(TasmanianRule::LocalpZero.point(-1).is_err());
    assert!(TasmanianRule::LocalpZero.point((1 << 20) - 2).is_ok());
    assert!(TasmanianRule::LocalpZero.point((1 << 20) - 1).is_err());
    assert!(TasmanianRule::LocalpBoundary.point(1 << 20).is_ok());
    assert!(TasmanianRule::LocalpBoundary.point((1 << 20) + 1).is_err());
}

fn error(bytes: &[u8]) -> String {
    import(bytes).unwrap_err().to_string()
}

/// Grids Tasmanian wrote that this import refuses, each named.
#[test]
fn what_cannot_be_imported_is_named() {
    let refused: [((&str, &[u8]), &str); 7] = [
        (
            fixture!("tasmanian-refuse-localp.txt"),
            "the Tasmanian rule is localp; this build imports localp-zero",
        ),
        (
            fixture!("tasmanian-refuse-order2.bin"),
            "has order 2; this build imports order 1",
        ),
        (fixture!("tasmanian-refuse-2d.bin"), "is 2-dimensional"),
        (fixture!("tasmanian-refuse-outputs2.txt"), "has 2 outputs"),
        (
            fixture!("tasmanian-refuse-novalues.bin"),
            "no loaded values (7 points needed)",
        ),
        (
            fixture!("tasmanian-refuse-global.txt"),
            "a Tasmanian global grid; this build imports local polynomial grids",
        ),
        (
            fixture!("tasmanian-refuse-conformal.bin"),
            "asin conformal map",
        ),
    ];
    for ((name, bytes), expected) in refused {
        let message = error(bytes);
        assert!(message.contains(expected), "{name}: {message}");
    }
}

#[test]
fn damaged_files_are_named() {
    let (_, ascii) = GRIDS[0];
    let (_, binary) = GRIDS[1];
    assert!(error(b"hello").contains("not a Tasmanian grid file"));
    assert!(error(&ascii[..ascii.len() / 2]).contains("ends early"));
    assert!(error(&binary[..binary.len() - 1]).contains("ends early: expected the end marker"));
    let mut longer = binary.to_vec();
    longer.extend_from_slice(b"xx");
    assert_eq!(
        error(&longer),
        "2 bytes follow the end of the Tasmanian grid"
    );
    let text = std::str::from_utf8(ascii).unwrap();
    assert!(error(format!("{text}junk").as_bytes()).contains("follow the end"));
    let future = text.replacen("TASMANIAN SG 8.2", "TASMANIAN SG 9.0", 1);
    assert!(error(future.as_bytes()).contains("version \"9.0\""));
    let old = binary.to_vec();
    let mut tsg4 = old.clone();
    tsg4[3] = b'4';
    assert!(error(&tsg4).contains("\"TSG5\""));
    // The loaded points' count, at byte 30 of the binary file: too many
    // for the file, negative, and a few more than there are.
    for (count, expected) in [
        (
            i32::MAX,
            "the number of loaded points 2147483647 is impossible",
        ),
        (
            -5,
            "the number of loaded points -5 is impossible: it is negative",
        ),
    ] {
        let mut lying = old.clone();
        lying[30..34].copy_from_slice(&count.to_le_bytes());
        assert!(error(&lying).contains(expected), "{}", error(&lying));
    }
    let lying = text.replacen("\n1 3 111 ", "\n1 3 99999999 ", 1);
    assert_ne!(lying, text);
    assert!(error(lying.as_bytes()).contains("99999999 is impossible"));
    let mut lines: Vec<&str> = text.lines().collect();
    let mut tokens: Vec<&str> = lines[6].split(' ').collect();
    assert_eq!(tokens[0], "1"); // the surpluses' flag, then the surpluses
    tokens[1] = "nan";
    let surpluses = tokens.join(" ");
    lines[6] = &surpluses;
    let nan = lines.join("\n");
    assert_eq!(
        error(nan.as_bytes()),
        "the surplus of Tasmanian point 0 is NaN, not a finite number"
    );
    let stretched = text.replacen("canonical", "custom 0 1 2 2 0 1", 1);
    assert!(error(stretched.as_bytes()).contains("dimension 1 is [2, 2]"));
    let conformal = text.replacen("nonconformal", "asinconformal 1 1 1", 1);
    assert!(error(conformal.as_bytes()).contains("conformal map"));
    let construction = text.replacen("static", "constructing", 1);
    assert!(error(construction.as_bytes()).contains("finishConstruction"));
    // A 1D index past sparsecast's finest level.
    let fine = text.replacen("\n1 3 111 0 0 0 ", "\n1 3 111 2000000 0 0 ", 1);
    assert_ne!(fine, text);
    assert!(error(fine.as_bytes()).contains("point 0: the 1D index 2000000 in dimension 0"));
    // A repeated point.
    let twice = text.replacen("\n1 3 111 0 0 0 0 0 1 ", "\n1 3 111 0 0 1 0 0 1 ", 1);
    assert_ne!(twice, text);
    assert!(
        error(twice.as_bytes()).contains("appears twice"),
        "{}",
        error(twice.as_bytes())
    );
}

/// The ancestors Tasmanian's pruning removed come back with surplus 0,
/// after the file's points.
#[test]
fn pruned_points_get_their_ancestors_with_zero_surplus() {
    let imported = import(fixture!("tasmanian-pruned-zero.bin").1).unwrap();
    let Grid::Adaptive(grid) = &imported.grid else {
        panic!("adaptive")
    };
    let added = &grid.coefficients()[imported.points..];
    assert_eq!(added.len(), imported.zero_ancestors);
    assert!(added.iter().all(|&c| c == 0.0));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Every truncation of every grid is an error, never a panic (but an
    /// ASCII file may lose its final line break).
    #[test]
    fn truncated_files_are_errors(grid in 0..GRIDS.len(), cut in 0.0..1.0f64) {
        let bytes = GRIDS[grid].1;
        let len = (cut * bytes.len() as f64) as usize;
        let lost_only_whitespace = bytes[len..].iter().all(u8::is_ascii_whitespace);
        prop_assert_eq!(import(&bytes[..len]).is_err(), !lost_only_whitespace);
    }

    /// Flipped bits anywhere: an error or a grid, never a panic (a flipped
    /// surplus is still a grid).
    #[test]
    fn flipped_bytes_never_panic(
        grid in 0..GRIDS.len(),
        flips in proptest::collection::vec((0.0..1.0f64, 0u8..8), 1..4),
    ) {
        let mut bytes = GRIDS[grid].1.to_vec();
        for (at, bit) in flips {
            let k = (at * bytes.len() as f64) as usize;
            bytes[k] ^= 1 << bit;
        }
        let _ = import(&bytes);
    }

    /// Any 4 bytes of a binary grid replaced by an int (a lying count, a
    /// wrong index, a broken flag): an error or a grid, never a panic or a
    /// huge allocation.
    #[test]
    fn edited_binary_ints_never_panic(
        grid in prop::sample::select(vec![1usize, 2, 5, 7]),
        at in 0.0..1.0f64,
        value in prop_oneof![any::<i32>(), 0..1000i32, Just(i32::MAX), Just(-1)],
    ) {
        let mut bytes = GRIDS[grid].1.to_vec();
        let k = (at * (bytes.len() - 4) as f64) as usize;
        bytes[k..k + 4].copy_from_slice(&value.to_le_bytes());
        let _ = import(&bytes);
    }

    /// Any token of an ASCII grid replaced by a number: never a panic.
    #[test]
    fn edited_ascii_tokens_never_panic(
        grid in prop::sample::select(vec![0usize, 3, 4, 6, 8]),
        at in 0.0..1.0f64,
        value in prop_oneof![any::<i64>().prop_map(|v| v.to_string()), (0..1000i32).prop_map(|v| v.to_string()), Just("1e308".to_string()), Just("-0".to_string()), Just("x".to_string())],
    ) {
        let text = std::str::from_utf8(GRIDS[grid].1).unwrap();
        let tokens: Vec<&str> = text.split_whitespace().collect();
        let k = (at * tokens.len() as f64) as usize;
        let mut edited: Vec<String> = tokens.iter().map(|t| t.to_string()).collect();
        edited[k] = value;
        let _ = import(edited.join(" ").as_bytes());
    }
}

#[test]
fn a_count_beyond_the_file_is_refused_before_allocating() {
    for (name, bytes) in GRIDS.iter().filter(|g| g.0.ends_with(".bin")) {
        // The loaded points' count sits at byte 30.
        for count in [i32::MAX, 1 << 28, bytes.len() as i32] {
            let mut lying = bytes.to_vec();
            lying[30..34].copy_from_slice(&count.to_le_bytes());
            let message = error(&lying);
            assert!(
                message.contains("is impossible: the rest of the file is shorter"),
                "{name}: {message}"
            );
        }
    }
}

/// What `sgrid import-tasmanian` writes reads back as the same interpolant.
#[test]
fn imported_grids_survive_the_grid_file() {
    for (name, bytes) in GRIDS {
        let imported = import(bytes).unwrap();
        let encoded = match &imported.grid {
            Grid::Regular(g) => crate::file::encode(g),
            Grid::Adaptive(g) => crate::file::encode_adaptive(g),
        };
        let back = crate::file::decode_any(&encoded).unwrap();
        // The file keeps the points, grouped by subspace: compare as sets.
        let sorted = |grid: &Grid| {
            let mut points: Vec<_> = (grid.points().into_iter())
                .map(|(p, c)| (p.level, p.index, c.to_bits()))
                .collect();
            points.sort();
            points
        };
        assert_eq!(sorted(&back), sorted(&imported.grid), "{name}");
    }
}

/// A grid written as ASCII (`%.17e`) and as binary imports bit for bit
/// alike.
#[test]
fn ascii_and_binary_files_of_a_grid_import_alike() {
    for ((name, bytes), (twin, twin_bytes)) in GRIDS.iter().zip(TWINS) {
        let (a, b) = (import(bytes).unwrap(), import(twin_bytes).unwrap());
        assert_ne!(a.binary, b.binary);
        assert_eq!((a.rule, a.depth, a.points), (b.rule, b.depth, b.points));
        assert_eq!(a.domain, b.domain, "{name} {twin}");
        let bits = |i: &TasmanianImport| {
            (i.grid.points().into_iter())
                .map(|(p, c)| (p, c.to_bits()))
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&a), bits(&b), "{name} {twin}");
    }
}
