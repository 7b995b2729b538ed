//! Writing a received frame: PNG (RGBA8) and OpenEXR (float channels).

use anyhow::{bail, Context, Result};
use std::path::Path;

pub fn write_png(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    encoder.set_color(png::ColorType::Rgba);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(rgba)?;
    writer
        .finish()
        .with_context(|| format!("writing {}", path.display()))
}

/// The 8-bit values as floats in [0, 1]. (The float pixel format that keeps
/// raw X-ray integrals is a later protocol extension.)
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
    .with_context(|| format!("writing {}", path.display()))
}

/// Writes by the file's extension: `.png` or `.exr`.
pub fn write(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<()> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("png") => write_png(path, width, height, rgba),
        Some("exr") => write_exr(path, width, height, rgba),
        _ => bail!("output {} must end in .png or .exr", path.display()),
    }
}
