//! What a file that is not a grid file looks like, so that the error can
//! say how to convert it instead of only "bad magic": the formats a user
//! is likely to hand `sgrid` by mistake (a volume, SG++ or Tasmanian text,
//! a compressed file, an image, an archive, a scene, HDF5 or VTK data, an
//! empty file). A gzip file is looked into ([`kind_of_file`]: its first
//! bytes inflated, within a bound) to tell a `.nii.gz` from any other.

/// The SG++ grid type names `Grid::serialize` writes on its first line
/// (SG++ 3.x `Grid.cpp`); any of them means an SG++ grid, even of a basis
/// this build cannot import (the import then names the basis).
const SGPP_TYPES: &[&str] = &[
    "linear",
    "linearStretched",
    "linearL0Boundary",
    "linearBoundary",
    "linearStretchedBoundary",
    "linearTruncatedBoundary",
    "linearClenshawCurtis",
    "linearClenshawCurtisBoundary",
    "linearPeriodic",
    "modlinear",
    "modlinearClenshawCurtis",
    "poly",
    "polyBoundary",
    "polyClenshawCurtis",
    "polyClenshawCurtisBoundary",
    "modpoly",
    "modpolyClenshawCurtis",
    "modWavelet",
    "modBspline",
    "modBsplineClenshawCurtis",
    "bspline",
    "bsplineBoundary",
    "bsplineClenshawCurtis",
    "nakBspline",
    "nakBsplineBoundary",
    "wavelet",
    "waveletBoundary",
    "prewavelet",
    "fundamentalSpline",
    "modFundamentalSpline",
    "squareRoot",
    "periodic",
];

/// How many leading bytes [`kind_of`] looks at (a NIfTI-1 header's magic
/// ends at byte 348).
pub const SNIFF_LEN: usize = 352;
/// Most compressed bytes [`kind_of_file`] reads to inflate the first
/// [`SNIFF_LEN`] bytes of a gzip file.
const GZIP_PEEK: usize = 64 << 10;

/// What a file is, told from its first bytes (not its name).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FileKind {
    /// A sparsecast grid file (its magic, or the start of it) of a 3D grid.
    Grid,
    /// A sparsecast grid file of format version 3: a grid of 2 or 4 to 10
    /// dimensions, which needs reducing to 3D before it can be drawn
    /// ([`super::dimension_of`] says how many).
    NdGrid,
    Nrrd,
    /// A single-file NIfTI-1 or NIfTI-2 volume (`.nii`).
    Nifti,
    /// A gzip-compressed NIfTI volume (`.nii.gz`; told by [`kind_of_file`]).
    NiftiGz,
    /// gzip-compressed data of another kind.
    Gzip,
    /// A file of no bytes.
    Empty,
    Png,
    Jpeg,
    /// A zip archive (a Python wheel, a `.npz`, an office document...).
    Zip,
    Hdf5,
    /// A legacy VTK file (`# vtk DataFile Version`).
    VtkLegacy,
    /// A TOML scene file (a `[table]` or `key = value` first line).
    TomlScene,
    Tasmanian,
    /// SG++'s `Grid::serialize` text.
    SgppGrid,
    /// SG++'s `DataVector` text (coefficients).
    SgppCoefficients,
    Unknown,
}

/// The kind of the file whose first bytes (up to [`SNIFF_LEN`]) are `head`.
pub fn kind_of(head: &[u8]) -> FileKind {
    let magic = &head[..head.len().min(super::MAGIC.len())];
    if !magic.is_empty() && magic == &super::MAGIC[..magic.len()] {
        let version = head
            .get(8..12)
            .map(|v| u32::from_le_bytes(v.try_into().expect("4 bytes")));
        return match version == Some(super::VERSION_ND) {
            true => FileKind::NdGrid,
            false => FileKind::Grid,
        };
    }
    if head.is_empty() {
        return FileKind::Empty;
    }
    if head.starts_with(b"NRRD000") {
        return FileKind::Nrrd;
    }
    if crate::volume::nifti_version(head).is_some() {
        return FileKind::Nifti;
    }
    if head.starts_with(&[0x1f, 0x8b]) {
        return FileKind::Gzip;
    }
    for (magic, kind) in [
        (&b"\x89PNG\r\n\x1a\n"[..], FileKind::Png),
        (b"\xff\xd8\xff", FileKind::Jpeg),
        (b"PK\x03\x04", FileKind::Zip),
        (b"PK\x05\x06", FileKind::Zip),
        (b"\x89HDF\r\n\x1a\n", FileKind::Hdf5),
        (b"# vtk DataFile", FileKind::VtkLegacy),
    ] {
        if head.starts_with(magic) {
            return kind;
        }
    }
    if head.starts_with(b"TSG5") || head.starts_with(b"TASMANIAN SG") {
        return FileKind::Tasmanian;
    }
    let text = std::str::from_utf8(head).unwrap_or_else(|e| {
        std::str::from_utf8(&head[..e.valid_up_to()]).expect("the valid prefix")
    });
    let mut lines = text.lines().map(str::trim);
    let first = lines.next().unwrap_or("");
    if SGPP_TYPES.contains(&first) || (is_identifier(first) && is_sgpp_version_line(lines.next())) {
        return FileKind::SgppGrid;
    }
    if is_toml(text) {
        return FileKind::TomlScene;
    }
    if first.starts_with('[') {
        return FileKind::SgppCoefficients;
    }
    FileKind::Unknown
}

