//! NIfTI-1 and NIfTI-2 volumes (<https://nifti.nimh.nih.gov/nifti-1>),
//! single-file `.nii`, raw or gzip-compressed (`.nii.gz`), in either byte
//! order (told from `sizeof_hdr`).
//!
//! Read here, not with the `nifti` crate: that crate inflates a `.nii.gz`
//! into memory before looking at the header, so a small file declaring
//! 2^31 voxels (a gzip bomb) costs gigabytes; here the 348- or 540-byte
//! header is checked against [`Limits`] first and the voxels inflate into
//! one allocation of exactly their length, as NRRD's do (one byte more is
//! refused).
//!
//! What is read: `dim` (3-D; a 4th to 7th dimension of size 1 is fine, a
//! series of volumes is refused by name), `datatype` (u8, i8, u16, i16,
//! u32, i32, f32, f64; others refused by name), `vox_offset`, `scl_slope`
//! and `scl_inter` (slope 0 means none; scaled voxels are kept as f64),
//! and the placement: the sform where `sform_code > 0`, else the qform
//! where `qform_code > 0`, else `pixdim` alone (the NIfTI-1 spec's
//! method 1, origin 0; nibabel instead centres such a volume and flips x).
//! The world is RAS+, the voxels are reoriented into it
//! ([`super::orientation`]). Tested against nibabel in
//! `tests/nifti.rs` (fixtures by `scripts/nifti-fixtures.py`).

use super::orientation::{Affine, Space};
use super::{check_dims, io, read_inflated, read_samples, Limits, SampleType, Volume};
use super::{Samples, VolumeError};
use std::io::{Read, Seek};
use std::path::Path;

/// NIfTI-1's header length (`sizeof_hdr`) and where its magic lies.
const NIFTI1_LEN: usize = 348;
/// NIfTI-2's header length.
const NIFTI2_LEN: usize = 540;
/// Most bytes between the header and the voxels (extensions) read
/// through in a `.nii.gz`, where the file's length does not bound them.
const MAX_EXTENSIONS: u64 = 64 << 20;

/// Whether `head` (a file's first bytes, inflated if gzip) starts a
/// NIfTI-1 or NIfTI-2 header: its version, if so (a NIfTI-1 `sizeof_hdr`
/// in a head shorter than the header counts: a truncated file).
pub fn version_of(head: &[u8]) -> Option<u8> {
    let size = head.get(..4)?;
    let size = [
        i32::from_le_bytes(size.try_into().ok()?),
        i32::from_be_bytes(size.try_into().ok()?),
    ];
    if size.contains(&(NIFTI2_LEN as i32)) && head.get(4..8) == Some(b"n+2\0") {
        return Some(2);
    }
    // A file cut short inside the header is one, for the reader to name.
    let magic = head.get(344..348).unwrap_or(b"n+1\0");
    (size.contains(&(NIFTI1_LEN as i32)) && (magic == b"n+1\0" || magic == b"ni1\0")).then_some(1)
}

/// A NIfTI header's fields this reader uses, in either version.
struct Header {
    version: u8,
    big_endian: bool,
    dim: [i64; 8],
    datatype: i16,
    pixdim: [f64; 8],
    vox_offset: f64,
    scl_slope: f64,
    scl_inter: f64,
    qform_code: i32,
    sform_code: i32,
    quatern: [f64; 3],
    qoffset: [f64; 3],
    srow: [[f64; 4]; 3],
}

/// Reads numbers of a header at their offsets, in its byte order.
struct Fields<'a> {
    bytes: &'a [u8],
    big_endian: bool,
}

impl Fields<'_> {
    fn get<const N: usize>(&self, at: usize) -> [u8; N] {
        let mut b: [u8; N] = self.bytes[at..at + N]
            .try_into()
            .expect("inside the header");
        if self.big_endian {
            b.reverse();
        }
        b
    }
    fn i16(&self, at: usize) -> i16 {
        i16::from_le_bytes(self.get(at))
    }
    fn i32(&self, at: usize) -> i32 {
        i32::from_le_bytes(self.get(at))
    }
    fn i64(&self, at: usize) -> i64 {
        i64::from_le_bytes(self.get(at))
    }
    fn f32(&self, at: usize) -> f64 {
        f32::from_le_bytes(self.get(at)) as f64
    }
    fn f64(&self, at: usize) -> f64 {
        f64::from_le_bytes(self.get(at))
    }
    /// `N` float32 numbers from `at` on.
    fn f32s<const N: usize>(&self, at: usize) -> [f64; N] {
        std::array::from_fn(|i| self.f32(at + 4 * i))
    }
    /// `N` float64 numbers from `at` on.
    fn f64s<const N: usize>(&self, at: usize) -> [f64; N] {
        std::array::from_fn(|i| self.f64(at + 8 * i))
    }
}

