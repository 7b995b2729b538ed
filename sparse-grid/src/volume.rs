//! Uniform volumes, to be resampled onto a sparse grid or rendered as
//! they are: NRRD files (raw or gzip encoding, attached or detached data,
//! with their spacing and origin: `volume/nrrd.rs`), NIfTI-1 and NIfTI-2
//! files (`.nii`, `.nii.gz`: `volume/nifti.rs`), told apart by their first
//! bytes ([`Volume::read_any_within`]), and headerless raw files whose
//! dimensions and sample type the user gives. A file's affine (NIfTI's
//! sform/qform, NRRD's `space directions`) places the voxels in the world,
//! reoriented losslessly into the world's axis order (RAS+ for anatomical
//! data: `volume/orientation.rs`).
//!
//! Voxel `(i, j, k)` of an `n_x x n_y x n_z` volume sits at the centre of
//! its cell, `x = (i + 1/2) / n_x` (NRRD's `cell` centering); between
//! centres the volume is trilinear, beyond the outermost centres constant.
//! The unit cube thus spans the voxels' cells, first to last; in the world
//! it is [`Volume::world_bounds`]. The `linear` basis is zero on the cube's
//! faces, so what the volume holds there is lost; `sgrid build --volume`
//! therefore defaults to `linearBoundary`.
//!
//! Nothing is trusted, and memory is bounded by what the header honestly
//! declares: the header is read within [`MAX_HEADER`] bytes; the voxel
//! count is bounded by [`Limits::max_voxels`] (default
//! [`DEFAULT_MAX_VOXELS`]) before anything is allocated; the voxels are
//! kept in their own sample type ([`samples`]: a u8 voxel takes one byte),
//! read into one allocation of exactly their length; raw data must have
//! exactly that length, and gzip data must inflate to exactly it (the
//! inflater writes into that allocation and is refused at the first byte
//! past it). Only regular files are read ([`crate::input`]), and a
//! detached data file only beside its header or under a directory the
//! user names ([`Limits::data_under`]).

mod compare;
mod field;
mod nifti;
mod nrrd;
mod orientation;
mod samples;

pub use compare::VoxelErrors;
pub use field::{BrickWalk, VoxelField, VoxelWalk, BRICK_CELLS};
pub use nifti::version_of as nifti_version;
pub use orientation::Orientation;

use samples::{each, trilinear, ReadProblem, Samples};
use std::io::Read;
use std::path::{Path, PathBuf};

/// Most bytes of NRRD header read before the data must begin.
pub const MAX_HEADER: usize = 64 * 1024;
/// Most voxels ever accepted (2^31), whatever [`Limits`] say: their byte
/// count in any sample type fits a `usize`.
pub const MAX_VOXELS: u64 = 1 << 31;
/// Most voxels accepted unless the user asks for more (2^28, e.g. 645³:
/// 256 MiB of u8, 1 GiB of f32).
pub const DEFAULT_MAX_VOXELS: u64 = 1 << 28;

/// What a read may cost and reach.
#[derive(Clone, Debug, PartialEq)]
pub struct Limits {
    /// Most voxels read (at most [`MAX_VOXELS`]).
    pub max_voxels: u64,
    /// Where a detached NRRD's data may lie besides its header's directory.
    pub data_under: Option<PathBuf>,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_voxels: DEFAULT_MAX_VOXELS,
            data_under: None,
        }
    }
}

/// Why a volume could not be read, naming the file and the problem.
#[derive(Debug, thiserror::Error)]
pub enum VolumeError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: {problem}")]
    Header { path: String, problem: String },
    #[error("{path}: the data is {actual} bytes, but {dims:?} voxels of {kind} take {expected}")]
    Length {
        path: String,
        dims: [usize; 3],
        kind: SampleType,
        expected: u64,
        actual: u64,
    },
    #[error("{path}: the gzip-encoded data {problem}")]
    Gzip { path: String, problem: String },
    #[error("{path}: voxel {index} is {value}, not a finite number")]
    NonFinite {
        path: String,
        index: usize,
        value: f64,
    },
}

/// How one voxel is stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SampleType {
    U8,
    I8,
    U16,
    I16,
    U32,
    I32,
    F32,
    F64,
}

