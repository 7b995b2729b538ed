//! `sgrid prepare DATA`: any data sgrid reads, as a grid file, for
//! `viewer --open` and `sparsecast-remote --data`. The kind is told from
//! the file's first bytes, not its name; a conversion runs the matching
//! `sgrid` command once and is cached by the content of the input (and the
//! conversion's settings), so opening the same data again costs nothing.
//! Prints the grid file's path as the last line of standard output.

use crate::cache::{Cache, Key};
use crate::VolumeArgs;
use sparse_grid::file::{advice, kind_of_file, FileKind as Kind};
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
    #[arg(long, allow_negative_numbers = true)]
    tolerance: Option<f64>,
    /// Where converted grids are kept (default: $XDG_CACHE_HOME/sparsecast,
    /// else ~/.cache/sparsecast); a private folder (0700) of yours.
    #[arg(long)]
    cache: Option<PathBuf>,
    #[command(flatten)]
    volume: VolumeArgs,
}

/// The default adaptive tolerance of a volume, as a fraction of its
/// voxels' value range (the MNI152 T1 template's 20 of 248).
const VOLUME_TOLERANCE: f64 = 0.08;

/// What a conversion reads and how: the `sgrid` subcommand that converts,
/// its settings, the files it is given (`--flag=PATH`, or positional
/// after `--`, so that no name is read as an option), every file it reads
/// (hashed into the key: paths are not, so moving data costs nothing) and,
/// for a volume, how to find the default tolerance.
struct Conversion {
    subcommand: &'static str,
    settings: Vec<String>,
    given: Vec<(Option<&'static str>, PathBuf)>,
    inputs: Vec<PathBuf>,
    volume: Option<VolumeSource>,
}

/// A volume to convert, read again on a cache miss for its value range.
enum VolumeSource {
    /// An NRRD or NIfTI file.
    File(PathBuf),
    Raw {
        path: PathBuf,
        dims: [usize; 3],
        kind: SampleType,
        big_endian: bool,
    },
}

pub fn run(args: PrepareArgs) -> Result<(), String> {
    let data = &args.data[0];
    let named = |e: std::io::Error| format!("{}: {e}", data.display());
    let (kind, head) = kind_of_file(data).map_err(named)?;
    let raw = args.dims.is_some() || args.sample_type.is_some();
    let expects_pair = kind == Kind::SgppGrid;
    if args.data.len() == 2 && !expects_pair {
        return Err(format!(
            "{}: a second file is only for an SG++ grid (its coefficients)",
            data.display()
        ));
    }
    let limits = args.volume.limits();
    let conversion = match (kind, raw) {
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
        (Kind::Nrrd | Kind::Nifti | Kind::NiftiGz, false) => {
            let inputs = Volume::files(data, &limits).map_err(|e| e.to_string())?;
            Conversion {
                subcommand: "build",
                settings: Vec::new(),
                given: vec![(Some("--volume"), data.clone())],
                inputs,
                volume: Some(VolumeSource::File(data.clone())),
            }
        }
        (_, true) => {
            let (Some(dims), Some(name)) = (&args.dims, &args.sample_type) else {
                return Err("a raw volume needs both --dims and --type".into());
            };
            let dims = parse_dims(dims)?;
            let kind = SampleType::parse(name)
                .ok_or_else(|| format!("--type {name:?}: the types are u8, i8, u16, i16, u32, i32, f32, f64"))?;
            let dims_arg = format!("{},{},{}", dims[0], dims[1], dims[2]);
            let mut settings = vec!["--dims".into(), dims_arg, "--type".into(), kind.to_string()];
            if args.big_endian {
                settings.push("--big-endian".into());
            }
            Conversion {
                subcommand: "build",
                settings,
                given: vec![(Some("--raw"), data.clone())],
                inputs: vec![data.clone()],
                volume: Some(VolumeSource::Raw {
                    path: data.clone(),
                    dims,
                    kind,
                    big_endian: args.big_endian,
                }),
            }
        }
        (Kind::Tasmanian, false) => Conversion {
            subcommand: "import-tasmanian",
            settings: Vec::new(),
            given: vec![(None, data.clone())],
            inputs: vec![data.clone()],
            volume: None,
        },
        (Kind::SgppGrid, false) => {
            let Some(alpha) = args.data.get(1) else {
                return Err(format!(
                    "{}: an SG++ grid file; give its coefficient file too: sgrid prepare GRID COEFFICIENTS",
                    data.display()
                ));
            };
            Conversion {
                subcommand: "import-sgpp",
                settings: Vec::new(),
                given: vec![(None, data.clone()), (None, alpha.clone())],
                inputs: vec![data.clone(), alpha.clone()],
                volume: None,
            }
        }
        (Kind::SgppCoefficients, false) => {
            return Err(format!(
                "{}: SG++ coefficients (DataVector text): give the grid file first, then these: sgrid prepare GRID COEFFICIENTS",
                data.display()
            ))
        }
        (Kind::Unknown, false) => {
            return Err(format!(
                "{}: not a kind of file sgrid reads (it starts with {:02x?}): give a grid file (.sgrid), an NRRD or NIfTI volume, a Tasmanian grid file, an SG++ grid file and its coefficients, or a raw volume with --dims and --type",
                data.display(),
                &head[..head.len().min(8)]
            ))
        }
        (other, false) => {
            let (what, todo) = advice(other).expect("every other kind is named");
            return Err(format!("{}: {what}: {todo}", data.display()));
        }
    };
    if let Some(t) = args.tolerance {
        check_tolerance(t)?;
    }
    let key_of = || -> Result<Key, String> {
        let mut key = Key::new()?;
        key.setting(conversion.subcommand);
        for setting in &conversion.settings {
            key.setting(setting);
        }
        for (flag, _) in &conversion.given {
            key.setting(flag.unwrap_or("(positional)"));
        }
        // A given tolerance is a setting; the default one is a function
        // of the (hashed) data.
        key.setting(&match args.tolerance {
            Some(t) => format!("--tolerance {}", tolerance_text(t)),
            None => "--tolerance default".into(),
        });
        for input in &conversion.inputs {
            key.input(input)?;
        }
        Ok(key)
    };
    let key = key_of()?;
    let cache = Cache::open(&cache_dir(args.cache.as_deref())?)?;
    let grid = cache.get_or_convert(
        &key,
        || Ok(key_of()?.finish()),
        |target| {
            let mut settings = conversion.settings.clone();
            if let Some(source) = &conversion.volume {
                let volume = source.read(&limits)?;
                settings.extend(adaptive_args(&volume, args.tolerance)?);
                settings.extend(args.volume.to_args());
                // The volume is dropped before the build reads it again.
            }
            convert_into(conversion.subcommand, &settings, &conversion.given, target)
        },
    )?;
    println!("{}", grid.display());
    Ok(())
}

impl VolumeSource {
    fn read(&self, limits: &sparse_grid::volume::Limits) -> Result<Volume, String> {
        match self {
            VolumeSource::File(path) => Volume::read_any_within(path, limits),
            VolumeSource::Raw {
                path,
                dims,
                kind,
                big_endian,
            } => Volume::read_raw_within(path, *dims, *kind, *big_endian, limits),
        }
        .map_err(|e| e.to_string())
    }
}

/// The build settings of a volume: adaptive, to a tolerance in data units.
fn adaptive_args(volume: &Volume, tolerance: Option<f64>) -> Result<Vec<String>, String> {
    let tolerance = match tolerance {
        Some(t) => t,
        None => {
            let (low, high) = volume.value_range();
            let range = high - low;
            // A constant volume: any positive tolerance keeps the coarsest grid.
            if range > 0.0 {
                three_digits(VOLUME_TOLERANCE * range)
            } else {
                1.0
            }
        }
    };
    check_tolerance(tolerance)?;
    Ok(vec![
        "--basis".into(),
        "linearBoundary".into(),
        "--adaptive".into(),
        "--tolerance".into(),
        tolerance_text(tolerance),
    ])
}

fn check_tolerance(tolerance: f64) -> Result<(), String> {
    if tolerance > 0.0 && tolerance.is_finite() {
        Ok(())
    } else {
        Err(format!(
            "--tolerance must be a positive number, got {tolerance}"
        ))
    }
}

/// Rust prints the shortest text that reads back as the same f64; with an
/// exponent only where plain digits would run long.
fn tolerance_text(tolerance: f64) -> String {
    if (1e-4..1e9).contains(&tolerance) {
        format!("{tolerance}")
    } else {
        format!("{tolerance:e}")
    }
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
    Ok(match given {
        Some(dir) => dir.to_path_buf(),
        None => match std::env::var_os("XDG_CACHE_HOME").filter(|d| !d.is_empty()) {
            Some(base) => PathBuf::from(base).join("sparsecast"),
            None => {
                let home = std::env::var_os("HOME")
                    .ok_or("no cache folder: set HOME or XDG_CACHE_HOME, or pass --cache")?;
                PathBuf::from(home).join(".cache").join("sparsecast")
            }
        },
    })
}

/// Runs `sgrid SUBCOMMAND -o TARGET SETTINGS GIVEN` (TARGET in a private
/// scratch folder; each given file as `--flag=PATH` or after `--`).
fn convert_into(
    subcommand: &str,
    settings: &[String],
    given: &[(Option<&str>, PathBuf)],
    target: &Path,
) -> Result<(), String> {
    let exe = std::env::current_exe().map_err(|e| format!("finding sgrid itself: {e}"))?;
    let mut args: Vec<std::ffi::OsString> = vec![subcommand.into(), "-o".into(), target.into()];
    args.extend(settings.iter().map(Into::into));
    for (flag, path) in given.iter().filter(|(flag, _)| flag.is_some()) {
        let mut arg = std::ffi::OsString::from(format!("{}=", flag.unwrap_or_default()));
        arg.push(path);
        args.push(arg);
    }
    args.push("--".into());
    args.extend(
        given
            .iter()
            .filter(|(flag, _)| flag.is_none())
            .map(|(_, p)| p.into()),
    );
    let shown: Vec<String> = args
        .iter()
        .map(|a| a.to_string_lossy().into_owned())
        .collect();
    eprintln!("sgrid prepare: sgrid {}", shown.join(" "));
    let status = Command::new(exe)
        .args(&args)
        .status()
        .map_err(|e| format!("running sgrid: {e}"))?;
    if !status.success() {
        return Err(format!("the conversion failed ({status})"));
    }
    Ok(())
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