impl Header {
    /// The header in `bytes` (at least its `sizeof_hdr` bytes, checked by
    /// the caller with [`version_of`]).
    fn parse(bytes: &[u8], version: u8) -> Header {
        let wanted = if version == 2 { NIFTI2_LEN } else { NIFTI1_LEN } as i32;
        let big_endian = i32::from_le_bytes(bytes[..4].try_into().expect("4 bytes")) != wanted;
        let f = Fields { bytes, big_endian };
        if version == 1 {
            Header {
                version,
                big_endian,
                dim: std::array::from_fn(|i| f.i16(40 + 2 * i) as i64),
                datatype: f.i16(70),
                pixdim: f.f32s(76),
                vox_offset: f.f32(108),
                scl_slope: f.f32(112),
                scl_inter: f.f32(116),
                qform_code: f.i16(252) as i32,
                sform_code: f.i16(254) as i32,
                quatern: f.f32s(256),
                qoffset: f.f32s(268),
                srow: [f.f32s(280), f.f32s(296), f.f32s(312)],
            }
        } else {
            Header {
                version,
                big_endian,
                dim: std::array::from_fn(|i| f.i64(16 + 8 * i)),
                datatype: f.i16(12),
                pixdim: f.f64s(104),
                vox_offset: f.i64(168) as f64,
                scl_slope: f.f64(176),
                scl_inter: f.f64(184),
                qform_code: f.i32(344),
                sform_code: f.i32(348),
                quatern: f.f64s(352),
                qoffset: f.f64s(376),
                srow: [f.f64s(400), f.f64s(432), f.f64s(464)],
            }
        }
    }

    fn len(&self) -> usize {
        if self.version == 2 {
            NIFTI2_LEN
        } else {
            NIFTI1_LEN
        }
    }

    /// The three spatial sizes, checked: 3-D, a later dimension of size 1
    /// at most.
    fn dims(&self) -> Result<[usize; 3], String> {
        let rank = self.dim[0];
        if !(1..=7).contains(&rank) {
            return Err(format!(
                "dim[0] is {rank}, not a number of dimensions from 1 to 7"
            ));
        }
        for i in 1..=rank as usize {
            if self.dim[i] < 1 {
                return Err(format!(
                    "dim[{i}] is {}, but each size must be at least 1",
                    self.dim[i]
                ));
            }
        }
        if let Some(i) = (4..=rank as usize).find(|&i| self.dim[i] > 1) {
            return Err(format!(
                "dim[{i}] is {}: a series of {} volumes; this build reads one 3-D volume (take one first, e.g. `fslroi IN OUT 0 1`)",
                self.dim[i], self.dim[i]
            ));
        }
        let size = |i: usize| -> Result<usize, String> {
            if i > rank as usize {
                return Ok(1);
            }
            usize::try_from(self.dim[i])
                .map_err(|_| format!("dim[{i}] is {}, too large", self.dim[i]))
        };
        Ok([size(1)?, size(2)?, size(3)?])
    }

    /// The sample type of `datatype`, or why it is not read.
    fn kind(&self) -> Result<SampleType, String> {
        Ok(match self.datatype {
            2 => SampleType::U8,
            4 => SampleType::I16,
            8 => SampleType::I32,
            16 => SampleType::F32,
            64 => SampleType::F64,
            256 => SampleType::I8,
            512 => SampleType::U16,
            768 => SampleType::U32,
            other => {
                let name = match other {
                    1 => "binary (1 bit)",
                    32 => "complex64",
                    128 => "RGB24",
                    1024 => "int64",
                    1280 => "uint64",
                    1536 => "float128",
                    1792 => "complex128",
                    2048 => "complex256",
                    2304 => "RGBA32",
                    _ => "unknown",
                };
                return Err(format!(
                    "datatype {other} ({name}) is not read: this build reads uint8, int8, uint16, int16, uint32, int32, float32 and float64 voxels"
                ));
            }
        })
    }

