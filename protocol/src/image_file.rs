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
    write_exr_with(path, width, height, |i| {
        let [r, g, b, a] = std::array::from_fn(|c| rgba[4 * i + c] as f32 / 255.0);
        (r, g, b, a)
    })
}

/// Raw pixel values (an X-ray integral, a maximum) in the R, G and B float
/// channels, alpha 1: what a grey display mapping would lose.
pub fn write_exr_values(path: &Path, width: u32, height: u32, values: &[f64]) -> Result<()> {
    write_exr_with(path, width, height, |i| {
        let v = values[i] as f32;
        (v, v, v, 1.0)
    })
}

/// Float colours (volume rendering, iso-surfaces) as they were composited,
/// before any rounding to 8 bits.
pub fn write_exr_colors(path: &Path, width: u32, height: u32, colors: &[[f32; 4]]) -> Result<()> {
    write_exr_with(path, width, height, |i| {
        let [r, g, b, a] = colors[i];
        (r, g, b, a)
    })
}

/// An RGBA float file whose pixel `i` (row-major) is `pixel(i)`.
fn write_exr_with(
    path: &Path,
    width: u32,
    height: u32,
    pixel: impl Fn(usize) -> (f32, f32, f32, f32) + Sync,
) -> Result<()> {
    exr::prelude::write_rgba_file(path, width as usize, height as usize, |x, y| {
        pixel(y * width as usize + x)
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
