//! NRRD volumes (<https://teem.sourceforge.net/nrrd/format.html>): the
//! header's fields `type`, `dimension` (3), `sizes`, `encoding` (`raw`, or
//! `gzip`/`gz` inflated with flate2), `endian`, the data attached after the
//! blank line or in one detached `data file`, and the geometry: `spacings`
//! (axis-aligned, with `space origin` if given), or `space directions` and
//! `space origin`, an affine in the header's `space`: LPS and LAS are
//! turned into RAS, and the voxels are reoriented along the world's axes
//! ([`super::orientation`]; a `space` with no anatomical letters, or none,
//! is taken as it is; without `space origin` the first voxel's centre is
//! at the space's origin).
//!
//! gzip data must inflate to exactly the header's voxel count times the
//! sample size: the inflater is stopped one byte past that, so a stream
//! that would inflate to gigabytes (a zip bomb) costs no more memory than
//! the header's honest volume, and one that ends early is named. A
//! detached data file must lie beside its header (see [`detached_path`]).

use super::orientation::{Affine, Space};
use super::{check_dims, io, read_inflated, read_samples, Limits, SampleType, Samples, Volume};
use super::{VolumeError, MAX_HEADER};
use std::collections::HashMap;
use std::io::{Read, Seek};
use std::path::{Path, PathBuf};

/// How the data is stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Encoding {
    Raw,
    Gzip,
}

/// Where the data is.
#[derive(Clone, Debug, PartialEq)]
enum DataAt {
    /// In the header's file, from this byte on.
    Attached(u64),
    /// In this file (checked to lie where [`Limits`] allow).
    Detached(PathBuf),
}

/// What an NRRD header says, checked.
struct Parsed {
    dims: [usize; 3],
    count: usize,
    kind: SampleType,
    encoding: Encoding,
    big_endian: bool,
    spacing: [f64; 3],
    origin: Option<[f64; 3]>,
    /// `space directions` and `space origin`, in a world of this space.
    affine: Option<(Affine, Space)>,
    data: DataAt,
}

impl Volume {
    /// An NRRD file (magic `NRRD000N`), raw or gzip encoding, 3D, data
    /// attached after the blank line or in a detached `data file`, within
    /// the default [`Limits`].
    pub fn read_nrrd(path: &Path) -> Result<Volume, VolumeError> {
        Self::read_nrrd_within(path, &Limits::default())
    }

    /// [`Volume::read_nrrd`] within `limits`.
    pub fn read_nrrd_within(path: &Path, limits: &Limits) -> Result<Volume, VolumeError> {
        let name = path.display().to_string();
        let (mut file, total) = crate::input::open_regular(path).map_err(io(path))?;
        let header = parse(path, &mut file, total, limits)?;
        let mut volume = match &header.data {
            DataAt::Detached(data_path) => {
                let data_name = data_path.display().to_string();
                let (mut data, length) =
                    crate::input::open_regular(data_path).map_err(io(data_path))?;
                header.read(&data_name, &mut data, length)?
            }
            DataAt::Attached(start) => {
                file.seek(std::io::SeekFrom::Start(*start))
                    .map_err(io(path))?;
                header.read(&name, &mut file, total - start)?
            }
        };
        volume.spacing = header.spacing;
        volume.origin = header.origin;
        match &header.affine {
            None => Ok(volume),
            Some((affine, space)) => {
                volume
                    .placed(affine, *space, "space directions")
                    .map_err(|why| VolumeError::Header {
                        path: name,
                        problem: format!("`space directions`: {why}"),
                    })
            }
        }
    }

    /// The files [`Volume::read_nrrd_within`] reads for `path`: the header
    /// and, if detached, its data file (checked as the read checks it).
    pub fn nrrd_files(path: &Path, limits: &Limits) -> Result<Vec<PathBuf>, VolumeError> {
        let (mut file, total) = crate::input::open_regular(path).map_err(io(path))?;
        Ok(match parse(path, &mut file, total, limits)?.data {
            DataAt::Attached(_) => vec![path.to_path_buf()],
            DataAt::Detached(data) => vec![path.to_path_buf(), data],
        })
    }
}

