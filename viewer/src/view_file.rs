//! "Save view" and "Open view": the frame on screen as a scene file
//! (`protocol::scene_file`, TOML) that `render-node render --scene` and
//! `relay --scene` accept unchanged, and a scene file read back as a view
//! change. Also the names of everything the window saves: the dataset and
//! a UTC time, never overwriting a file (`-2`, `-3`, ... when one exists).
//!
//! A scene file the viewer opens is hostile input: its size is bounded
//! before it is read whole, and every way it can be wrong (not UTF-8, not
//! TOML, unknown fields, values a rank cannot render) is an error that
//! names the problem, never a panic.

use protocol::scene_file::{DataSource, SceneFile, ShadingFile, WorldBox};
use protocol::{Rendering, View, ViewChange};
use std::path::{Path, PathBuf};

/// Largest scene file the viewer opens: far above any real one (a transfer
/// function of the 256 points allowed is about 20 KiB).
pub const MAX_VIEW_FILE_BYTES: u64 = protocol::small_file::MAX_SCENE_FILE_BYTES;

/// Why a view could not be saved or opened, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum ViewFileError {
    #[error("cannot read {path}: {message}")]
    Read { path: String, message: String },
    #[error("{path} is larger than {MAX_VIEW_FILE_BYTES} bytes: not a scene file")]
    TooLarge { path: String },
    #[error("{path} is not a scene file: {message}")]
    Parse { path: String, message: String },
    #[error("{path} has a view that cannot be rendered: {message}")]
    Invalid { path: String, message: String },
    #[error("cannot save {path}: {message}")]
    Write { path: String, message: String },
}

/// A file name `sparsecast-DATA-YYYYMMDD-HHMMSS.EXT` in `folder` that no
/// file has, created empty so that nobody else takes it (`-2`, `-3`, ...
/// are added while the name exists).
pub fn unique_path(
    folder: &Path,
    data: Option<&DataSource>,
    extension: &str,
    now: std::time::SystemTime,
) -> std::io::Result<PathBuf> {
    let data = data
        .and_then(DataSource::short_name)
        .map(|name| file_name_part(&name))
        .filter(|name| !name.is_empty())
        .unwrap_or_else(|| "view".into());
    let stem = format!("sparsecast-{data}-{}", utc_timestamp(now));
    for n in 1u32.. {
        let name = match n {
            1 => format!("{stem}.{extension}"),
            _ => format!("{stem}-{n}.{extension}"),
        };
        let path = folder.join(name);
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
        {
            Ok(_) => return Ok(path),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
    unreachable!("u32 names run out only after 4 billion files")
}

/// `name` with everything but letters, digits, `-` and `_` replaced by `_`,
/// at most 40 characters: safe in a file name on every system.
fn file_name_part(name: &str) -> String {
    name.chars()
        .take(40)
        .map(
            |c| match c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                true => c,
                false => '_',
            },
        )
        .collect()
}

/// `YYYYMMDD-HHMMSS` in UTC (before 1970: the epoch itself).
pub fn utc_timestamp(time: std::time::SystemTime) -> String {
    let seconds = time
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, of_day) = (seconds / 86400, seconds % 86400);
    let (year, month, day) = civil_from_days(days as i64);
    format!(
        "{year:04}{month:02}{day:02}-{:02}{:02}{:02}",
        of_day / 3600,
        of_day / 60 % 60,
        of_day % 60
    )
}

/// The proleptic Gregorian date of a day count since 1970-01-01 (Howard
/// Hinnant's `civil_from_days`).
fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719468;
    let era = z.div_euclid(146097);
    let day_of_era = z.rem_euclid(146097);
    let year_of_era =
        (day_of_era - day_of_era / 1460 + day_of_era / 36524 - day_of_era / 146096) / 365;
    let day_of_year = day_of_era - (365 * year_of_era + year_of_era / 4 - year_of_era / 100);
    let mp = (5 * day_of_year + 2) / 153;
    let day = (day_of_year - (153 * mp + 2) / 5 + 1) as u32;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let year = year_of_era + era * 400 + i64::from(month <= 2);
    (year, month, day)
}

/// The scene file of the frame on screen, as TOML.
pub fn scene_text(
    data: &DataSource,
    world_box: Option<WorldBox>,
    view: &View,
    rendering: &Rendering,
) -> Result<String, String> {
    let file = SceneFile::of_frame(data, world_box, view, rendering);
    let body = toml::to_string(&file).map_err(|e| e.to_string())?;
    Ok(format!(
        "# A view saved by the sparsecast viewer. Render it offline with\n\
         #   render-node render --scene THIS_FILE --output image.png [--width W --height H]\n\
         # or start a job on it with `relay --scene THIS_FILE`.\n{body}"
    ))
}

/// Writes the scene file of the frame on screen to `path`, which must not
/// exist.
pub fn save(
    path: &Path,
    data: &DataSource,
    world_box: Option<WorldBox>,
    view: &View,
    rendering: &Rendering,
) -> Result<(), ViewFileError> {
    let text =
        scene_text(data, world_box, view, rendering).map_err(|message| ViewFileError::Write {
            path: path.display().to_string(),
            message,
        })?;
    write(path, &text, false)
}

/// Writes `text` to `path`: a new file (one that exists, or a link, is
/// refused by name), or with `replace` the file replaced, as the user
/// asked (or the empty one [`unique_path`] reserved).
pub fn write(path: &Path, text: &str, replace: bool) -> Result<(), ViewFileError> {
    use std::io::Write as _;
    let error = |message: String| ViewFileError::Write {
        path: path.display().to_string(),
        message,
    };
    let mut options = std::fs::OpenOptions::new();
    match replace {
        true => options.write(true).create(true).truncate(true),
        false => options.write(true).create_new(true),
    };
    let mut file = options.open(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::AlreadyExists => {
            error("the file exists (not replaced without asking)".into())
        }
        _ => error(e.to_string()),
    })?;
    file.write_all(text.as_bytes())
        .map_err(|e| error(e.to_string()))
}