impl SampleType {
    pub fn size(self) -> usize {
        match self {
            SampleType::U8 | SampleType::I8 => 1,
            SampleType::U16 | SampleType::I16 => 2,
            SampleType::U32 | SampleType::I32 | SampleType::F32 => 4,
            SampleType::F64 => 8,
        }
    }

    /// From a name as NRRD writes it (`uchar`, `short`, `float`, ...) or
    /// as `sgrid` takes it (`u8`, `i16`, `f32`, ...).
    pub fn parse(name: &str) -> Option<Self> {
        Some(match name.trim() {
            "u8" | "uchar" | "unsigned char" | "uint8" | "uint8_t" => SampleType::U8,
            "i8" | "signed char" | "int8" | "int8_t" => SampleType::I8,
            "u16" | "ushort" | "unsigned short" | "uint16" | "uint16_t" => SampleType::U16,
            "i16" | "short" | "signed short" | "int16" | "int16_t" => SampleType::I16,
            "u32" | "uint" | "unsigned int" | "uint32" | "uint32_t" => SampleType::U32,
            "i32" | "int" | "signed int" | "int32" | "int32_t" => SampleType::I32,
            "f32" | "float" => SampleType::F32,
            "f64" | "double" => SampleType::F64,
            _ => return None,
        })
    }
}

impl std::fmt::Display for SampleType {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", format!("{self:?}").to_lowercase())
    }
}

/// A uniform volume, x fastest, its voxels in their own sample type, with
/// its voxel spacing and where its first voxel's centre lies (NRRD's
/// `spacings` or the lengths of its `space directions`, and its `space
/// origin`).
#[derive(Clone, Debug, PartialEq)]
pub struct Volume {
    pub dims: [usize; 3],
    samples: Samples,
    /// The distance between neighbouring voxel centres per axis (world
    /// units, e.g. mm); 1 when the file does not say.
    pub spacing: [f64; 3],
    /// The world position of voxel `(0, 0, 0)`'s centre, if the file gives
    /// one (`space origin`, NIfTI's affine).
    pub origin: Option<[f64; 3]>,
    /// How the file's affine placed the voxels (the index axes run along
    /// the world's: R, A, S for anatomical data), if it has one.
    pub orientation: Option<Orientation>,
}

/// The volume file formats read, told apart by their first bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Nrrd,
    /// NIfTI-1 or NIfTI-2, raw or gzip-compressed.
    Nifti,
}

impl Format {
    /// The volume format of a file of `kind`, if it is one.
    pub fn of(kind: crate::file::FileKind) -> Option<Format> {
        use crate::file::FileKind;
        match kind {
            FileKind::Nrrd => Some(Format::Nrrd),
            FileKind::Nifti | FileKind::NiftiGz => Some(Format::Nifti),
            _ => None,
        }
    }

    /// The volume format of the file `path`, if it is a volume (a regular
    /// file, told by its first bytes).
    pub fn of_file(path: &Path) -> Result<Option<Format>, VolumeError> {
        let (kind, _) = crate::file::kind_of_file(path).map_err(io(path))?;
        Ok(Self::of(kind))
    }
}

impl Volume {
    /// A volume of unit spacing and no origin.
    ///
    /// # Panics
    /// If `values` does not hold one value per voxel of `dims`.
    pub fn new(dims: [usize; 3], values: Vec<f64>) -> Self {
        Self::of_samples(dims, Samples::F64(values))
    }

    /// A volume of unit spacing and no origin whose voxels are stored as
    /// `kind`; `None` unless every value is exactly one of `kind` (and
    /// finite).
    ///
    /// # Panics
    /// If `values` does not hold one value per voxel of `dims`.
    pub fn of_type(dims: [usize; 3], values: &[f64], kind: SampleType) -> Option<Self> {
        if values.iter().any(|v| !v.is_finite()) {
            return None;
        }
        Samples::of_f64(kind, values).map(|samples| Self::of_samples(dims, samples))
    }

    fn of_samples(dims: [usize; 3], samples: Samples) -> Self {
        assert_eq!(
            samples.len(),
            dims.iter().product::<usize>(),
            "one value per voxel of {dims:?}"
        );
        Volume {
            dims,
            samples,
            spacing: [1.0; 3],
            origin: None,
            orientation: None,
        }
    }

