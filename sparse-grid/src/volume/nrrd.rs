//! NRRD volumes (<https://teem.sourceforge.net/nrrd/format.html>): the
//! header's fields `type`, `dimension` (3), `sizes`, `encoding` (`raw`, or
//! `gzip`/`gz` inflated with flate2), `endian`, the data attached after the
//! blank line or in one detached `data file`, and the geometry: `spacings`
//! or `space directions` (each axis vector's length is its spacing) and
//! `space origin`.
//!
//! gzip data must inflate to exactly the header's voxel count times the
//! sample size: the inflater is stopped one byte past that, so a stream
//! that would inflate to gigabytes (a zip bomb) costs no more memory than
//! the header's honest volume, and one that ends early is named.

use super::{
    check_dims, data_length, from_bytes, io, read_samples, SampleType, Volume, VolumeError,
};
use super::{Read, MAX_HEADER};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// How the data is stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Encoding {
    Raw,
    Gzip,
}

impl Volume {
    /// An NRRD file (magic `NRRD000N`), raw or gzip encoding, 3D, data
    /// attached after the blank line or in a detached `data file`.
    pub fn read_nrrd(path: &Path) -> Result<Volume, VolumeError> {
        let name = path.display().to_string();
        let header_error = |problem: String| VolumeError::Header {
            path: name.clone(),
            problem,
        };
        let mut file = std::fs::File::open(path).map_err(io(path))?;
        let total = file.metadata().map_err(io(path))?.len();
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
        check_dims(&name, dims)?;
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
        let (spacing, origin) = header.geometry()?;
        let detached = header
            .fields
            .get("data file")
            .or_else(|| header.fields.get("datafile"));
        let mut volume = match detached {
            Some(data) => {
                if data == "LIST" || data.split_whitespace().count() > 1 {
                    return Err(header_error(format!(
                        "`data file: {data}` names several files; this build reads one data file"
                    )));
                }
                let data_path: PathBuf = path.parent().unwrap_or(Path::new(".")).join(data);
                match encoding {
                    Encoding::Raw => Volume::read_raw(&data_path, dims, kind, big_endian)?,
                    Encoding::Gzip => {
                        let data_name = data_path.display().to_string();
                        let data_file = std::fs::File::open(&data_path).map_err(io(&data_path))?;
                        let bytes = inflate(&data_name, data_file, dims, kind)?;
                        from_bytes(&data_name, &bytes, dims, kind, big_endian)?
                    }
                }
            }
            None => {
                use std::io::Seek;
                let start = (end + 2) as u64;
                file.seek(std::io::SeekFrom::Start(start))
                    .map_err(io(path))?;
                match encoding {
                    Encoding::Raw => {
                        read_samples(&name, &mut file, total - start, dims, kind, big_endian)?
                    }
                    Encoding::Gzip => {
                        let bytes = inflate(&name, file, dims, kind)?;
                        from_bytes(&name, &bytes, dims, kind, big_endian)?
                    }
                }
            }
        };
        volume.spacing = spacing;
        volume.origin = origin;
        Ok(volume)
    }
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

    /// The spacing per axis (1 if the header gives none) and the origin.
    fn geometry(&self) -> Result<([f64; 3], Option<[f64; 3]>), VolumeError> {
        let error = self.error;
        let spacings = self
            .fields
            .get("spacings")
            .map(|v| ("spacings", v))
            .or_else(|| self.fields.get("spacing").map(|v| ("spacing", v)));
        let directions = self.fields.get("space directions");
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
        Ok((spacing, origin))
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

/// Inflates `compressed` to exactly the data length of `dims` voxels of
/// `kind`, reading at most one byte past it: the buffer never grows beyond
/// that, whatever the stream would inflate to.
fn inflate(
    path: &str,
    compressed: impl Read,
    dims: [usize; 3],
    kind: SampleType,
) -> Result<Vec<u8>, VolumeError> {
    let expected = data_length(path, dims, kind)?;
    let limit = expected + 1;
    let problem = |problem: String| VolumeError::Gzip {
        path: path.into(),
        problem,
    };
    let mut decoder = flate2::read::MultiGzDecoder::new(std::io::BufReader::new(compressed));
    let mut bytes: Vec<u8> = Vec::new();
    let mut filled = 0;
    loop {
        if filled == bytes.len() {
            // Grow by doubling from 64 KiB, but never past the limit.
            let grow = filled.max(1 << 16).min(limit - filled);
            if grow == 0 {
                break;
            }
            bytes.resize(filled + grow, 0);
        }
        match decoder.read(&mut bytes[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => {
                return Err(problem(format!(
                    "is cut off or corrupt after {filled} of its {expected} bytes: {e}"
                )))
            }
        }
    }
    bytes.truncate(filled);
    if filled > expected {
        return Err(problem(format!(
            "inflates to more than the {expected} bytes that {dims:?} voxels of {kind} take"
        )));
    }
    if filled < expected {
        return Err(problem(format!(
            "inflates to only {filled} bytes, but {dims:?} voxels of {kind} take {expected}"
        )));
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests;
