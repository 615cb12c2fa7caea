//! Camera images as PNG files, for a person to look at.

use anyhow::{Context, bail};
use gaitfarm_protocol::sensors::Image;
use std::path::Path;

pub fn save_png(image: &Image, path: &Path) -> anyhow::Result<()> {
    if !image.is_consistent() {
        bail!("the image claims {}x{} pixels but holds {}", image.width, image.height, image.pixels.len());
    }
    let file = std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), image.width as u32, image.height as u32);
    encoder.set_color(png::ColorType::Grayscale);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().with_context(|| format!("cannot write {}", path.display()))?;
    writer.write_image_data(&image.pixels).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}