impl Parsed {
    /// The voxels from `data`, which holds `length` bytes from where the
    /// data starts.
    fn read(&self, name: &str, data: &mut impl Read, length: u64) -> Result<Volume, VolumeError> {
        let (dims, count, kind) = (self.dims, self.count, self.kind);
        match self.encoding {
            Encoding::Raw => read_samples(name, data, length, dims, count, kind, self.big_endian),
            Encoding::Gzip => {
                let samples = inflate(name, data, dims, count, kind, self.big_endian)?;
                Ok(Volume::of_samples(dims, samples))
            }
        }
    }
}

/// Reads and checks the header of the NRRD file `path` (`file`, `total`
/// bytes long).
fn parse(
    path: &Path,
    file: &mut std::fs::File,
    total: u64,
    limits: &Limits,
) -> Result<Parsed, VolumeError> {
    let name = path.display().to_string();
    let header_error = |problem: String| VolumeError::Header {
        path: name.clone(),
        problem,
    };
    let mut head = vec![0u8; MAX_HEADER.min(total as usize)];
    file.read_exact(&mut head).map_err(io(path))?;
    if !head.starts_with(b"NRRD000") {
        return Err(header_error("not an NRRD file (no NRRD000x magic)".into()));
    }
    let end = head
        .windows(2)
        .position(|w| w == b"\n\n")
        .ok_or_else(|| header_error(format!("no end of header within {MAX_HEADER} bytes")))?;
    let text = std::str::from_utf8(&head[..end])
        .map_err(|_| header_error("the header is not text".into()))?;
    let mut fields = HashMap::new();
    for line in text.lines().skip(1) {
        if line.starts_with('#') || line.trim().is_empty() {
            continue;
        }
        if let Some((key, value)) = line.split_once(": ") {
            fields.insert(key.trim().to_lowercase(), value.trim().to_string());
        } else if !line.contains(":=") {
            return Err(header_error(format!("malformed header line {line:?}")));
        }
    }
    let header = Header {
        fields,
        error: &header_error,
    };
    let kind = SampleType::parse(header.field("type")?)
        .ok_or_else(|| header_error(format!("unsupported type {:?}", header.fields["type"])))?;
    if header.field("dimension")? != "3" {
        return Err(header_error(format!(
            "dimension {} is not 3",
            header.fields["dimension"]
        )));
    }
    let sizes: Vec<usize> = header
        .field("sizes")?
        .split_whitespace()
        .map(|s| {
            s.parse()
                .map_err(|_| header_error(format!("bad size {s:?}")))
        })
        .collect::<Result<_, _>>()?;
    let dims: [usize; 3] = sizes
        .try_into()
        .map_err(|_| header_error("sizes must list 3 numbers".into()))?;
    let count = check_dims(&name, dims, limits)?;
    let encoding = match header.field("encoding")?.as_str() {
        "raw" => Encoding::Raw,
        "gzip" | "gz" => Encoding::Gzip,
        other => {
            return Err(header_error(format!(
                "encoding {other:?} is not supported (raw and gzip are): convert it first (e.g. `unu save -e gzip`)"
            )))
        }
    };
    let big_endian = match header.fields.get("endian").map(String::as_str) {
        None if kind.size() == 1 => false,
        Some("little") => false,
        Some("big") => true,
        other => {
            return Err(header_error(format!(
                "endian {other:?} is not little or big"
            )))
        }
    };
    for skip in ["line skip", "byte skip", "lineskip", "byteskip"] {
        if let Some(value) = header.fields.get(skip).filter(|v| v.as_str() != "0") {
            return Err(header_error(format!(
                "`{skip}: {value}` is not supported: the data must start right after the header (or at the start of its data file)"
            )));
        }
    }
    let (spacing, origin, affine) = header.geometry()?;
    let detached = header
        .fields
        .get("data file")
        .or_else(|| header.fields.get("datafile"));
    let data = match detached {
        Some(data) => {
            if data == "LIST" || data.split_whitespace().count() > 1 {
                return Err(header_error(format!(
                    "`data file: {data}` names several files; this build reads one data file"
                )));
            }
            DataAt::Detached(detached_path(path, data, limits).map_err(header_error)?)
        }
        None => DataAt::Attached((end + 2) as u64),
    };
    Ok(Parsed {
        dims,
        count,
        kind,
        encoding,
        big_endian,
        spacing,
        origin,
        affine,
        data,
    })
}