    /// Where the voxels start, checked: whole, not inside the header.
    fn offset(&self) -> Result<u64, String> {
        let v = self.vox_offset;
        let least = self.len() as f64;
        if !(v.is_finite() && v.fract() == 0.0 && v >= least && v <= u64::MAX as f64 / 2.0) {
            return Err(format!(
                "vox_offset {v} is not a whole number of bytes from {least} on (past the header)"
            ));
        }
        Ok(v as u64)
    }

    /// The scaling `value = raw * slope + inter`, if any (slope 0 or the
    /// identity means none).
    fn scaling(&self) -> Result<Option<(f64, f64)>, String> {
        let (slope, inter) = (self.scl_slope, self.scl_inter);
        if slope == 0.0 || (slope == 1.0 && inter == 0.0) {
            return Ok(None);
        }
        if !(slope.is_finite() && inter.is_finite()) {
            return Err(format!(
                "scl_slope {slope} and scl_inter {inter} are not finite"
            ));
        }
        Ok(Some((slope, inter)))
    }

    /// The affine from voxel indices to RAS+ world, and what gave it.
    fn affine(&self) -> Result<(Affine, &'static str), String> {
        if self.sform_code > 0 {
            let s = &self.srow;
            let matrix = std::array::from_fn(|r| [s[r][0], s[r][1], s[r][2]]);
            let origin = std::array::from_fn(|r| s[r][3]);
            return Ok((Affine { matrix, origin }, "sform"));
        }
        let pixdim = [self.pixdim[1], self.pixdim[2], self.pixdim[3]];
        if let Some(i) = pixdim.iter().position(|p| !(p.is_finite() && *p > 0.0)) {
            return Err(format!(
                "pixdim[{}] is {}, not a positive voxel size",
                i + 1,
                pixdim[i]
            ));
        }
        if self.qform_code > 0 {
            let [b, c, d] = self.quatern;
            let a2 = 1.0 - (b * b + c * c + d * d);
            // A rounding below 0 is a rotation by 180 degrees.
            let a = if a2 < 1e-7 { 0.0 } else { a2.sqrt() };
            let rotation = [
                [
                    a * a + b * b - c * c - d * d,
                    2.0 * (b * c - a * d),
                    2.0 * (b * d + a * c),
                ],
                [
                    2.0 * (b * c + a * d),
                    a * a + c * c - b * b - d * d,
                    2.0 * (c * d - a * b),
                ],
                [
                    2.0 * (b * d - a * c),
                    2.0 * (c * d + a * b),
                    a * a + d * d - c * c - b * b,
                ],
            ];
            let qfac = if self.pixdim[0] < 0.0 { -1.0 } else { 1.0 };
            let scale = [pixdim[0], pixdim[1], qfac * pixdim[2]];
            let matrix =
                std::array::from_fn(|r| std::array::from_fn(|c| rotation[r][c] * scale[c]));
            return Ok((
                Affine {
                    matrix,
                    origin: self.qoffset,
                },
                "qform",
            ));
        }
        let matrix =
            std::array::from_fn(|r| std::array::from_fn(|c| if r == c { pixdim[r] } else { 0.0 }));
        Ok((
            Affine {
                matrix,
                origin: [0.0; 3],
            },
            "pixdim",
        ))
    }
}

impl Volume {
    /// A single-file NIfTI-1 or NIfTI-2 volume (`.nii`, or `.nii.gz`:
    /// told from the first bytes), within the default [`Limits`].
    pub fn read_nifti(path: &Path) -> Result<Volume, VolumeError> {
        Self::read_nifti_within(path, &Limits::default())
    }

