//! `sgrid prepare DATA`: any data sgrid reads, as a grid file, for
//! `viewer --open` and `sparsecast-remote --data`. The kind is told from
//! the file's first bytes, not its name; a conversion runs the matching
//! `sgrid` command once and is cached by the content of the input (and the
//! conversion's settings), so opening the same data again costs nothing.
//! Prints the grid file's path as the last line of standard output.

use sparse_grid::file::{kind_of, FileKind as Kind, SNIFF_LEN};
use sparse_grid::volume::{SampleType, Volume};
use std::path::{Path, PathBuf};
use std::process::Command;

#[derive(clap::Args)]
pub struct PrepareArgs {
    /// A grid file (.sgrid), an NRRD volume, a Tasmanian grid file, an
    /// SG++ grid file (then also its coefficient file), or a raw volume
    /// (with --dims and --type).
    #[arg(num_args = 1..=2, required = true, value_name = "DATA")]
    data: Vec<PathBuf>,
    /// A raw volume's size, e.g. 256,256,128.
    #[arg(long)]
    dims: Option<String>,
    /// A raw volume's sample type: u8, i8, u16, i16, u32, i32, f32, f64.
    #[arg(long = "type", value_name = "TYPE")]
    sample_type: Option<String>,
    /// A raw volume's samples are big-endian (default little).
    #[arg(long)]
    big_endian: bool,
    /// A volume's adaptive build: the largest surplus left unrefined, in
    /// data units (default: 8 % of the voxels' value range).
    #[arg(long)]
    tolerance: Option<f64>,
    /// Where converted grids are kept (default: $XDG_CACHE_HOME/sparsecast,
    /// else ~/.cache/sparsecast).
    #[arg(long)]
    cache: Option<PathBuf>,
}

/// The default adaptive tolerance of a volume, as a fraction of its
/// voxels' value range (the MNI152 T1 template's 20 of 248).
const VOLUME_TOLERANCE: f64 = 0.08;