    /// A volume file of any format read (NRRD, NIfTI), told apart by its
    /// first bytes; any other file is refused naming what it is.
    pub fn read_any_within(path: &Path, limits: &Limits) -> Result<Volume, VolumeError> {
        match Self::format(path)? {
            Format::Nrrd => Self::read_nrrd_within(path, limits),
            Format::Nifti => Self::read_nifti_within(path, limits),
        }
    }

    /// The files [`Volume::read_any_within`] reads for `path` (an NRRD's
    /// detached data file too).
    pub fn files(path: &Path, limits: &Limits) -> Result<Vec<PathBuf>, VolumeError> {
        match Self::format(path)? {
            Format::Nrrd => Self::nrrd_files(path, limits),
            Format::Nifti => Ok(vec![path.to_path_buf()]),
        }
    }

    /// The format of the volume file `path`, or an error naming what it
    /// is instead.
    fn format(path: &Path) -> Result<Format, VolumeError> {
        let (kind, head) = crate::file::kind_of_file(path).map_err(io(path))?;
        Format::of(kind).ok_or_else(|| VolumeError::Header {
            path: path.display().to_string(),
            problem: match crate::file::advice(kind) {
                Some((what, todo)) => format!("not a volume: {what}; {todo}"),
                None => format!(
                    "not a volume file (NRRD or NIfTI): it starts with {:02x?}",
                    &head[..head.len().min(8)]
                ),
            },
        })
    }

    /// What the user should know about how the volume was read (an oblique
    /// affine snapped to the axes).
    pub fn notes(&self) -> Vec<String> {
        self.orientation
            .iter()
            .filter_map(Orientation::note)
            .collect()
    }

    /// The number of voxels.
    pub fn voxels(&self) -> usize {
        self.samples.len()
    }

    /// How the voxels are stored (as the file stores them).
    pub fn sample_type(&self) -> SampleType {
        self.samples.sample_type()
    }

    /// The voxels' values, x fastest.
    pub fn values(&self) -> impl Iterator<Item = f64> + '_ {
        self.values_in(0..self.voxels())
    }

    /// The values of the voxels with indices in `range` (x fastest).
    pub fn values_in(&self, range: std::ops::Range<usize>) -> impl Iterator<Item = f64> + '_ {
        range.map(|index| self.samples.get(index))
    }

    /// The smallest and largest voxel value.
    pub fn value_range(&self) -> (f64, f64) {
        each!(&self.samples, v => v.iter().fold(
            (f64::INFINITY, f64::NEG_INFINITY),
            |(low, high), &s| {
                let s = samples::Sample::to_f64(s);
                (low.min(s), high.max(s))
            }
        ))
    }

    /// Where the unit cube the volume is resampled on lies in the world.
    /// The cube spans the voxels' *cells* ([`Volume::sample`]: voxel `i`'s
    /// centre at `(i + 1/2) / n`), so the box is `spacing x dims` wide and
    /// starts half a voxel before the first centre: at `origin - spacing /
    /// 2`, or at 0 without an origin. The voxels are in the world's axis
    /// order ([`orientation`]); an oblique affine's rotation is dropped
    /// (the box keeps its centre: [`Orientation::note`]).
    pub fn world_bounds(&self) -> crate::file::WorldBounds {
        let min: [f64; 3] = std::array::from_fn(|j| match self.origin {
            Some(origin) => origin[j] - 0.5 * self.spacing[j],
            None => 0.0,
        });
        crate::file::WorldBounds {
            min,
            max: std::array::from_fn(|j| min[j] + self.spacing[j] * self.dims[j] as f64),
        }
    }

    /// The centre of voxel `(i, j, k)` in the unit cube, as [`Volume::sample`]
    /// places it.
    pub fn voxel_centre(&self, voxel: [usize; 3]) -> [f64; 3] {
        std::array::from_fn(|j| (voxel[j] as f64 + 0.5) / self.dims[j] as f64)
    }

    /// The volume's trilinear interpolant at `x` in the unit cube.
    pub fn sample(&self, x: [f64; 3]) -> f64 {
        each!(&self.samples, v => trilinear(v, self.dims, x))
    }

    /// A headerless raw file of `dims` voxels of `kind`, x fastest, within
    /// the default [`Limits`].
    pub fn read_raw(
        path: &Path,
        dims: [usize; 3],
        kind: SampleType,
        big_endian: bool,
    ) -> Result<Volume, VolumeError> {
        Self::read_raw_within(path, dims, kind, big_endian, &Limits::default())
    }

    /// [`Volume::read_raw`] within `limits`.
    pub fn read_raw_within(
        path: &Path,
        dims: [usize; 3],
        kind: SampleType,
        big_endian: bool,
        limits: &Limits,
    ) -> Result<Volume, VolumeError> {
        let name = path.display().to_string();
        let count = check_dims(&name, dims, limits)?;
        let (mut file, actual) = crate::input::open_regular(path).map_err(io(path))?;
        read_samples(&name, &mut file, actual, dims, count, kind, big_endian)
    }
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> VolumeError + '_ {
    move |source| VolumeError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// The voxel count of `dims`, if each side is at least 1, the product does
