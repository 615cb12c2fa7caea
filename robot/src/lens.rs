//! The ERS-7 camera's optics and sensor as one model, shared by the renderer (which images the
//! world through it) and the robot's own vision (which undoes what it can): the lens with its
//! distortion, vignetting, the shutter, the rolling readout and the sensor's noise. Each
//! setting names its source in `CameraModel::ERS7`.
//!
//! Image coordinates are pixels with (0, 0) the top-left corner of the image, so pixel k's
//! centre is at k + 0.5 (OpenCV and Tekkotsu count from the first pixel's centre: their cx is
//! ours less 0.5). The camera frame looks along +x, with +y to its left and +z up.

use gaitfarm_protocol::eye::EyeVariant;
use gaitfarm_protocol::sensors::{IMAGE_HEIGHT, IMAGE_WIDTH};
use nalgebra::Vector3;

/// A pinhole with Bouguet's distortion model (two radial terms, two tangential), in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lens {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub k1: f64,
    pub k2: f64,
    pub p1: f64,
    pub p2: f64,
}

impl Lens {
    /// One calibrated ERS-7 at 208 x 160 (Tekkotsu's tekkotsu.xml, ers7.md): fx 198.8, fy 200.3,
    /// cx 102.7, cy 85.0 (plus half a pixel here), k1 -0.147, k2 0.385, p1 -0.0035, p2 0.00013.
    pub const ERS7: Lens =
        Lens { fx: 198.8, fy: 200.3, cx: 103.2, cy: 85.5, k1: -0.147, k2: 0.385, p1: -0.0035, p2: 0.00013 };

    /// The exact pinhole of Sony's data sheet: the 56.9 degree field of view across 208 pixels
    /// (f = 104 / tan(28.45 deg), about 192 px), centred, without distortion.
    pub fn data_sheet() -> Lens {
        let f = (IMAGE_WIDTH as f64 / 2.0) / (56.9f64.to_radians() / 2.0).tan();
        Lens {
            fx: f,
            fy: f,
            cx: IMAGE_WIDTH as f64 / 2.0,
            cy: IMAGE_HEIGHT as f64 / 2.0,
            k1: 0.0,
            k2: 0.0,
            p1: 0.0,
            p2: 0.0,
        }
    }

    /// This lens as another robot's: its focal lengths, principal point and k1 moved by `eye`.
    pub fn varied(&self, eye: &EyeVariant) -> Lens {
        Lens {
            fx: self.fx * eye.focal,
            fy: self.fy * eye.focal,
            cx: self.cx + eye.principal_px[0],
            cy: self.cy + eye.principal_px[1],
            k1: self.k1 + eye.k1,
            ..*self
        }
    }

    /// The same pinhole without its distortion: the camera an undistorted image is taken with.
    pub fn pinhole(&self) -> Lens {
        Lens { k1: 0.0, k2: 0.0, p1: 0.0, p2: 0.0, ..*self }
    }

    pub fn is_pinhole(&self) -> bool {
        self.k1 == 0.0 && self.k2 == 0.0 && self.p1 == 0.0 && self.p2 == 0.0
    }

    /// Normalised undistorted coordinates (right, down) to distorted ones.
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let r2 = x * x + y * y;
        let radial = 1.0 + self.k1 * r2 + self.k2 * r2 * r2;
        (
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// The inverse of [`Lens::distort`], by fixed-point iteration (converges in a few steps for
    /// a lens this mild; 20 leave an error far below a thousandth of a pixel).
    pub fn undistort(&self, xd: f64, yd: f64) -> (f64, f64) {
        let (mut x, mut y) = (xd, yd);
        for _ in 0..20 {
            let (dx, dy) = self.distort(x, y);
            x += xd - dx;
            y += yd - dy;
        }
        (x, y)
    }

    /// The normalised undistorted coordinates of an image point.
    pub fn normalised(&self, column: f64, row: f64) -> (f64, f64) {
        self.undistort((column - self.cx) / self.fx, (row - self.cy) / self.fy)
    }

    /// The ray (camera frame, not normalised) through an image point.
    pub fn ray(&self, column: f64, row: f64) -> Vector3<f64> {
        let (x, y) = self.normalised(column, row);
        Vector3::new(1.0, -x, -y)
    }

    /// The image point a camera-frame direction is seen at, or `None` behind the camera.
    pub fn project(&self, direction: Vector3<f64>) -> Option<(f64, f64)> {
        if direction.x <= 0.0 {
            return None;
        }
        let (x, y) = self.distort(-direction.y / direction.x, -direction.z / direction.x);
        Some((self.cx + self.fx * x, self.cy + self.fy * y))
    }
}

/// Light falling off toward the image's corners: the raw level above the black level is the
/// scene's times (r^2 + 1)^-exponent, with r the distance from the image centre over
/// `radius_px`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vignetting {
    pub radius_px: f64,
    pub exponent: f64,
    pub black_level: f32,
}

