//! NRRD reading: gzip data (honest, truncated, corrupt, lying about its
//! size, a zip bomb), geometry fields, and mutated files.

use super::*;
use flate2::write::GzEncoder;
use std::io::Write;

fn scratch(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("sgrid-nrrd-{}-{name}", std::process::id()))
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut encoder = GzEncoder::new(Vec::new(), flate2::Compression::default());
    encoder.write_all(bytes).unwrap();
    encoder.finish().unwrap()
}

/// 2 x 3 x 4 big-endian ushorts, their values 0, 1000, ...
fn voxels() -> (Vec<u8>, Vec<f64>) {
    let voxels: Vec<u16> = (0..24).map(|v| v * 1000).collect();
    let bytes = voxels.iter().flat_map(|v| v.to_be_bytes()).collect();
    (bytes, voxels.iter().map(|&v| v as f64).collect())
}

const HEADER: &str = "NRRD0004\ntype: ushort\ndimension: 3\nsizes: 2 3 4\nendian: big\n";

fn read(name: &str, content: &[u8]) -> Result<Volume, VolumeError> {
    let path = scratch(name);
    std::fs::write(&path, content).unwrap();
    let volume = Volume::read_nrrd(&path);
    std::fs::remove_file(&path).unwrap();
    volume
}

fn nrrd(fields: &str, data: &[u8]) -> Vec<u8> {
    [HEADER.as_bytes(), fields.as_bytes(), b"\n", data].concat()
}

#[test]
fn gzip_attached_and_detached_read_the_same_voxels_as_raw() {
    let (raw, values) = voxels();
    let packed = gzip(&raw);
    for encoding in ["gzip", "gz"] {
        let fields = format!("encoding: {encoding}\n");
        let volume = read("gz.nrrd", &nrrd(&fields, &packed)).unwrap();
        assert_eq!(volume.values().collect::<Vec<_>>(), values);
        assert_eq!(volume.dims, [2, 3, 4]);
    }
    let raw_volume = read("raw.nrrd", &nrrd("encoding: raw\n", &raw)).unwrap();
    assert_eq!(raw_volume.values().collect::<Vec<_>>(), values);
    let data = scratch("data.raw.gz");
    std::fs::write(&data, &packed).unwrap();
    let name = data.file_name().unwrap().to_str().unwrap();
    let detached = nrrd(&format!("encoding: gzip\ndata file: {name}\n"), b"");
    assert_eq!(
        read("detached.nhdr", &detached)
            .unwrap()
            .values()
            .collect::<Vec<_>>(),
        values
    );
    std::fs::remove_file(&data).unwrap();
    // Several detached files are refused by name.
    let list = nrrd("encoding: raw\ndata file: LIST\n", b"");
    assert!(read("list.nhdr", &list)
        .unwrap_err()
        .to_string()
        .contains("several files"));
}

#[test]
fn gzip_data_that_is_cut_corrupt_or_the_wrong_size_is_named() {
    let (raw, _) = voxels();
    let packed = gzip(&raw);
    let error = |data: &[u8]| {
        read("bad-gz.nrrd", &nrrd("encoding: gzip\n", data))
            .unwrap_err()
            .to_string()
    };
    let cut = error(&packed[..packed.len() - 6]);
    assert!(cut.contains("the gzip-encoded data"), "{cut}");
    assert!(error(&packed[..10]).contains("the gzip-encoded data"));
    assert!(error(b"").contains("cut off or corrupt after 0 of its 48 bytes"));
    // A flipped bit in the compressed data: inflate or CRC-32 fails.
    let mut flipped = packed.clone();
    let middle = flipped.len() / 2;
    flipped[middle] ^= 0x10;
    assert!(error(&flipped).contains("the gzip-encoded data"));
    // The trailer's CRC-32 itself flipped.
    let mut crc = packed.clone();
    let at = crc.len() - 8;
    crc[at] ^= 1;
    assert!(
        error(&crc).contains("corrupt after 48 of its 48 bytes"),
        "{}",
        error(&crc)
    );
    // Honest gzip of the wrong size: the header's sizes lie.
    assert!(error(&gzip(&raw[..46]))
        .contains("inflates to only 46 bytes, but [2, 3, 4] voxels of u16 take 48"));
    assert!(error(&gzip(&[raw.as_slice(), &[0, 0]].concat()))
        .contains("inflates to more than the 48 bytes"));
    assert!(error(&[packed.as_slice(), b"junk"].concat()).contains("the gzip-encoded data"));
}

/// 64 MiB of zeros (65 KiB compressed) under a header of 48 bytes: refused
/// after inflating at most 49 bytes; and a header claiming the largest
/// accepted volume over a tiny stream allocates nothing up front.
#[test]
fn a_zip_bomb_is_refused_without_inflating_it() {
    let bomb = gzip(&vec![0u8; 64 << 20]);
    assert!(bomb.len() < 100_000);
    let started = std::time::Instant::now();
    let error = read("bomb.nrrd", &nrrd("encoding: gzip\n", &bomb))
        .unwrap_err()
        .to_string();
    assert!(
        error.contains("inflates to more than the 48 bytes"),
        "{error}"
    );
    assert!(started.elapsed().as_secs_f64() < 1.0);
    let huge = "NRRD0004\ntype: double\ndimension: 3\nsizes: 2048 1024 1024\nencoding: gzip\nendian: little\n\n";
    let error = read("huge.nrrd", &[huge.as_bytes(), &gzip(&[0u8; 64])].concat())
        .unwrap_err()
        .to_string();
    assert!(
        error.contains("2147483648 voxels, more than the at most 268435456 accepted"),
        "{error}"
    );
    // Allowed as many voxels, the lying header costs only the pages the
    // stream fills: the allocation is zeroed memory, mapped when written.
    let path = scratch("huge-allowed.nrrd");
    std::fs::write(&path, [huge.as_bytes(), &gzip(&[0u8; 64])].concat()).unwrap();
    let all = Limits {
        max_voxels: super::super::MAX_VOXELS,
        data_under: None,
    };
    let error = Volume::read_nrrd_within(&path, &all)
        .unwrap_err()
        .to_string();
    std::fs::remove_file(&path).unwrap();
    assert!(
        error.contains(
            "inflates to only 64 bytes, but [2048, 1024, 1024] voxels of f64 take 17179869184"
        ),
        "{error}"
    );
}