/// The detached data file `data` of the header `header`: it must lie in the
/// header's directory or below it, or under [`Limits::data_under`], once
/// every symbolic link is resolved (a header may not read the system's
/// files by `../../etc/shadow` or a link to it).
fn detached_path(header: &Path, data: &str, limits: &Limits) -> Result<PathBuf, String> {
    let beside = header.parent().unwrap_or(Path::new("."));
    let beside = if beside.as_os_str().is_empty() {
        Path::new(".")
    } else {
        beside
    };
    let resolved = beside
        .join(data)
        .canonicalize()
        .map_err(|e| format!("`data file: {data}`: {e}"))?;
    let allowed: Vec<PathBuf> = std::iter::once(beside.to_path_buf())
        .chain(limits.data_under.clone())
        .filter_map(|dir| dir.canonicalize().ok())
        .collect();
    if allowed.iter().any(|dir| resolved.starts_with(dir)) {
        return Ok(resolved);
    }
    Err(format!(
        "`data file: {data}` is {}, outside the header's folder{}: a detached data file must lie beside its header{}",
        resolved.display(),
        match &limits.data_under {
            Some(dir) => format!(" and outside {}", dir.display()),
            None => String::new(),
        },
        " (or give the folder that holds it with --data-under)"
    ))
}

/// The header's fields, and how to name a problem in them.
struct Header<'a> {
    fields: HashMap<String, String>,
    error: &'a dyn Fn(String) -> VolumeError,
}

impl Header<'_> {
    fn field(&self, key: &str) -> Result<&String, VolumeError> {
        self.fields
            .get(key)
            .ok_or_else(|| (self.error)(format!("no `{key}` field")))
    }

    /// The spacing per axis (1 if the header gives none), the origin and,
    /// with `space directions`, the affine in its space.
    #[allow(clippy::type_complexity)]
    fn geometry(
        &self,
    ) -> Result<([f64; 3], Option<[f64; 3]>, Option<(Affine, Space)>), VolumeError> {
        let error = self.error;
        let spacings = self
            .fields
            .get("spacings")
            .map(|v| ("spacings", v))
            .or_else(|| self.fields.get("spacing").map(|v| ("spacing", v)));
        let directions = self.fields.get("space directions");
        let mut matrix: Option<[[f64; 3]; 3]> = None;
        let spacing = match (spacings, directions) {
            (Some((key, _)), Some(_)) => {
                return Err(error(format!(
                    "both `{key}` and `space directions` are given; NRRD allows one of them"
                )))
            }
            (Some((key, value)), None) => {
                let numbers: Vec<&str> = value.split_whitespace().collect();
                let [x, y, z] = numbers[..] else {
                    return Err(error(format!(
                        "`{key}: {value}` must list 3 spacings, one per axis"
                    )));
                };
                let mut spacing = [0.0f64; 3];
                for (axis, text) in [x, y, z].into_iter().enumerate() {
                    let s: f64 = text.parse().map_err(|_| {
                        error(format!(
                            "`{key}`: axis {axis}'s spacing {text:?} is not a number"
                        ))
                    })?;
                    spacing[axis] = s;
                    if s.is_nan() {
                        return Err(error(format!(
                            "`{key}`: axis {axis}'s spacing is nan, a non-spatial axis; this build reads volumes of 3 spatial axes"
                        )));
                    }
                    if !(s.is_finite() && s > 0.0) {
                        return Err(error(format!(
                            "`{key}`: axis {axis}'s spacing {text} is not a positive finite number"
                        )));
                    }
                }
                spacing
            }
            (None, Some(value)) => {
                let vectors = vectors(value)
                    .map_err(|why| error(format!("`space directions: {value}`: {why}")))?;
                if vectors.len() != 3 {
                    return Err(error(format!(
                        "`space directions: {value}` must give 3 axis vectors, got {}",
                        vectors.len()
                    )));
                }
                let mut spacing = [0.0; 3];
                for (axis, vector) in vectors.iter().enumerate() {
                    let Some(vector) = vector else {
                        return Err(error(format!(
                            "`space directions`: axis {axis} is `none`, a non-spatial axis; this build reads volumes of 3 spatial axes"
                        )));
                    };
                    let length = vector.iter().map(|c| c * c).sum::<f64>().sqrt();
                    if !(length.is_finite() && length > 0.0) {
                        return Err(error(format!(
                            "`space directions`: axis {axis}'s vector {vector:?} has no positive finite length"
                        )));
                    }
                    spacing[axis] = length;
                }
                let columns: Vec<&Vec<f64>> = vectors.iter().flatten().collect();
                if let Some(c) = columns.iter().position(|v| v.len() != 3) {
                    return Err(error(format!(
                        "`space directions`: axis {c}'s vector must have 3 coordinates"
                    )));
                }
                matrix = Some(std::array::from_fn(|r| {
                    std::array::from_fn(|c| columns[c][r])
                }));
                spacing
            }
            (None, None) => [1.0; 3],
        };
        let origin = match self.fields.get("space origin") {
            None => None,
            Some(value) => {
                let why = |problem: &str| error(format!("`space origin: {value}`: {problem}"));
                let vectors = vectors(value).map_err(|w| why(&w))?;
                match vectors[..] {
                    [Some(ref o)] if o.len() == 3 => Some([o[0], o[1], o[2]]),
                    _ => return Err(why("must be one vector of 3 coordinates")),
                }
            }
        };
        let affine = matrix.map(|matrix| {
            let (signs, space) = self.space();
            let origin = origin.unwrap_or([0.0; 3]);
            let affine = Affine {
                matrix: std::array::from_fn(|r| matrix[r].map(|v: f64| signs[r] * v)),
                origin: std::array::from_fn(|r| signs[r] * origin[r]),
            };
            (affine, space)
        });
        Ok((spacing, origin, affine))
    }

    /// The signs that turn the header's `space` into RAS, or none for a
    /// space without anatomical letters.
    fn space(&self) -> ([f64; 3], Space) {
        let space = self.fields.get("space").map(|s| s.to_lowercase());
        match space.as_deref() {
            Some("right-anterior-superior" | "ras") => ([1.0, 1.0, 1.0], Space::Ras),
            Some("left-anterior-superior" | "las") => ([-1.0, 1.0, 1.0], Space::Ras),
            Some("left-posterior-superior" | "lps") => ([-1.0, -1.0, 1.0], Space::Ras),
            _ => ([1.0; 3], Space::Plain),
        }
    }
}