pub fn run(args: PrepareArgs) -> Result<(), String> {
    let data = &args.data[0];
    let bytes = std::fs::read(data).map_err(|e| format!("{}: {e}", data.display()))?;
    let raw = args.dims.is_some() || args.sample_type.is_some();
    let kind = kind_of(&bytes[..bytes.len().min(SNIFF_LEN)]);
    let expects_pair = kind == Kind::SgppGrid;
    if args.data.len() == 2 && !expects_pair {
        return Err(format!(
            "{}: a second file is only for an SG++ grid (its coefficients)",
            data.display()
        ));
    }
    let mut convert: Vec<String> = Vec::new();
    let path_arg = |p: &Path| p.display().to_string();
    match (kind, raw) {
        // A grid file is used as it is, once it reads; one of more axes
        // is shown through a reduction (the first three axes by default).
        (Kind::Grid | Kind::NdGrid, false) => {
            let path = std::path::absolute(data).map_err(|e| e.to_string())?;
            let read = match kind {
                Kind::NdGrid => sparse_grid::file::load_nd(&path).map(|_| ()),
                _ => sparse_grid::file::load_any(&path).map(|_| ()),
            };
            read.map_err(|e| format!("{}: {e}", data.display()))?;
            println!("{}", path.display());
            return Ok(());
        }
        (Kind::Nrrd, false) => {
            let volume = Volume::read_nrrd(data).map_err(|e| e.to_string())?;
            convert.extend(["build".into(), "--volume".into(), path_arg(data)]);
            convert.extend(adaptive_args(&volume, args.tolerance)?);
        }
        (_, true) => {
            let (Some(dims), Some(name)) = (&args.dims, &args.sample_type) else {
                return Err("a raw volume needs both --dims and --type".into());
            };
            let dims = parse_dims(dims)?;
            let sample_type = SampleType::parse(name)
                .ok_or_else(|| format!("--type {name:?}: the types are u8, i8, u16, i16, u32, i32, f32, f64"))?;
            let volume = Volume::read_raw(data, dims, sample_type, args.big_endian)
                .map_err(|e| e.to_string())?;
            let dims = format!("{},{},{}", dims[0], dims[1], dims[2]);
            convert.extend(["build".into(), "--raw".into(), path_arg(data)]);
            convert.extend(["--dims".into(), dims, "--type".into(), name.clone()]);
            if args.big_endian {
                convert.push("--big-endian".into());
            }
            convert.extend(adaptive_args(&volume, args.tolerance)?);
        }
        (Kind::Tasmanian, false) => {
            convert.extend(["import-tasmanian".into(), path_arg(data)]);
        }
        (Kind::SgppGrid, false) => {
            let Some(alpha) = args.data.get(1) else {
                return Err(format!(
                    "{}: an SG++ grid file; give its coefficient file too: sgrid prepare GRID COEFFICIENTS",
                    data.display()
                ));
            };
            convert.extend(["import-sgpp".into(), path_arg(data), path_arg(alpha)]);
        }
        (Kind::SgppCoefficients, false) => {
            return Err(format!(
                "{}: SG++ coefficients (DataVector text): give the grid file first, then these: sgrid prepare GRID COEFFICIENTS",
                data.display()
            ))
        }
        (Kind::Gzip, false) => {
            return Err(format!(
                "{}: a gzip-compressed file: decompress it first (gunzip -k), or for a volume write a NRRD with `encoding: gzip`",
                data.display()
            ))
        }
        (Kind::Unknown, false) => {
            return Err(format!(
                "{}: not a kind of file sgrid reads (it starts with {:02x?}): give a grid file (.sgrid), an NRRD volume, a Tasmanian grid file, an SG++ grid file and its coefficients, or a raw volume with --dims and --type",
                data.display(),
                &bytes[..bytes.len().min(8)]
            ))
        }
    }
    let mut content = bytes;
    if let Some(alpha) = args.data.get(1) {
        content.extend(std::fs::read(alpha).map_err(|e| format!("{}: {e}", alpha.display()))?);
    }
    let cached = cache_dir(args.cache.as_deref())?.join(cache_name(data, &content, &convert));
    if !cached.exists() {
        convert_into(&convert, &cached)?;
    }
    println!("{}", cached.display());
    Ok(())
}

/// The build settings of a volume: adaptive, to a tolerance in data units.
fn adaptive_args(volume: &Volume, tolerance: Option<f64>) -> Result<Vec<String>, String> {
    let tolerance = match tolerance {
        Some(t) => t,
        None => {
            let low = volume.values.iter().cloned().fold(f64::INFINITY, f64::min);
            let high = volume
                .values
                .iter()
                .cloned()
                .fold(f64::NEG_INFINITY, f64::max);
            let range = high - low;
            // A constant volume: any positive tolerance keeps the coarsest grid.
            if range > 0.0 {
                three_digits(VOLUME_TOLERANCE * range)
            } else {
                1.0
            }
        }
    };
    if !(tolerance > 0.0 && tolerance.is_finite()) {
        return Err(format!(
            "--tolerance must be a positive number, got {tolerance}"
        ));
    }
    Ok(vec![
        "--basis".into(),
        "linearBoundary".into(),
        "--adaptive".into(),
        "--tolerance".into(),
        // Rust prints the shortest text that reads back as the same f64;
        // with an exponent only where plain digits would run long.
        if (1e-4..1e9).contains(&tolerance) {
            format!("{tolerance}")
        } else {
            format!("{tolerance:e}")
        },
    ])
}

/// `x` rounded to 3 significant digits, so that the command printed (and
/// the cache key) shows 20.4 rather than 20.400000000000002.
fn three_digits(x: f64) -> f64 {
    let scale = 10f64.powi(2 - x.abs().log10().floor() as i32);
    let rounded = (x * scale).round() / scale;
    if rounded.is_finite() && rounded > 0.0 {
        rounded
    } else {
        x
    }
}

