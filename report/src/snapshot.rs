//! Camera images as PNG, for a person to look at: files, or bytes for the dashboard.

use anyhow::{Context, bail};
use gaitfarm_protocol::sensors::Image;
use std::path::Path;

/// Encodes an image as a grayscale PNG.
pub fn encode_png(image: &Image, out: impl std::io::Write) -> anyhow::Result<()> {
    if !image.is_consistent() {
        bail!("the image claims {}x{} pixels but holds {}", image.width, image.height, image.pixels.len());
    }
    let mut encoder = png::Encoder::new(out, image.width as u32, image.height as u32);
    encoder.set_color(png::ColorType::Grayscale);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(&image.pixels)?;
    writer.finish()?;
    Ok(())
}

pub fn save_png(image: &Image, path: &Path) -> anyhow::Result<()> {
    let file = std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    encode_png(image, std::io::BufWriter::new(file)).with_context(|| format!("cannot write {}", path.display()))
}