#[test]
fn spacing_space_directions_and_origin_give_the_world_box() {
    let (raw, _) = voxels();
    let volume = |fields: &str| {
        read(
            "geometry.nrrd",
            &nrrd(&format!("encoding: raw\n{fields}"), &raw),
        )
    };
    let plain = volume("").unwrap();
    assert_eq!((plain.spacing, plain.origin), ([1.0; 3], None));
    // No origin: the box starts at 0 and spans the cells, spacing x dims.
    let b = plain.world_bounds();
    assert_eq!((b.min, b.max), ([0.0; 3], [2.0, 3.0, 4.0]));
    let spaced = volume("spacings: 0.5 2 1.25\n").unwrap();
    assert_eq!(spaced.spacing, [0.5, 2.0, 1.25]);
    assert_eq!(spaced.world_bounds().max, [1.0, 6.0, 5.0]);
    // General directions: each vector's length is its axis's spacing; an
    // oblique affine is snapped to the nearest axes (index axis 2 along x,
    // 0 along y, 1 along -z), the box keeping the affine's centre of the
    // volume, origin + M (dims - 1) / 2 = (-85.2, 126.4, -68).
    let oblique = volume(
        "space: right-anterior-superior\nspace directions: (0.6,0.8,0) (0,0,-2) (3, 0, 4)\nspace origin: (-90,126,-72)\n",
    )
    .unwrap();
    assert_eq!(oblique.dims, [4, 2, 3]);
    assert_eq!(oblique.spacing, [5.0, 1.0, 2.0]);
    let o = oblique.orientation.as_ref().unwrap();
    assert_eq!(o.file_axes, "AIR");
    assert!((o.obliquity_degrees - 0.6f64.acos().to_degrees()).abs() < 1e-9);
    let b = oblique.world_bounds();
    let near = |a: [f64; 3], e: [f64; 3]| (0..3).all(|j| (a[j] - e[j]).abs() < 1e-12);
    assert!(near(b.min, [-95.2, 125.4, -71.0]), "{b:?}");
    assert!(near(b.max, [-75.2, 127.4, -65.0]), "{b:?}");
    assert!(b.check().is_ok());
    let error = |fields: &str| volume(fields).unwrap_err().to_string();
    assert!(error("space directions: none (1,0,0) (0,1,0)\n")
        .contains("axis 0 is `none`, a non-spatial axis"));
    assert!(
        error("space directions: (1,0,0) (0,1,0)\n").contains("must give 3 axis vectors, got 2")
    );
    assert!(error("space directions: (1,0,0) (0,1,0) (0,0,1) (1,1,1)\n").contains("got 4"));
    assert!(error("space directions: (1,0,0) (0,0,0) (0,0,1)\n").contains("axis 1's vector"));
    assert!(error("space directions: (1,0,0) (0,nan,0) (0,0,1)\n")
        .contains("\"nan\" is not a finite number"));
    assert!(error("space directions: (1,0,0) (0,1,0 (0,0,1)\n").contains("space directions"));
    assert!(error("spacings: 1 nan 1\n").contains("axis 1's spacing is nan, a non-spatial axis"));
    assert!(
        error("spacings: 1 -2 1\n").contains("axis 1's spacing -2 is not a positive finite number")
    );
    assert!(error("spacings: 1 1\n").contains("must list 3 spacings"));
    assert!(error("spacings: 1 x 1\n").contains("\"x\" is not a number"));
    assert!(
        error("spacings: 1 1 1\nspace directions: (1,0,0) (0,1,0) (0,0,1)\n")
            .contains("allows one of them")
    );
    assert!(error("space origin: (1,2)\n").contains("one vector of 3 coordinates"));
    assert!(error("space origin: (1,2,inf)\n").contains("space origin"));
    assert!(error("byte skip: -1\n").contains("`byte skip: -1` is not supported"));
}

mod hostile {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// A gzip NRRD file mutated anywhere (header or data), cut or
        /// extended: a volume of exactly the header's size, or a named
        /// error; never a panic, never more than the header's data.
        #[test]
        fn a_mutated_gzip_nrrd_is_ok_or_a_named_error(
            edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..6),
            cut in proptest::option::of(any::<prop::sample::Index>()),
            junk in proptest::collection::vec(any::<u8>(), 0..4),
        ) {
            let (raw, _) = voxels();
            let mut bytes = nrrd("encoding: gzip\nspacings: 1 2 3\n", &gzip(&raw));
            for (at, value) in edits {
                let at = at.index(bytes.len());
                bytes[at] ^= value;
            }
            if let Some(cut) = cut {
                bytes.truncate(cut.index(bytes.len() + 1));
            }
            bytes.extend_from_slice(&junk);
            let path = scratch("mutated.nrrd");
            std::fs::write(&path, &bytes).unwrap();
            match Volume::read_nrrd(&path) {
                Ok(volume) => prop_assert_eq!(volume.voxels(), volume.dims.iter().product::<usize>()),
                Err(error) => prop_assert!(error.to_string().contains(&path.display().to_string())),
            }
            std::fs::remove_file(&path).unwrap();
        }
    }
}
