//! The grid file's tests: round trips, every kind of damage named.

use super::*;
use crate::analytic;

fn grid() -> RegularGrid {
    RegularGrid::from_function(5, analytic::genz_discontinuous).unwrap()
}

#[test]
fn a_grid_survives_a_file_bit_for_bit() {
    let grid = grid();
    let path = std::env::temp_dir().join(format!("sgrid-test-{}.sgrid", std::process::id()));
    save(&grid, &path).unwrap();
    let loaded = load(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    assert_eq!(loaded.level(), grid.level());
    let bits = |g: &RegularGrid| {
        g.coefficients()
            .iter()
            .map(|c| c.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&loaded), bits(&grid));
}

#[test]
fn every_kind_of_damage_is_named() {
    let good = encode(&grid());
    let damaged = |edit: &dyn Fn(&mut Vec<u8>)| {
        let mut bytes = good.clone();
        edit(&mut bytes);
        decode(&bytes).unwrap_err().to_string()
    };
    assert!(damaged(&|b| b[0] = b'X').contains("not a sparsecast grid file"));
    assert!(damaged(&|b| b.truncate(5)).contains("truncated inside its header"));
    assert!(damaged(&|b| b[3] = b'X').contains("not a sparsecast grid file"));
    assert!(damaged(&|b| b[8] = 9).contains("version 9"));
    assert!(damaged(&|b| b[12] = 3).contains("basis code 3"));
    assert!(damaged(&|b| b[13] = 2).contains("storage code 2"));
    // A regular file's bytes read as adaptive: the length check fails
    // (too short for the point set's table and its surpluses).
    assert!(damaged(&|b| b[13] = 1).contains("at least"));
    assert!(damaged(&|b| b[14] = 2).contains("dimension"));
    assert!(damaged(&|b| b[15] = 60).contains("level 60"));
    assert!(damaged(&|b| b[15] = 6).contains("level-6 regular grid has"));
    assert!(damaged(&|b| b.truncate(b.len() - 9)).contains("truncated"));
    assert!(damaged(&|b| b.push(0)).contains("truncated or padded"));
    assert!(damaged(&|b| b[40] ^= 1).contains("checksum"));
    // A NaN with a valid checksum: a writer's bug, still refused.
    let mut nan = good.clone();
    nan[HEADER_LEN..HEADER_LEN + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    let body = nan.len() - 4;
    let checksum = crc32fast::hash(&nan[..body]);
    nan[body..].copy_from_slice(&checksum.to_le_bytes());
    assert!(decode(&nan)
        .unwrap_err()
        .to_string()
        .contains("surplus 0 is NaN"));
}

/// A file cut at any byte of its header (but the first) says so, with both lengths, in
/// memory and on disk; once said "the first bytes are [53, 50, ...],
/// expected [53, 50, ...]" (the same bytes). Cut inside the magic and
/// then damaged there, it is foreign, and the bytes named differ.
#[test]
fn a_file_cut_inside_its_header_is_called_truncated() {
    let path = std::env::temp_dir().join(format!("sgrid-cut-{}.sgrid", std::process::id()));
    for good in [
        encode(&grid()),
        encode_adaptive(&AdaptiveGrid::from_regular(&grid())),
    ] {
        // An empty file is called empty (issue 33: every refusal names
        // what the file is).
        let error = decode_any(&[]).unwrap_err().to_string();
        assert!(error.contains("this file is empty"), "{error}");
        for cut in 1..HEADER_LEN {
            let expected = format!(
                "the file is truncated inside its header: it has {cut} bytes, but the header alone takes {HEADER_LEN}"
            );
            let error = decode_any(&good[..cut]).unwrap_err().to_string();
            assert_eq!(error, expected, "cut at {cut}");
            std::fs::write(&path, &good[..cut]).unwrap();
            let error = load_any(&path).unwrap_err().to_string();
            assert_eq!(error, expected, "file cut at {cut}");
            if cut > 0 && cut <= MAGIC.len() {
                let mut foreign = good[..cut].to_vec();
                foreign[cut - 1] ^= 0x20;
                let error = decode_any(&foreign).unwrap_err().to_string();
                assert!(error.contains("not a sparsecast grid file"), "{error}");
                assert!(
                    error.contains(&format!("{:02x?}", foreign)),
                    "cut at {cut}: {error}"
                );
            }
        }
        // The whole header but nothing after it: the length check.
        let error = decode_any(&good[..HEADER_LEN]).unwrap_err().to_string();
        assert!(error.contains("truncated"), "{error}");
    }
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn a_huge_claimed_grid_is_refused_before_any_allocation() {
    // Level 20 claimed in a 40-byte file: the length check fails first.
    let mut bytes = encode(&RegularGrid::from_function(1, |_| 1.0).unwrap());
    bytes[15] = 20;
    let points = RegularGrid::points_at_level(Basis::Linear, 20).unwrap() as u64;
    bytes[16..24].copy_from_slice(&points.to_le_bytes());
    let path = std::env::temp_dir().join(format!("sgrid-huge-{}.sgrid", std::process::id()));
    std::fs::write(&path, &bytes).unwrap();
    let error = load(&path).unwrap_err().to_string();
    std::fs::remove_file(&path).unwrap();
    assert!(error.contains("truncated"), "{error}");
    let missing = load(Path::new("/nonexistent/grid.sgrid"))
        .unwrap_err()
        .to_string();
    assert!(missing.contains("/nonexistent/grid.sgrid"), "{missing}");
}

/// With its checksum fixed, so that the checks behind it are reached.
pub(super) fn resealed(mut bytes: Vec<u8>) -> Vec<u8> {
    let n = bytes.len() - 4;
    let checksum = crc32fast::hash(&bytes[..n]);
    bytes[n..].copy_from_slice(&checksum.to_le_bytes());
    bytes
}

/// A version-1 file, as sparsecast wrote it before version 2: no flags
/// byte, an adaptive point as 3 levels (u8) and 3 indices (u32).
pub(super) fn encode_version_1(grid: &Grid) -> Vec<u8> {
    let mut bytes = MAGIC.to_vec();
    bytes.extend_from_slice(&1u32.to_le_bytes());
    let storage = matches!(grid, Grid::Adaptive(_)) as u8;
    bytes.extend_from_slice(&[grid.basis().code(), storage, 3, grid.level() as u8]);
    bytes.extend_from_slice(&(grid.num_points() as u64).to_le_bytes());
    let points = grid.points();
    if storage == 1 {
        for (point, _) in &points {
            bytes.extend_from_slice(&point.level);
            for i in point.index {
                bytes.extend_from_slice(&i.to_le_bytes());
            }
        }
    }
    for (_, c) in &points {
        bytes.extend_from_slice(&c.to_le_bytes());
    }
    let checksum = crc32fast::hash(&bytes);
    bytes.extend_from_slice(&checksum.to_le_bytes());
    bytes
}

pub(super) fn adaptive_grid() -> AdaptiveGrid {
    AdaptiveGrid::refine_to_tolerance(Basis::ModLinear, 2, analytic::genz_continuous, 1e-2, 10_000)
        .unwrap()
        .0
}

/// Version 1 files (what every file written before version 2 is) still
/// read, point for point, and their damage is still named.
#[test]
fn a_version_1_adaptive_file_still_reads_and_its_damage_is_named() {
    let grid = adaptive_grid();
    let bytes = encode_version_1(&Grid::Adaptive(grid.clone()));
    let Grid::Adaptive(back) = decode_any(&bytes).unwrap() else {
        panic!("not adaptive");
    };
    assert_eq!(back.points(), grid.points());
    let bits = |g: &AdaptiveGrid| {
        g.coefficients()
            .iter()
            .map(|c| c.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&back), bits(&grid));
    assert_eq!(back.basis(), Basis::ModLinear);
    assert!(decode_dataset(&bytes).unwrap().world.is_none());
    // Regular-only readers refuse it by name.
    assert!(decode(&bytes)
        .unwrap_err()
        .to_string()
        .contains("adaptive grid"));
    let damaged = |edit: &dyn Fn(&mut Vec<u8>)| {
        let mut copy = bytes.clone();
        edit(&mut copy);
        decode_any(&resealed(copy)).unwrap_err().to_string()
    };
    // The second point's level in dimension 0 made 9: no parent.
    let point = HEADER_LEN_V1 + 15;
    assert!(
        damaged(&|b| b[point] = 9).contains("has no parent"),
        "{}",
        damaged(&|b| b[point] = 9)
    );
    assert!(damaged(
        &|b| b[point..point + 15].copy_from_slice(&bytes[HEADER_LEN_V1..HEADER_LEN_V1 + 15])
    )
    .contains("appears twice"));
    assert!(damaged(&|b| b[15] = 3).contains("finest level 3"));
    assert!(
        damaged(&|b| b[16..24].copy_from_slice(&u64::MAX.to_le_bytes()))
            .contains("truncated or padded")
    );
    let mut flipped = bytes.clone();
    flipped[HEADER_LEN_V1 + 40] ^= 1;
    assert!(decode_any(&flipped)
        .unwrap_err()
        .to_string()
        .contains("checksum"));
}

#[test]
fn a_version_1_regular_file_still_reads() {
    let grid = grid();
    let bytes = encode_version_1(&Grid::Regular(grid.clone()));
    assert_eq!(bytes.len(), HEADER_LEN_V1 + 8 * grid.num_points() + 4);
    let back = decode(&bytes).unwrap();
    let bits = |g: &RegularGrid| {
        g.coefficients()
            .iter()
            .map(|c| c.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&back), bits(&grid));
    let path = std::env::temp_dir().join(format!("sgrid-v1-{}.sgrid", std::process::id()));
    std::fs::write(&path, &bytes).unwrap();
    let loaded = load_dataset(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    assert!(loaded.world.is_none());
    assert_eq!(loaded.grid.num_points(), grid.num_points());
    // A version-1 header is 24 bytes: cut inside it, that length is named.
    let error = decode_any(&bytes[..20]).unwrap_err().to_string();
    assert!(error.contains("the header alone takes 24"), "{error}");
}

/// The point set's layout, for the damage tests: the offsets of the
/// subspace count, the first table entry and the stream.
fn layout(bytes: &[u8]) -> (usize, usize, usize) {
    let count = HEADER_LEN;
    let subspaces = u32::from_le_bytes(bytes[count..count + 4].try_into().unwrap()) as usize;
    let mut at = count + 4;
    for _ in 0..subspaces {
        at += 4;
        while bytes[at] & 0x80 != 0 {
            at += 1;
        }
        at += 1;
    }
    (count, count + 4, at + 8)
}

/// Version 2 stores the point set by subspace: the same points and
/// surpluses come back (grouped by subspace, in the order the grid met
/// the subspaces, so evaluation is bit-identical), and writing them again
/// gives the same bytes.
#[test]
fn an_adaptive_grid_survives_a_file_and_its_damage_is_named() {
    let grid = adaptive_grid();
    let bytes = encode_adaptive(&grid);
    let Grid::Adaptive(back) = decode_any(&bytes).unwrap() else {
        panic!("not adaptive");
    };
    let pairs = |g: &AdaptiveGrid| {
        let mut pairs: Vec<(GridPoint, u64)> = g
            .points()
            .iter()
            .zip(g.coefficients())
            .map(|(p, c)| (*p, c.to_bits()))
            .collect();
        pairs.sort_by_key(|(p, _)| (p.level, p.index));
        pairs
    };
    assert_eq!(pairs(&back), pairs(&grid));
    assert_eq!(back.num_subspaces(), grid.num_subspaces());
    assert_eq!(back.finest_level(), grid.finest_level());
    assert_eq!(encode_adaptive(&back), bytes);
    let mut state = 7u64;
    for _ in 0..1000 {
        let x = std::array::from_fn(|_| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        });
        assert_eq!(
            back.evaluate(x).to_bits(),
            grid.evaluate(x).to_bits(),
            "at {x:?}"
        );
    }
    // No points at all: an empty table and stream.
    let empty = encode_adaptive(&AdaptiveGrid::new(Basis::Linear));
    assert_eq!(decode_any(&empty).unwrap().num_points(), 0);
    let per_point = bytes.len() as f64 / grid.num_points() as f64;
    assert!(per_point <= 12.0, "{per_point} bytes a point");
    // Regular-only readers refuse it by name.
    assert!(decode(&bytes)
        .unwrap_err()
        .to_string()
        .contains("adaptive grid"));
    let damaged = |edit: &dyn Fn(&mut Vec<u8>)| {
        let mut copy = bytes.clone();
        edit(&mut copy);
        decode_any(&resealed(copy)).unwrap_err().to_string()
    };
    let (count, entry, stream) = layout(&bytes);
    let named = |edit: &dyn Fn(&mut Vec<u8>), words: &str| {
        let error = damaged(edit);
        assert!(error.contains(words), "expected {words:?} in {error:?}");
    };
    named(
        &|b| b[count..count + 4].copy_from_slice(&u32::MAX.to_le_bytes()),
        "more than its",
    );
    named(&|b| b[count..count + 4].fill(0), "add up to 0");
    named(&|b| b[entry] = 30, "slot 30");
    // modlinear has no boundary points (slot 0).
    named(&|b| b[entry + 1] = 0, "the modlinear basis does not have");
    named(&|b| b[entry + 3] = 60, "Rice parameter 60");
    // The second entry made a copy of the first.
    named(
        &|b| {
            let first = b[entry..entry + 5].to_vec();
            b[entry + 5..entry + 10].copy_from_slice(&first);
        },
        "appears twice",
    );
    named(&|b| b[entry + 4] = 0, "claims 0 points");
    named(&|b| b[entry + 4] |= 0x80, "");
    named(&|b| b[15] = 3, "finest level 3");
    named(
        &|b| b[16..24].copy_from_slice(&u64::MAX.to_le_bytes()),
        "truncated",
    );
    named(&|b| b[24] = 2, "flags code 2");
    // Stream damage: the lengths no longer add up, or a point moves.
    named(&|b| b[stream - 8] ^= 0x40, "");
    named(
        &|b| {
            let length = u64::from_le_bytes(b[stream - 8..stream].try_into().unwrap());
            b[stream - 8..stream].copy_from_slice(&(length + 8).to_le_bytes());
        },
        "",
    );
    // Stream bytes set to all ones: positions run past their subspace.
    named(
        &|b| b[stream..stream + 16].fill(0xff),
        "beyond its subspace",
    );
    named(&|b| b.truncate(b.len() - 100), "truncated");
    named(&|b| b.extend_from_slice(&[0; 8]), "");
    let mut flipped = bytes.clone();
    flipped[stream + 3] ^= 1;
    assert!(decode_any(&flipped)
        .unwrap_err()
        .to_string()
        .contains("checksum"));
}

/// The point set's own errors, each named, on hand-made tables.
#[test]
fn point_set_tables_that_lie_are_refused_by_name() {
    use point_set::decode as read;
    let basis = Basis::LinearBoundary;
    // One subspace (1, 1, 1) with its one point: gap 0, k = 0, a 0 bit.
    let one = [1u8, 0, 0, 0, 1, 1, 1, 0, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0];
    let (points, rest) = read(basis, 1, &one).unwrap();
    assert_eq!(
        points,
        vec![GridPoint {
            level: [1; 3],
            index: [1; 3]
        }]
    );
    assert!(rest.is_empty());
    let error = |bytes: &[u8], n: u64| read(basis, n, bytes).unwrap_err().to_string();
    assert!(error(&one, 2).contains("add up to 1, but the header says 2"));
    assert!(error(&one[..3], 1).contains("ends early"));
    assert!(error(&one[..8], 1).contains("ends early"));
    assert!(error(&one[..12], 1).contains("the point stream"));
    let mut set = one;
    set[17] = 1; // the point's stop bit made a one: the stream ends inside it
    assert!(
        error(&set, 1).contains("beyond its subspace")
            || error(&set, 1).contains("ends inside point 0")
    );
    let mut set = one;
    set[8] = 0x85; // a count with its continuation bit, then slot bytes
    assert!(error(&set, 1).contains("claims") || error(&set, 1).contains("count"));
    let mut padded = one.to_vec();
    padded[9] = 2; // a stream of 2 bytes
    padded.push(0);
    assert!(error(&padded, 1).contains("not zero padding"));
    let mut bit = one;
    bit[17] = 0x10; // a stray one bit in the last byte's padding
    assert!(error(&bit, 1).contains("not zero padding"));
    // Counts whose LEB128 runs past 9 bytes.
    let mut long = vec![1u8, 0, 0, 0, 1, 1, 1, 0];
    long.extend_from_slice(&[0xff; 10]);
    assert!(error(&long, 1).contains("longer than 9 bytes"));
}

fn world() -> WorldBounds {
    WorldBounds {
        min: [-90.0, -126.0, -72.0],
        max: [107.0, 107.0, 117.0],
    }
}

#[test]
fn a_world_box_survives_a_file_in_either_storage() {
    let path = std::env::temp_dir().join(format!("sgrid-world-{}.sgrid", std::process::id()));
    for grid in [Grid::Regular(grid()), Grid::Adaptive(adaptive_grid())] {
        let dataset = Dataset {
            grid,
            world: Some(world()),
        };
        save_dataset(&dataset, &path).unwrap();
        let loaded = load_dataset(&path).unwrap();
        assert_eq!(loaded.world, Some(world()));
        assert_eq!(loaded.grid.num_points(), dataset.grid.num_points());
        let bytes = encode_dataset(&dataset);
        assert_eq!(std::fs::read(&path).unwrap(), bytes);
        assert_eq!(decode_dataset(&bytes).unwrap().world, Some(world()));
        // Without a box: none comes back, and load_any ignores one.
        assert!(load_any(&path).is_ok());
        let bare = encode_dataset(&Dataset {
            world: None,
            ..dataset
        });
        assert_eq!(bare.len(), bytes.len() - WORLD_LEN);
        assert_eq!(decode_dataset(&bare).unwrap().world, None);
    }
    std::fs::remove_file(&path).unwrap();
}

/// NaN, infinities and empty boxes are refused by name, when saving and
/// when a file (checksum intact) carries one.
#[test]
fn a_world_box_with_nan_or_max_not_above_min_is_refused_by_name() {
    let path = std::env::temp_dir().join(format!("sgrid-badworld-{}.sgrid", std::process::id()));
    type Edit<'a> = &'a dyn Fn(&mut WorldBounds);
    let cases: [(Edit, &str); 5] = [
        (
            &|w| w.min[1] = f64::NAN,
            "not a finite number on the y axis",
        ),
        (
            &|w| w.max[2] = f64::INFINITY,
            "not a finite number on the z axis",
        ),
        (
            &|w| w.max[0] = w.min[0],
            "empty on the x axis: max -90 is not above min -90",
        ),
        (&|w| w.max[2] = -100.0, "empty on the z axis"),
        (&|w| w.min[0] = f64::NEG_INFINITY, "on the x axis"),
    ];
    for (edit, words) in cases {
        let mut world = world();
        edit(&mut world);
        let dataset = Dataset {
            grid: Grid::Regular(grid()),
            world: Some(world),
        };
        let error = save_dataset(&dataset, &path).unwrap_err().to_string();
        assert!(
            error.contains("the world box") && error.contains(words),
            "{error}"
        );
        let error = decode_dataset(&encode_dataset(&dataset))
            .unwrap_err()
            .to_string();
        assert!(error.contains(words), "{error}");
    }
    assert!(!path.exists());
}

#[test]
fn a_foreign_file_is_named_with_how_to_convert_it() {
    let cases: [(&[u8], &str); 9] = [
        (
            b"NRRD0004\ntype: float\n",
            "sgrid build --volume FILE --level L -o OUT.sgrid",
        ),
        (&[0x1f, 0x8b, 8, 0, 0, 0], "gzip-compressed"),
        (b"TSG5p\x03\x00\x00\x00", "sgrid import-tasmanian"),
        (
            b"TASMANIAN SG 8.2\nWARNING: do not edit\n",
            "sgrid import-tasmanian",
        ),
        (
            b"linearBoundary\n9 3 27\n0\n",
            "sgrid import-sgpp GRID ALPHA -o OUT.sgrid",
        ),
        (b"modlinear\n9 3 7\n", "an SG++ grid"),
        (b"linearTruncatedBoundary\n9 3 7\n0\n", "an SG++ grid"),
        (b"polyBoundaryZ\n9 3 7\n", "an SG++ grid"),
        (b"[1.0000000000000000000e+00, 2.0e+00]", "SG++ coefficients"),
    ];
    let path = std::env::temp_dir().join(format!("sgrid-foreign-{}.sgrid", std::process::id()));
    for (bytes, words) in cases {
        let error = decode_any(bytes).unwrap_err().to_string();
        assert!(error.starts_with("not a sparsecast grid file: "), "{error}");
        assert!(error.contains(words), "{error}");
        std::fs::write(&path, bytes).unwrap();
        let error = load_dataset(&path).unwrap_err().to_string();
        assert!(error.contains(words), "from a file: {error}");
    }
    // Anything else: the bytes, as before.
    let error = decode_any(b"P6\n").unwrap_err().to_string();
    assert!(error.contains("[50, 36, 0a]"), "{error}");
    std::fs::remove_file(&path).unwrap();
}

/// Damage for the proptests: byte edits anywhere (xor), a cut, junk
/// appended, and the checksum fixed or not.
#[derive(Clone, Debug)]
pub(super) struct Damage {
    edits: Vec<(proptest::sample::Index, u8)>,
    cut: Option<proptest::sample::Index>,
    junk: Vec<u8>,
    reseal: bool,
}

pub(super) fn damage() -> impl proptest::strategy::Strategy<Value = Damage> {
    use proptest::prelude::*;
    (
        proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..8),
        proptest::option::of(any::<prop::sample::Index>()),
        proptest::collection::vec(any::<u8>(), 0..4),
        any::<bool>(),
    )
        .prop_map(|(edits, cut, junk, reseal)| Damage {
            edits,
            cut,
            junk,
            reseal,
        })
}

impl Damage {
    pub(super) fn apply(self, mut bytes: Vec<u8>) -> Vec<u8> {
        for (at, value) in self.edits {
            let at = at.index(bytes.len());
            bytes[at] ^= value;
        }
        if let Some(cut) = self.cut {
            bytes.truncate(cut.index(bytes.len() + 1));
        }
        bytes.extend_from_slice(&self.junk);
        match self.reseal && bytes.len() >= 4 {
            true => resealed(bytes),
            false => bytes,
        }
    }
}

mod hostile {
    use super::*;
    use proptest::prelude::*;

    /// Valid files of each kind and storage, with and without a box.
    fn files() -> Vec<Vec<u8>> {
        let small = RegularGrid::from_function(3, analytic::genz_continuous).unwrap();
        let (adaptive, _) = AdaptiveGrid::refine_to_tolerance(
            Basis::LinearBoundary,
            1,
            analytic::genz_continuous,
            5e-2,
            2000,
        )
        .unwrap();
        let mut files = Vec::new();
        for grid in [Grid::Regular(small), Grid::Adaptive(adaptive)] {
            files.push(encode_version_1(&grid));
            files.push(encode_dataset(&Dataset {
                grid: grid.clone(),
                world: None,
            }));
            files.push(encode_dataset(&Dataset {
                grid,
                world: Some(world()),
            }));
        }
        files
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        /// Any mutation of a valid file (byte edits anywhere, a cut, junk
        /// appended), with the checksum fixed or not, is read as a grid
        /// or refused with a named error; never a panic. Memory stays
        /// bounded by the file's length (the checks run before allocating;
        /// a lying count can only fail a length check).
        #[test]
        fn a_mutated_file_is_ok_or_a_named_error(
            which in 0usize..6,
            damage in damage(),
        ) {
            let bytes = damage.apply(files()[which].clone());
            match decode_dataset(&bytes) {
                Ok(dataset) => {
                    if let Some(world) = dataset.world {
                        prop_assert!(world.check().is_ok());
                    }
                }
                Err(error) => prop_assert!(!error.to_string().is_empty()),
            }
        }

        /// The header and point table are where lies do harm: random
        /// bytes there, checksum fixed, so every check behind it runs.
        #[test]
        fn a_lying_header_or_table_is_ok_or_a_named_error(
            which in 0usize..6,
            header in proptest::collection::vec(any::<u8>(), 17),
            table in proptest::collection::vec(any::<u8>(), 0..24),
        ) {
            let mut bytes = files()[which].clone();
            let from = 8 + header.len().min(bytes.len() - 12);
            bytes[8..from].copy_from_slice(&header[..from - 8]);
            bytes[8] %= 3; // versions 0 to 2: reach the parsers
            let at = HEADER_LEN.min(bytes.len());
            let end = (at + table.len()).min(bytes.len() - 4);
            bytes[at..end].copy_from_slice(&table[..end - at]);
            let _ = decode_dataset(&resealed(bytes));
        }
    }
}
