//! What a file that is not a grid file looks like, so that the error can
//! say how to convert it instead of only "bad magic": the formats a user
//! is likely to hand `sgrid` by mistake (a volume, SG++ or Tasmanian text,
//! a compressed file).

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

/// How many leading bytes [`kind_of`] looks at.
pub const SNIFF_LEN: usize = 256;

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
    Gzip,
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
    if head.starts_with(b"NRRD000") {
        return FileKind::Nrrd;
    }
    if head.starts_with(&[0x1f, 0x8b]) {
        return FileKind::Gzip;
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
    if first.starts_with('[') {
        return FileKind::SgppCoefficients;
    }
    FileKind::Unknown
}

/// What the file whose first bytes are `head` looks like, and what to do
/// with it; `None` if it looks like nothing known (or is a grid file).
pub(super) fn foreign(head: &[u8]) -> Option<(&'static str, &'static str)> {
    match kind_of(head) {
        FileKind::Nrrd => Some((
            "this is a NRRD volume",
            "convert it with `sgrid build --volume FILE --level L -o OUT.sgrid` (or --tolerance T [--adaptive] instead of --level)",
        )),
        FileKind::Gzip => Some((
            "this file is gzip-compressed (it starts with 1f 8b)",
            "decompress it first (`gunzip -k FILE`); a NIfTI volume (.nii.gz) needs converting to NRRD, then `sgrid build --volume`",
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
        assert_eq!(kind_of(b""), FileKind::Unknown);
    }
}