    /// [`Volume::read_nifti`] within `limits`.
    pub fn read_nifti_within(path: &Path, limits: &Limits) -> Result<Volume, VolumeError> {
        let name = path.display().to_string();
        let problem = |problem: String| VolumeError::Header {
            path: name.clone(),
            problem,
        };
        let (mut file, total) = crate::input::open_regular(path).map_err(io(path))?;
        let mut magic = [0u8; 2];
        let gzip = file.read_exact(&mut magic).is_ok() && magic == [0x1f, 0x8b];
        file.rewind().map_err(io(path))?;
        let mut decoder;
        let reader: &mut dyn Read = if gzip {
            decoder = flate2::read::MultiGzDecoder::new(std::io::BufReader::new(&mut file));
            &mut decoder
        } else {
            &mut file
        };
        let corrupt = |e: std::io::Error| match gzip {
            true => VolumeError::Gzip {
                path: name.clone(),
                problem: format!("is corrupt in the NIfTI header: {e}"),
            },
            false => VolumeError::Io {
                path: name.clone(),
                source: e,
            },
        };
        // sizeof_hdr says how long the header is; nothing past it is read.
        let mut head = vec![0u8; NIFTI2_LEN];
        let mut read = read_up_to(reader, &mut head[..4]).map_err(corrupt)?;
        let size = |b: &[u8]| -> Option<usize> {
            let b: [u8; 4] = b.try_into().ok()?;
            [i32::from_le_bytes(b), i32::from_be_bytes(b)]
                .into_iter()
                .find_map(|s| {
                    [NIFTI1_LEN, NIFTI2_LEN]
                        .into_iter()
                        .find(|&l| l as i32 == s)
                })
        };
        let Some(length) = size(&head[..read]) else {
            return Err(problem(
                "not a NIfTI volume (sizeof_hdr is neither 348 nor 540)".into(),
            ));
        };
        read += read_up_to(reader, &mut head[4..length]).map_err(corrupt)?;
        let head = &head[..read];
        if read < length {
            return Err(problem(format!(
                "the file ends inside its NIfTI header: {read} of its {length} bytes"
            )));
        }
        let version = version_of(head).ok_or_else(|| {
            problem("not a single-file NIfTI-1 or NIfTI-2 volume (no n+1 or n+2 magic)".into())
        })?;
        let header = Header::parse(head, version);
        if version == 1 && head[344..348] == *b"ni1\0" {
            return Err(problem(
                "a NIfTI-1 header of a .hdr/.img pair (magic ni1): convert it to one .nii file first".into(),
            ));
        }
        let dims = header.dims().map_err(&problem)?;
        let count = check_dims(&name, dims, limits)?;
        let kind = header.kind().map_err(&problem)?;
        let scaling = header.scaling().map_err(&problem)?;
        let (affine, source) = header.affine().map_err(&problem)?;
        let offset = header.offset().map_err(&problem)?;
        let big_endian = header.big_endian;
        let volume = if gzip {
            // The header's bytes are read; skip to the voxels.
            let skip = offset - read as u64;
            if offset > MAX_EXTENSIONS {
                return Err(problem(format!(
                    "vox_offset {offset} puts the voxels more than {MAX_EXTENSIONS} bytes into the inflated file"
                )));
            }
            let skipped = std::io::copy(&mut (&mut *reader).take(skip), &mut std::io::sink())
                .map_err(|e| VolumeError::Gzip {
                    path: name.clone(),
                    problem: format!("is corrupt before the voxels: {e}"),
                })?;
            if skipped < skip {
                return Err(problem(format!(
                    "vox_offset {offset} lies past the end of the inflated file ({} bytes)",
                    read as u64 + skipped
                )));
            }
            let samples = read_inflated(&name, &mut &mut *reader, dims, count, kind, big_endian)?;
            Volume::of_samples(dims, samples)
        } else {
            if offset > total {
                return Err(problem(format!(
                    "vox_offset {offset} lies past the end of the file ({total} bytes)"
                )));
            }
            file.seek(std::io::SeekFrom::Start(offset))
                .map_err(io(path))?;
            read_samples(
                &name,
                &mut file,
                total - offset,
                dims,
                count,
                kind,
                big_endian,
            )?
        };
        let volume = match scaling {
            None => volume,
            Some((slope, inter)) => volume.scaled(&name, slope, inter)?,
        };
        volume
            .placed(&affine, Space::Ras, source)
            .map_err(|why| problem(format!("the {source}: {why}")))
    }

    /// The voxels as f64 `raw * slope + inter`, each checked finite.
    fn scaled(self, name: &str, slope: f64, inter: f64) -> Result<Volume, VolumeError> {
        let values: Vec<f64> = self.values().map(|v| v * slope + inter).collect();
        if let Some(index) = values.iter().position(|v| !v.is_finite()) {
            return Err(VolumeError::NonFinite {
                path: name.into(),
                index,
                value: values[index],
            });
        }
        Ok(Volume::of_samples(self.dims, Samples::F64(values)))
    }
}

/// Reads into `buffer` until it is full or the reader ends: how much.
fn read_up_to(reader: &mut dyn Read, buffer: &mut [u8]) -> std::io::Result<usize> {
    let mut filled = 0;
    while filled < buffer.len() {
        match reader.read(&mut buffer[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}