/// not overflow and it is within `limits` (and so at most [`MAX_VOXELS`]:
/// the byte count of any sample type fits in a `u64` and a `usize`, too).
fn check_dims(path: &str, dims: [usize; 3], limits: &Limits) -> Result<usize, VolumeError> {
    let problem = |why: String| VolumeError::Header {
        path: path.into(),
        problem: format!("sizes {} {} {}: {why}", dims[0], dims[1], dims[2]),
    };
    if let Some(axis) = dims.iter().position(|&d| d == 0) {
        return Err(problem(format!(
            "the {} size is 0, but each side must be at least 1",
            ["x", "y", "z"][axis]
        )));
    }
    let voxels = dims.iter().try_fold(1u64, |product, &d| {
        product.checked_mul(u64::try_from(d).ok()?)
    });
    let limit = limits.max_voxels.min(MAX_VOXELS);
    let raise = if limit < MAX_VOXELS {
        format!(" (--max-voxels raises it, up to {MAX_VOXELS})")
    } else {
        String::new()
    };
    match voxels {
        Some(voxels) if voxels <= limit => Ok(voxels as usize),
        Some(voxels) => Err(problem(format!(
            "{voxels} voxels, more than the at most {limit} accepted{raise}"
        ))),
        None => Err(problem(format!(
            "their product overflows 64 bits, far more than the at most {limit} voxels accepted"
        ))),
    }
}

/// Exactly `count` voxels of `kind` from `reader`, which holds `available`
/// bytes (checked before anything is allocated).
fn read_samples(
    path: &str,
    reader: &mut impl std::io::Read,
    available: u64,
    dims: [usize; 3],
    count: usize,
    kind: SampleType,
    big_endian: bool,
) -> Result<Volume, VolumeError> {
    let length = (count * kind.size()) as u64;
    let wrong_length = |actual| VolumeError::Length {
        path: path.into(),
        dims,
        kind,
        expected: length,
        actual,
    };
    if available != length {
        return Err(wrong_length(available));
    }
    let mut reader = reader.take(available);
    match Samples::read(path, &mut reader, kind, count, big_endian) {
        Ok(samples) => Ok(Volume::of_samples(dims, samples)),
        Err(ReadProblem::Short { filled }) => Err(wrong_length(filled as u64)),
        Err(ReadProblem::Long) => Err(wrong_length(length + 1)),
        Err(ReadProblem::Io { source, .. }) => Err(VolumeError::Io {
            path: path.into(),
            source,
        }),
        Err(ReadProblem::Invalid(e)) => Err(e),
    }
}

