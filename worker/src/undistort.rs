//! Undoes what the ERS-7's optics do to an image before the pattern is looked for, as a robot's
//! vision does with its calibration tables: the lens's distortion (the image is resampled onto
//! the same camera without it, so the pattern's straight edges are straight again) and the
//! vignetting (each pixel's level above the black level is divided by the share of the light
//! that reached it). The rolling shutter and the motion blur stay: a robot cannot undo them
//! from one image.

use gaitfarm_protocol::sensors::{IMAGE_HEIGHT, IMAGE_WIDTH, Image};
use gaitfarm_robot::lens::{CameraModel, Lens};

/// One output pixel: the four raw pixels it is interpolated from (the first's index; the others
/// are right of it and below) with their weights, and the vignetting correction.
#[derive(Debug, Clone, Copy)]
struct Sample {
    index: u32,
    right: f32,
    down: f32,
    gain: f32,
}

#[derive(Debug, Clone)]
pub struct Undistorter {
    /// The camera the output images are taken with.
    pinhole: Lens,
    black_level: f32,
    /// `None` for a camera without distortion or vignetting: images pass unchanged.
    samples: Option<Vec<Sample>>,
}

impl Undistorter {
    pub fn new(model: &CameraModel) -> Self {
        let pinhole = model.lens.pinhole();
        let black_level = model.vignetting.map_or(0.0, |v| v.black_level);
        if model.lens.is_pinhole() && model.vignetting.is_none() {
            return Self { pinhole, black_level, samples: None };
        }
        let (width, height) = (IMAGE_WIDTH as usize, IMAGE_HEIGHT as usize);
        let lens = model.lens;
        let samples = (0..height)
            .flat_map(|row| (0..width).map(move |column| (column, row)))
            .map(|(column, row)| {
                // The output pixel's centre, seen through the real lens.
                let x = (column as f64 + 0.5 - pinhole.cx) / pinhole.fx;
                let y = (row as f64 + 0.5 - pinhole.cy) / pinhole.fy;
                let (xd, yd) = lens.distort(x, y);
                let (raw_column, raw_row) = (lens.cx + lens.fx * xd, lens.cy + lens.fy * yd);
                // Pixel centres sit at k + 0.5: interpolate between the four around the point.
                let (u, v) = (
                    (raw_column - 0.5).clamp(0.0, (width - 1) as f64 - 1e-9),
                    (raw_row - 0.5).clamp(0.0, (height - 1) as f64 - 1e-9),
                );
                let (u0, v0) = (u.floor() as usize, v.floor() as usize);
                let light = model.vignetting.map_or(1.0, |vig| vig.gain(raw_column, raw_row));
                Sample {
                    index: (v0 * width + u0) as u32,
                    right: (u - u0 as f64) as f32,
                    down: (v - v0 as f64) as f32,
                    gain: (1.0 / light) as f32,
                }
            })
            .collect();
        Self { pinhole, black_level, samples: Some(samples) }
    }

    /// The camera of the images [`Undistorter::apply`] returns.
    pub fn pinhole(&self) -> &Lens {
        &self.pinhole
    }

    /// The image as the distortion-free, evenly lit camera would have taken it; an image of the
    /// wrong size is returned as it is (the detector refuses it).
    pub fn apply<'a>(&self, image: &'a Image) -> std::borrow::Cow<'a, Image> {
        let Some(samples) = &self.samples else { return std::borrow::Cow::Borrowed(image) };
        let (width, height) = (IMAGE_WIDTH as usize, IMAGE_HEIGHT as usize);
        if !image.is_consistent() || image.width as usize != width || image.height as usize != height {
            return std::borrow::Cow::Owned(image.clone());
        }
        let raw = &image.pixels;
        let last_column = width - 1;
        let pixels = samples
            .iter()
            .map(|s| {
                let i = s.index as usize;
                // The right and lower neighbours; at the last column or row, the pixel itself.
                let right = if i % width < last_column { i + 1 } else { i };
                let below = if i + width < raw.len() { i + width } else { i };
                let below_right = if right + width < raw.len() { right + width } else { right };
                let top = raw[i] as f32 + (raw[right] as f32 - raw[i] as f32) * s.right;
                let bottom = raw[below] as f32 + (raw[below_right] as f32 - raw[below] as f32) * s.right;
                let level = top + (bottom - top) * s.down;
                (self.black_level + (level - self.black_level) * s.gain + 0.5).clamp(0.0, 255.0) as u8
            })
            .collect();
        std::borrow::Cow::Owned(Image { width: image.width, height: image.height, pixels })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gaitfarm_robot::camera::{Camera, CameraPose, PoseHistory, project};
    use nalgebra::{Point3, Translation3, UnitQuaternion};
    use rand::SeedableRng;

    #[test]
    fn undistorted_edges_lie_where_the_pinhole_puts_them() {
        let pose = CameraPose::from_parts(
            Translation3::new(-900.0, 150.0, 240.0),
            UnitQuaternion::from_euler_angles(0.04, 0.08, -0.25),
        );
        let model = CameraModel::ERS7;
        let raw = Camera::new(model, 100.0)
            .render(&PoseHistory::still(pose, 1.0), &mut rand_chacha::ChaCha8Rng::seed_from_u64(4));
        let undistorter = Undistorter::new(&model);
        let image = undistorter.apply(&raw);
        // Along a row through the board, the landmark B appears where the distortion-free
        // camera projects it, and white is white again across the image.
        let (c0, r0) = project(undistorter.pinhole(), &pose, Point3::new(0.0, 200.0, 150.0)).unwrap();
        let (c1, r1) = project(undistorter.pinhole(), &pose, Point3::new(0.0, 200.0, 350.0)).unwrap();
        let row = (0.5 * (r0 + r1)).floor() as usize;
        let column = c0 + (c1 - c0) * (row as f64 + 0.5 - r0) / (r1 - r0);
        let levels: Vec<f32> = (0..208).map(|c| image.get(c, row).unwrap() as f32).collect();
        let mid = 0.5 * (25.0 + 230.0);
        let c = column.floor() as usize;
        let found = (c - 3..c + 3)
            .find_map(|i| {
                let (l0, l1) = (levels[i] - mid, levels[i + 1] - mid);
                (l0.signum() != l1.signum()).then(|| i as f64 + 0.5 + (l0 / (l0 - l1)) as f64)
            })
            .expect("an edge near B");
        assert!((found - column).abs() < 0.3, "B at {found}, pinhole puts it at {column}");
    }

    #[test]
    fn a_pinhole_camera_passes_images_through() {
        let model = CameraModel::data_sheet_pinhole();
        let image = Image { width: 208, height: 160, pixels: (0..208 * 160).map(|i| (i % 251) as u8).collect() };
        assert_eq!(*Undistorter::new(&model).apply(&image), image);
        let broken = Image { width: 208, height: 160, pixels: vec![1; 5] };
        assert_eq!(*Undistorter::new(&CameraModel::ERS7).apply(&broken), broken);
    }
}