impl Vignetting {
    /// A Japanese OPEN-R team's correction for the ERS-7 (ReviseImage, ers7.md): multiply by
    /// (r^2 + 1)^1.5 with r = distance / 200 px, 1.71 in the corners, so the corners keep 0.58
    /// of the centre's light, within the 0.5 to 0.76 that rUNSWift's per-channel tables give;
    /// black level about 20 (rUNSWift).
    pub const ERS7: Vignetting = Vignetting { radius_px: 200.0, exponent: 1.5, black_level: 20.0 };

    /// How much of the scene's light reaches the pixel whose centre is at (column, row).
    pub fn gain(&self, column: f64, row: f64) -> f64 {
        let (dx, dy) = (column - IMAGE_WIDTH as f64 / 2.0, row - IMAGE_HEIGHT as f64 / 2.0);
        let r2 = (dx * dx + dy * dy) / (self.radius_px * self.radius_px);
        (1.0 + r2).powf(-self.exponent)
    }
}

/// Everything about the camera that shapes an image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraModel {
    pub lens: Lens,
    pub vignetting: Option<Vignetting>,
    /// Exposure time of each row (s).
    pub shutter_s: f64,
    /// Rolling shutter: the time from the first row's exposure to the last one's (s); 0 for a
    /// global shutter.
    pub readout_s: f64,
    /// Standard deviation of the sensor's noise, gray levels.
    pub noise_sigma: f32,
}

impl CameraModel {
    /// The ERS-7 as it is.
    /// - lens: [`Lens::ERS7`], one robot's calibration (Tekkotsu);
    /// - vignetting: [`Vignetting::ERS7`];
    /// - shutter: 1/100 s, Sony's default setting;
    /// - readout 30 ms: the MB86S03 is a CMOS sensor, read row after row at a constant rate
    ///   through each 33.3 ms frame (30 fps); its readout time is not published, and a sensor
    ///   of its kind leaves about a tenth of the frame for vertical blanking;
    /// - noise 2.5 gray levels: not published either; an SNR of 40 dB, usual for a 1/4" CMOS
    ///   sensor at its default 0 dB gain in room light, is 255 / 100 levels (each +6 dB of gain
    ///   would double it).
    pub const ERS7: CameraModel = CameraModel {
        lens: Lens::ERS7,
        vignetting: Some(Vignetting::ERS7),
        shutter_s: 0.01,
        readout_s: 0.030,
        noise_sigma: 2.5,
    };

    /// The camera gaitfarm simulated before the ERS-7's defects: the data sheet's exact pinhole,
    /// a global shutter, no vignetting; the same shutter time and noise. For comparisons.
    pub fn data_sheet_pinhole() -> CameraModel {
        CameraModel { lens: Lens::data_sheet(), vignetting: None, readout_s: 0.0, ..CameraModel::ERS7 }
    }

    /// How long before the frame's time the first row's exposure opens (s).
    pub fn exposure_span_s(&self) -> f64 {
        self.readout_s + self.shutter_s
    }

    /// When row `row`'s exposure closes, in seconds before the frame's time: the last row
    /// closes at the frame's time.
    pub fn row_close_before_s(&self, row: usize) -> f64 {
        let height = IMAGE_HEIGHT as f64;
        self.readout_s * (1.0 - (row as f64 + 0.5) / height)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_and_rays_are_inverse() {
        let lens = Lens::ERS7;
        for (column, row) in [(0.0, 0.0), (104.0, 80.0), (208.0, 160.0), (30.5, 140.25), (190.0, 12.0)] {
            let ray = lens.ray(column, row);
            let (c, r) = lens.project(ray).unwrap();
            assert!((c - column).abs() < 1e-6 && (r - row).abs() < 1e-6, "({column}, {row}) -> ({c}, {r})");
        }
        assert!(lens.project(Vector3::new(-1.0, 0.0, 0.0)).is_none());
    }

    #[test]
    fn the_ers7_lens_bends_the_image_by_about_a_pixel_at_most() {
        let lens = Lens::ERS7;
        let pinhole = lens.pinhole();
        let worst = (0..=20)
            .flat_map(|i| (0..=20).map(move |j| (i as f64 * 10.4, j as f64 * 8.0)))
            .map(|(c, r)| {
                let (pc, pr) = pinhole.project(lens.ray(c, r)).unwrap();
                (pc - c).hypot(pr - r)
            })
            .fold(0.0, f64::max);
        assert!(worst > 0.5 && worst < 3.0, "largest displacement {worst} px");
    }

    #[test]
    fn the_corners_keep_about_three_fifths_of_the_light() {
        let v = Vignetting::ERS7;
        assert!((v.gain(104.0, 80.0) - 1.0).abs() < 1e-12);
        let corner = v.gain(0.0, 0.0);
        assert!((0.5..0.76).contains(&corner), "{corner}");
    }

    #[test]
    fn rows_close_one_after_the_other() {
        let m = CameraModel::ERS7;
        assert!((m.row_close_before_s(0) - 0.030 * (1.0 - 0.5 / 160.0)).abs() < 1e-12);
        assert!(m.row_close_before_s(159) < 1e-3);
        assert_eq!(CameraModel::data_sheet_pinhole().row_close_before_s(0), 0.0);
    }

    #[test]
    fn the_data_sheet_focal_length_is_about_192_px() {
        assert!((Lens::data_sheet().fx - 192.0).abs() < 0.5);
    }
}