/// Reads exactly `count` samples of `kind` from the inflating `decoder`
/// (one allocation of their length): the inflater writes into it and is
/// refused at the first byte past it, so a stream that would inflate to
/// gigabytes (a zip bomb) costs no more memory than the header's honest
/// volume, and one that ends early is named.
fn read_inflated(
    path: &str,
    decoder: &mut impl Read,
    dims: [usize; 3],
    count: usize,
    kind: SampleType,
    big_endian: bool,
) -> Result<Samples, VolumeError> {
    let expected = count * kind.size();
    let problem = |problem: String| VolumeError::Gzip {
        path: path.into(),
        problem,
    };
    Samples::read(path, decoder, kind, count, big_endian).map_err(|why| match why {
        ReadProblem::Short { filled } => problem(format!(
            "inflates to only {filled} bytes, but {dims:?} voxels of {kind} take {expected}"
        )),
        ReadProblem::Long => problem(format!(
            "inflates to more than the {expected} bytes that {dims:?} voxels of {kind} take"
        )),
        ReadProblem::Io { filled, source } => problem(format!(
            "is cut off or corrupt after {filled} of its {expected} bytes: {source}"
        )),
        ReadProblem::Invalid(e) => e,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn scratch(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("sgrid-volume-{}-{name}", std::process::id()))
    }

    #[test]
    fn trilinear_between_cell_centres_constant_beyond() {
        // 2 x 1 x 1: centres at x = 1/4 (value 0) and 3/4 (value 8).
        let volume = Volume::new([2, 1, 1], vec![0.0, 8.0]);
        assert_eq!(volume.sample([0.25, 0.5, 0.5]), 0.0);
        assert_eq!(volume.sample([0.5, 0.1, 0.9]), 4.0);
        assert_eq!(volume.sample([0.75, 0.5, 0.5]), 8.0);
        assert_eq!(volume.sample([1.0, 0.5, 0.5]), 8.0);
        assert_eq!(volume.sample([0.0, 0.5, 0.5]), 0.0);
        // A linear field is reproduced exactly between centres.
        let n = 5;
        let values = (0..n * n * n)
            .map(|v| {
                let (i, j, k) = (v % n, v / n % n, v / (n * n));
                (i + 2 * j + 3 * k) as f64
            })
            .collect();
        let volume = Volume::new([n; 3], values);
        let x = [0.37, 0.52, 0.61];
        let expected: f64 = (0..3)
            .map(|j| (j + 1) as f64 * (x[j] * n as f64 - 0.5))
            .sum();
        assert!((volume.sample(x) - expected).abs() < 1e-12);
    }

    #[test]
    fn nrrd_attached_and_detached_and_raw_read_the_same_voxels() {
        let voxels: Vec<u16> = (0..24).map(|v| v * 1000).collect();
        let bytes: Vec<u8> = voxels.iter().flat_map(|v| v.to_be_bytes()).collect();
        let header = "NRRD0004\n# made by a test\ntype: ushort\ndimension: 3\nsizes: 2 3 4\nencoding: raw\nendian: big\n";
        let attached = scratch("attached.nrrd");
        std::fs::write(&attached, [header.as_bytes(), b"\n", &bytes].concat()).unwrap();
        let raw = scratch("data.raw");
        std::fs::write(&raw, &bytes).unwrap();
        let detached = scratch("detached.nhdr");
        let data_name = raw.file_name().unwrap().to_str().unwrap();
        std::fs::write(&detached, format!("{header}data file: {data_name}\n\n")).unwrap();
        let expected = Volume::new([2, 3, 4], voxels.iter().map(|&v| v as f64).collect());
        assert_eq!(Volume::read_nrrd(&attached).unwrap(), expected);
        assert_eq!(Volume::read_nrrd(&detached).unwrap(), expected);
        assert_eq!(
            Volume::read_raw(&raw, [2, 3, 4], SampleType::U16, true).unwrap(),
            expected
        );
        for path in [attached, detached, raw] {
            std::fs::remove_file(path).unwrap();
        }
    }

    /// Sizes whose product overflows 64 bits (2^63 + 1 times 8 wraps to 8)
    /// once passed the voxel limit and indexed past the data; now both
    /// paths refuse them by their sizes, before reading any data.
    #[test]
    fn sizes_whose_product_overflows_are_refused_by_name() {
        let huge = 9_223_372_036_854_775_809usize;
        let path = scratch("overflow.nrrd");
        let header = format!(
            "NRRD0004\ntype: float\ndimension: 3\nsizes: {huge} 8 1\nencoding: raw\nendian: little\n\n"
        );
        // The data a wrapped product of 8 voxels would have wanted.
        std::fs::write(&path, [header.as_bytes(), &[0u8; 32]].concat()).unwrap();
        let error = Volume::read_nrrd(&path).unwrap_err().to_string();
        assert!(error.contains(&format!("sizes {huge} 8 1")), "{error}");
        assert!(error.contains("overflows"), "{error}");
        let raw = scratch("overflow.raw");
        std::fs::write(&raw, [0u8; 32]).unwrap();
        for dims in [
            [huge, 8, 1],
            [8, 1, huge],
            [1 << 32, 1 << 32, 1],
            [usize::MAX; 3],
        ] {
            let error = Volume::read_raw(&raw, dims, SampleType::F32, false)
                .unwrap_err()
                .to_string();
            let named = format!("sizes {} {} {}", dims[0], dims[1], dims[2]);
            assert!(error.contains(&named), "{error}");
            assert!(error.contains("overflows"), "{error}");
        }
        // Large without overflow: the count is named against the limit.
        let error = Volume::read_raw(&raw, [1 << 20, 1 << 20, 1], SampleType::U8, false)
            .unwrap_err()
            .to_string();
        assert!(
            error.contains("1099511627776 voxels, more than the at most 268435456 accepted (--max-voxels raises it, up to 2147483648)"),
            "{error}"
        );
        // The user's bound is never raised past MAX_VOXELS.
        let anything = Limits {
            max_voxels: u64::MAX,
            data_under: None,
        };
        let error = Volume::read_raw_within(
            &raw,
            [1 << 20, 1 << 20, 1],
            SampleType::U8,
            false,
            &anything,
        )
        .unwrap_err()
        .to_string();
        assert!(
            error.contains("1099511627776 voxels, more than the at most 2147483648 accepted"),
            "{error}"
        );
        // Zero sizes, in either path and on any axis.
        for (axis, dims) in [("x", [0, 2, 2]), ("y", [2, 0, 2]), ("z", [2, 2, 0])] {
            let error = Volume::read_raw(&raw, dims, SampleType::U8, false)
                .unwrap_err()
                .to_string();
            assert!(error.contains(&format!("the {axis} size is 0")), "{error}");
            let sizes = format!("{} {} {}", dims[0], dims[1], dims[2]);
            std::fs::write(&path, header.replace(&format!("{huge} 8 1"), &sizes)).unwrap();
            let error = Volume::read_nrrd(&path).unwrap_err().to_string();
            assert!(
                error.contains(&format!("sizes {sizes}: the {axis} size is 0")),
                "{error}"
            );
        }
        // The largest accepted count still reads its (checked) length.
        let error = Volume::read_raw_within(
            &raw,
            [1 << 11, 1 << 10, 1 << 10],
            SampleType::F64,
            false,
            &anything,
        )
        .unwrap_err()
        .to_string();
        assert!(error.contains("take 17179869184"), "{error}");
        for file in [path, raw] {
            std::fs::remove_file(file).unwrap();
        }
    }

    #[test]
    fn bad_volumes_are_refused_with_the_problem_named() {
        let path = scratch("bad.nrrd");
        let error = |content: &[u8]| {
            std::fs::write(&path, content).unwrap();
            Volume::read_nrrd(&path).unwrap_err().to_string()
        };
        let good =
            "NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2 2\nencoding: raw\nendian: little\n\n";
        let data = [0u8; 32];
        assert!(error(b"P6\n").contains("not an NRRD file"));
        assert!(error(good.replace("float", "quaternion").as_bytes()).contains("unsupported type"));
        assert!(error(good.replace("dimension: 3", "dimension: 2").as_bytes()).contains("not 3"));
        assert!(error(good.replace("raw", "ascii").as_bytes()).contains("unu save -e gzip"));
        assert!(error(good.replace("2 2 2", "0 2 2").as_bytes()).contains("at least 1"));
        assert!(error(good.replace("2 2 2", "99999 99999 99999").as_bytes()).contains("at most"));
        assert!(error(&[good.as_bytes(), &data[..31]].concat()).contains("31 bytes"));
        assert!(error(good.trim_end().as_bytes()).contains("no end of header"));
        let mut nan = data;
        nan[4..8].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(error(&[good.as_bytes(), &nan].concat()).contains("voxel 1 is NaN"));
        std::fs::remove_file(&path).unwrap();
        let missing = Volume::read_raw(
            Path::new("/nonexistent.raw"),
            [1, 1, 1],
            SampleType::U8,
            false,
        );
        assert!(missing
            .unwrap_err()
            .to_string()
            .contains("/nonexistent.raw"));
    }
}