/// Reads a scene file, at most [`MAX_VIEW_FILE_BYTES`] of it.
pub fn read(path: &Path) -> Result<SceneFile, ViewFileError> {
    let name = path.display().to_string();
    let read_error = |e: std::io::Error| ViewFileError::Read {
        path: name.clone(),
        message: e.to_string(),
    };
    if std::fs::metadata(path).is_ok_and(|m| m.is_file() && m.len() > MAX_VIEW_FILE_BYTES) {
        return Err(ViewFileError::TooLarge { path: name });
    }
    let bytes = protocol::small_file::read(path, MAX_VIEW_FILE_BYTES).map_err(read_error)?;
    parse(&bytes).map_err(|message| ViewFileError::Parse {
        path: name,
        message,
    })
}

/// A scene file's bytes as the format (unknown fields are errors).
pub fn parse(bytes: &[u8]) -> Result<SceneFile, String> {
    let text = std::str::from_utf8(bytes).map_err(|e| format!("not UTF-8 text ({e})"))?;
    // toml's message names the line and the field; one line is enough.
    toml::from_str(text).map_err(|e| e.to_string().replace('\n', " ").trim().to_string())
}

/// What opening a scene file asks the job for.
#[derive(Debug)]
pub struct Opened {
    pub change: ViewChange,
    /// Set when the file names other data than the job renders: the data
    /// of a running job cannot change, so only the view was applied.
    pub other_data: Option<String>,
}

/// The view change a scene file asks for: its camera, size and rendering,
/// with whatever it leaves out kept from `view` and `rendering` (the frame
/// being steered to). `job` is what the job renders, `folder` the file's
/// (a relative `dataset` in it is relative to that).
pub fn apply(
    file: &SceneFile,
    folder: &Path,
    view: &View,
    rendering: &Rendering,
    job: (Option<&DataSource>, Option<WorldBox>),
) -> Result<Opened, String> {
    let mut new_view = *view;
    new_view.camera = file.view.camera.unwrap_or(view.camera);
    new_view.width = file.view.width.unwrap_or(view.width);
    new_view.height = file.view.height.unwrap_or(view.height);
    new_view.pixel_format = file.view.pixel_format;
    new_view.validate().map_err(|e| format!("view: {e}"))?;
    // Named field by field, so that a field added to the file's shading
    // fails to compile here until opening a view applies it.
    let ShadingFile {
        mode,
        method,
        step,
        exposure,
        colormap,
        signed,
        saturation,
        background,
        transfer,
        isosurfaces,
    } = file.shading.clone();
    let old = &rendering.shading;
    let mut new_rendering = Rendering {
        tolerance: file.tolerance,
        display_tolerance: file.display_tolerance,
        ..rendering.clone()
    };
    let shading = &mut new_rendering.shading;
    shading.mode = mode.unwrap_or(old.mode);
    shading.method = method.unwrap_or(old.method);
    shading.step = step.unwrap_or(old.step);
    shading.exposure = exposure.unwrap_or(old.exposure);
    shading.colormap = colormap.unwrap_or(old.colormap);
    shading.signed = signed.unwrap_or(old.signed);
    shading.saturation = saturation.unwrap_or(old.saturation);
    shading.background = background.unwrap_or(old.background);
    shading.transfer = transfer.unwrap_or_else(|| old.transfer.clone());
    shading.isosurfaces = isosurfaces.unwrap_or_else(|| old.isosurfaces.clone());
    new_rendering.validate()?;
    if let Some(world) = &file.world_box {
        world.validate()?;
    }
    Ok(Opened {
        change: ViewChange {
            view: new_view,
            rendering: Some(new_rendering),
        },
        other_data: other_data(file, folder, job),
    })
}

/// How the file's data differ from the job's, if they do (a file that
/// names no data differs in nothing).
fn other_data(
    file: &SceneFile,
    folder: &Path,
    (job, job_box): (Option<&DataSource>, Option<WorldBox>),
) -> Option<String> {
    let mut named = file.data();
    if let Some(path) = &named.dataset {
        let path = folder.join(path);
        named.dataset = Some(std::path::absolute(&path).unwrap_or(path));
    }
    let names_data = named != DataSource::default();
    let data_differ = names_data && job != Some(&named);
    let box_differs = match (file.world_box, job_box) {
        (Some(file_box), Some(job_box)) => file_box != job_box,
        (Some(_), None) => true,
        (None, _) => false,
    };
    match (data_differ, box_differs) {
        (false, false) => None,
        (true, _) => Some(format!(
            "the file names {}, but this job renders {}",
            describe(&named),
            job.map_or("data it did not name".into(), describe)
        )),
        (false, true) => Some("the file places the data in another world box".into()),
    }
}

/// `blobs level 6 (linear)` or the grid file's path.
fn describe(data: &DataSource) -> String {
    match (&data.function, data.level, &data.dataset) {
        (Some(f), level, _) => {
            let level = level.map_or(String::new(), |l| format!(" level {l}"));
            let basis = data.basis.as_deref().unwrap_or("linear");
            format!("{f}{level} ({basis})")
        }
        (None, _, Some(path)) => path.display().to_string(),
        (None, _, None) => "no data".into(),
    }
}

#[cfg(test)]
mod tests;