/// The kind of the file `path` (a regular file: [`crate::input`]), a gzip
/// file's told by its first inflated bytes, and its first bytes (at most
/// [`SNIFF_LEN`]).
pub fn kind_of_file(path: &std::path::Path) -> std::io::Result<(FileKind, Vec<u8>)> {
    use std::io::Read;
    let (file, _) = crate::input::open_regular(path)?;
    let mut peek = Vec::with_capacity(GZIP_PEEK);
    file.take(GZIP_PEEK as u64).read_to_end(&mut peek)?;
    let head = peek[..peek.len().min(SNIFF_LEN)].to_vec();
    let kind = kind_of(&head);
    if kind != FileKind::Gzip {
        return Ok((kind, head));
    }
    let mut inflated = Vec::with_capacity(SNIFF_LEN);
    let mut decoder = flate2::read::MultiGzDecoder::new(&peek[..]).take(SNIFF_LEN as u64);
    // A stream cut short by the peek still gives its first bytes.
    let _ = decoder.read_to_end(&mut inflated);
    Ok(match kind_of(&inflated) {
        FileKind::Nifti => (FileKind::NiftiGz, head),
        _ => (FileKind::Gzip, head),
    })
}

/// Whether `text` starts like a TOML scene: its first line that is not a
/// comment is a `[table]` or a `key = value`.
fn is_toml(text: &str) -> bool {
    let Some(line) = text
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with('#'))
    else {
        return false;
    };
    let key = |k: &str| {
        let k = k.trim();
        !k.is_empty()
            && k.chars()
                .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
    };
    match line.strip_prefix('[') {
        Some(table) => table
            .strip_suffix(']')
            .is_some_and(|t| key(t) && t.starts_with(|c: char| c.is_ascii_alphabetic())),
        None => line.split_once('=').is_some_and(|(k, _)| key(k)),
    }
}

/// What the file whose first bytes are `head` looks like, and what to do
/// with it; `None` if it looks like nothing known (or is a grid file).
pub(super) fn foreign(head: &[u8]) -> Option<(&'static str, &'static str)> {
    advice(kind_of(head))
}

/// What a file of `kind` is and what to do with it, for a reader that
/// wants something else; `None` for a grid file or an unknown kind.
pub fn advice(kind: FileKind) -> Option<(&'static str, &'static str)> {
    match kind {
        FileKind::Nrrd => Some((
            "this is a NRRD volume",
            "convert it with `sgrid build --volume FILE --level L -o OUT.sgrid` (or --tolerance T [--adaptive] instead of --level)",
        )),
        FileKind::Nifti | FileKind::NiftiGz => Some((
            "this is a NIfTI volume",
            "render it as it is (`dataset = \"FILE\"` in a scene, `viewer --open FILE`) or convert it with `sgrid build --volume FILE --level L -o OUT.sgrid`",
        )),
        FileKind::Gzip => Some((
            "this file is gzip-compressed (it starts with 1f 8b), and not a NIfTI volume",
            "decompress it first (`gunzip -k FILE`) and give what it holds",
        )),
        FileKind::Empty => Some(("this file is empty", "give a file that holds data")),
        FileKind::Png => Some(("this is a PNG image", "give the data it was rendered from")),
        FileKind::Jpeg => Some(("this is a JPEG image", "give the data it was rendered from")),
        FileKind::Zip => Some((
            "this is a zip archive (or a Python wheel)",
            "extract the data file from it first (`unzip ARCHIVE MEMBER`)",
        )),
        FileKind::Hdf5 => Some((
            "this is an HDF5 file",
            "export the dataset as NRRD or NIfTI (e.g. with h5py and nibabel), then give that",
        )),
        FileKind::VtkLegacy => Some((
            "this is a legacy VTK file",
            "save the image data as NRRD (ParaView: File > Save Data, .nrrd) or NIfTI, then give that",
        )),
        FileKind::TomlScene => Some((
            "this looks like a TOML scene file",
            "render it with `render-node render --scene FILE -o OUT.png`, or run it as a job: `bash scripts/demo.sh --scene FILE`, `sparsecast-remote --scene FILE HOST`",
        )),
        FileKind::Tasmanian => Some((
            "this is a Tasmanian sparse grid",
            "convert it with `sgrid import-tasmanian`",
        )),
        FileKind::SgppGrid => Some((
            "this is an SG++ grid (Grid::serialize text)",
            "convert it with its coefficients: `sgrid import-sgpp GRID ALPHA -o OUT.sgrid`",
        )),
        FileKind::SgppCoefficients => Some((
            "this looks like SG++ coefficients (DataVector text)",
            "convert them with their grid: `sgrid import-sgpp GRID ALPHA -o OUT.sgrid`",
        )),
        FileKind::Grid | FileKind::NdGrid | FileKind::Unknown => None,
    }
}