/// NRRD vectors: `(x,y,z)` or `none`, separated by whitespace.
fn vectors(text: &str) -> Result<Vec<Option<Vec<f64>>>, String> {
    let mut vectors = Vec::new();
    let mut rest = text.trim();
    while !rest.is_empty() {
        if let Some(after) = rest.strip_prefix("none") {
            vectors.push(None);
            rest = after.trim_start();
            continue;
        }
        let Some(inside) = rest.strip_prefix('(') else {
            return Err(format!("expected `(` or `none` at {rest:?}"));
        };
        let Some((inside, after)) = inside.split_once(')') else {
            return Err("a `(` is not closed".into());
        };
        let vector = inside
            .split(',')
            .map(|c| {
                c.trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|c| c.is_finite())
                    .ok_or_else(|| format!("{:?} is not a finite number", c.trim()))
            })
            .collect::<Result<Vec<f64>, String>>()?;
        vectors.push(Some(vector));
        rest = after.trim_start();
        // A vector per axis, at most 3 of them: a longer list is refused
        // by its count without growing this list.
        if vectors.len() > 3 {
            break;
        }
    }
    Ok(vectors)
}

/// Inflates the gzip stream `compressed` into exactly `count` samples of
/// `kind` ([`read_inflated`]).
fn inflate(
    path: &str,
    compressed: impl Read,
    dims: [usize; 3],
    count: usize,
    kind: SampleType,
    big_endian: bool,
) -> Result<Samples, VolumeError> {
    let mut decoder = flate2::read::MultiGzDecoder::new(std::io::BufReader::new(compressed));
    read_inflated(path, &mut decoder, dims, count, kind, big_endian)
}

#[cfg(test)]
mod tests;