fn parse_dims(text: &str) -> Result<[usize; 3], String> {
    let dims: Vec<usize> = text
        .split(',')
        .map(|d| d.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("--dims {text:?}: expected three sizes, e.g. 256,256,128"))?;
    dims.try_into()
        .map_err(|_| format!("--dims {text:?}: expected three sizes, e.g. 256,256,128"))
}

fn cache_dir(given: Option<&Path>) -> Result<PathBuf, String> {
    let dir = match given {
        Some(dir) => dir.to_path_buf(),
        None => match std::env::var_os("XDG_CACHE_HOME").filter(|d| !d.is_empty()) {
            Some(base) => PathBuf::from(base).join("sparsecast"),
            None => {
                let home = std::env::var_os("HOME")
                    .ok_or("no cache folder: set HOME or XDG_CACHE_HOME, or pass --cache")?;
                PathBuf::from(home).join(".cache").join("sparsecast")
            }
        },
    };
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    Ok(dir)
}

/// The cached grid's name: the input's name, and checksums of its content
/// and of the conversion's arguments (without paths), so that other data
/// or other settings never reuse it.
fn cache_name(data: &Path, content: &[u8], convert: &[String]) -> String {
    let stem = data
        .file_stem()
        .map(|s| {
            s.to_string_lossy()
                .replace(|c: char| !c.is_ascii_alphanumeric() && c != '-', "_")
        })
        .unwrap_or_default();
    let mut settings = crc32fast::Hasher::new();
    for arg in convert.iter().filter(|a| !Path::new(a).exists()) {
        settings.update(arg.as_bytes());
        settings.update(&[0]);
    }
    format!(
        "{stem}-{:08x}-{:x}-{:08x}.sgrid",
        crc32fast::hash(content),
        content.len(),
        settings.finalize()
    )
}

/// Runs `sgrid CONVERT -o` into a temporary name beside `target`, then
/// renames it, so that an interrupted conversion leaves no grid behind.
fn convert_into(convert: &[String], target: &Path) -> Result<(), String> {
    let exe = std::env::current_exe().map_err(|e| format!("finding sgrid itself: {e}"))?;
    let partial = target.with_extension(format!("partial-{}", std::process::id()));
    eprintln!(
        "sgrid prepare: sgrid {} (cached as {})",
        convert.join(" "),
        target.display()
    );
    let status = Command::new(exe)
        .args(convert)
        .arg("-o")
        .arg(&partial)
        .status()
        .map_err(|e| format!("running sgrid: {e}"))?;
    if !status.success() {
        let _ = std::fs::remove_file(&partial);
        return Err(format!("the conversion failed ({status})"));
    }
    std::fs::rename(&partial, target).map_err(|e| format!("{}: {e}", target.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dims_need_three_sizes() {
        assert_eq!(parse_dims("4, 5,6").unwrap(), [4, 5, 6]);
        for bad in ["4,5", "4,5,6,7", "a,b,c", "", "-1,2,3"] {
            assert!(
                parse_dims(bad).unwrap_err().contains("three sizes"),
                "{bad}"
            );
        }
    }

    #[test]
    fn default_tolerances_print_in_three_digits_and_keep_their_size() {
        assert_eq!(three_digits(0.08 * 255.0), 20.4);
        assert_eq!(format!("{}", three_digits(0.08 * 255.0)), "20.4");
        for x in [
            1e-300,
            3.14159e-7,
            0.999_95,
            1.0,
            123_456.0,
            1e300,
            f64::MAX,
        ] {
            let r = three_digits(x);
            assert!((r / x - 1.0).abs() <= 5e-3, "{x} -> {r}");
        }
        let tiny = f64::MIN_POSITIVE / 4.0;
        assert!(three_digits(tiny) > 0.0);
    }
}