fn is_identifier(word: &str) -> bool {
    word.starts_with(|c: char| c.is_ascii_lowercase())
        && word.chars().all(|c| c.is_ascii_alphanumeric())
}

/// `version dim points`, three integers (SG++'s second line).
fn is_sgpp_version_line(line: Option<&str>) -> bool {
    let Some(line) = line else { return false };
    let words: Vec<&str> = line.split_whitespace().collect();
    words.len() == 3 && words.iter().all(|w| w.parse::<u64>().is_ok())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_are_told_from_the_first_bytes() {
        assert_eq!(kind_of(b"SPCGRID\x1a\x01\x00"), FileKind::Grid);
        assert_eq!(kind_of(b"SPCGRID\x1a\x02\x00\x00\x00"), FileKind::Grid);
        assert_eq!(
            kind_of(b"SPCGRID\x1a\x03\x00\x00\x00\x00"),
            FileKind::NdGrid
        );
        assert_eq!(kind_of(b"NRRD0004\ntype: float\n"), FileKind::Nrrd);
        assert_eq!(kind_of(b"TSG5p\x03\x00"), FileKind::Tasmanian);
        assert_eq!(kind_of(b"TASMANIAN SG 8.2\n"), FileKind::Tasmanian);
        assert_eq!(kind_of(b"linearBoundary\n3 1\n"), FileKind::SgppGrid);
        assert_eq!(kind_of(b"polyBoundary\n9 3 424\n"), FileKind::SgppGrid);
        assert_eq!(kind_of(b"[0.5, 1.25]"), FileKind::SgppCoefficients);
        assert_eq!(kind_of(b"\x1f\x8b\x08"), FileKind::Gzip);
        assert_eq!(kind_of(b"hello world\n3\n"), FileKind::Unknown);
        assert_eq!(kind_of(b""), FileKind::Empty);
        assert_eq!(kind_of(b"\x89PNG\r\n\x1a\n\0\0"), FileKind::Png);
        assert_eq!(kind_of(b"\xff\xd8\xff\xe0"), FileKind::Jpeg);
        assert_eq!(kind_of(b"PK\x03\x04\x14\0"), FileKind::Zip);
        assert_eq!(kind_of(b"\x89HDF\r\n\x1a\n\0"), FileKind::Hdf5);
        assert_eq!(
            kind_of(b"# vtk DataFile Version 3.0\nball\nBINARY\n"),
            FileKind::VtkLegacy
        );
        assert_eq!(
            kind_of(b"# a scene\n\ndataset = \"x.nii.gz\"\n"),
            FileKind::TomlScene
        );
        assert_eq!(kind_of(b"[view]\nwidth = 64\n"), FileKind::TomlScene);
        assert_eq!(kind_of(b"[-0.5, 1.25]"), FileKind::SgppCoefficients);
        let mut nifti = vec![0u8; 352];
        nifti[..4].copy_from_slice(&348i32.to_be_bytes());
        nifti[344..348].copy_from_slice(b"n+1\0");
        assert_eq!(kind_of(&nifti), FileKind::Nifti);
        let mut nifti2 = vec![0u8; 352];
        nifti2[..4].copy_from_slice(&540i32.to_le_bytes());
        nifti2[4..12].copy_from_slice(b"n+2\0\r\n\x1a\n");
        assert_eq!(kind_of(&nifti2), FileKind::Nifti);
    }
}
