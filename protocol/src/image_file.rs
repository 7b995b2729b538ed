//! Writing frames to files (feature `files`): PNG (RGBA8) and OpenEXR
//! (float channels), for the viewer's saved images and the renderer's
//! offline frames alike.

use std::path::Path;

/// A file that could not be written, naming it.
#[derive(Debug, thiserror::Error)]
pub enum ImageFileError {
    #[error("output {0} must end in .png or .exr")]
    Extension(String),
    #[error("writing {path}: {message}")]
    Write { path: String, message: String },
}

type Result<T> = std::result::Result<T, ImageFileError>;

fn write_error(path: &Path, error: impl std::fmt::Display) -> ImageFileError {
    ImageFileError::Write {
        path: path.display().to_string(),
        message: error.to_string(),
    }
}

pub fn write_png(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<()> {
    let file = std::fs::File::create(path).map_err(|e| write_error(path, e))?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    encoder.set_color(png::ColorType::Rgba);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(|e| write_error(path, e))?;
    writer
        .write_image_data(rgba)
        .map_err(|e| write_error(path, e))?;
    writer.finish().map_err(|e| write_error(path, e))
}

/// The 8-bit values as floats in [0, 1].
pub fn write_exr(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<()> {
    let channel =
        |x: usize, y: usize, c: usize| rgba[(y * width as usize + x) * 4 + c] as f32 / 255.0;
    exr::prelude::write_rgba_file(path, width as usize, height as usize, |x, y| {
        (
            channel(x, y, 0),
            channel(x, y, 1),
            channel(x, y, 2),
            channel(x, y, 3),
        )
    })
    .map_err(|e| write_error(path, e))
}

/// Raw pixel values (an X-ray integral, a maximum) in the R, G and B float
/// channels, alpha 1: what a grey display mapping would lose.
pub fn write_exr_values(path: &Path, width: u32, height: u32, values: &[f64]) -> Result<()> {
    exr::prelude::write_rgba_file(path, width as usize, height as usize, |x, y| {
        let v = values[y * width as usize + x] as f32;
        (v, v, v, 1.0)
    })
    .map_err(|e| write_error(path, e))
}

/// What an output path asks for, by its extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Png,
    Exr,
}

impl Format {
    pub fn of(path: &Path) -> Result<Self> {
        match path.extension().and_then(|e| e.to_str()) {
            Some("png") => Ok(Format::Png),
            Some("exr") => Ok(Format::Exr),
            _ => Err(ImageFileError::Extension(path.display().to_string())),
        }
    }
}

/// Writes by the file's extension: `.png` or `.exr`.
pub fn write(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<()> {
    match Format::of(path)? {
        Format::Png => write_png(path, width, height, rgba),
        Format::Exr => write_exr(path, width, height, rgba),
    }
}
