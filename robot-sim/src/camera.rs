//! The head camera: a 208 x 160 grayscale pinhole looking along the head's x axis, rendered
//! analytically from the pattern's geometry rather than by casting rays into the physics.
//!
//! For each pixel the renderer intersects the rays through the pixel's left and right edges
//! with the wall, once at the pose where the shutter opened and once where it closed (the
//! ERS-7's default 1/100 s), and averages the pattern's gray-level profile exactly over that
//! footprint: motion smears edges into ramps as a real shutter does. Sensor noise is added
//! from a seeded generator, so the same seed gives the same image.

use crate::pattern::{self, Profile};
use gaitfarm_protocol::sensors::{IMAGE_HEIGHT, IMAGE_WIDTH, Image};
use nalgebra::{Isometry3, Point3, Vector3};
use rand::RngCore;

/// Field of view of the ERS-7 camera: 56.9 x 45.2 degrees.
pub const HORIZONTAL_FOV_DEG: f64 = 56.9;
/// Focal length in pixels at 208 x 160: 104 / tan(28.45 deg).
pub fn focal_px() -> f64 {
    (IMAGE_WIDTH as f64 / 2.0) / (HORIZONTAL_FOV_DEG.to_radians() / 2.0).tan()
}
/// Standard deviation of the sensor noise, gray levels.
pub const NOISE_SIGMA: f32 = 2.5;
pub const SHUTTER_S: f64 = 0.01;

/// Camera pose in the world, millimetres; the camera looks along its +x, +y to its left, +z up.
pub type CameraPose = Isometry3<f64>;

/// Ray direction (camera frame) through image point (column, row), both in pixel units with
/// (0, 0) the top-left corner of the image.
pub fn ray(column: f64, row: f64) -> Vector3<f64> {
    let f = focal_px();
    Vector3::new(f, IMAGE_WIDTH as f64 / 2.0 - column, IMAGE_HEIGHT as f64 / 2.0 - row)
}

pub struct Camera {
    profile: Profile,
    floor_level: f32,
    /// Per column edge (0..=208): the wall y of the edge's ray at the closing pose, reused
    /// between rows.
    edges_close: Vec<Option<(f64, f64)>>,
    edges_open: Vec<Option<(f64, f64)>>,
}

impl Camera {
    pub fn new(floor_level: f32) -> Self {
        let edges = IMAGE_WIDTH as usize + 1;
        Self {
            profile: Profile::of_pattern(),
            floor_level,
            edges_close: vec![None; edges],
            edges_open: vec![None; edges],
        }
    }

    /// Renders the image of an exposure from `open` (shutter opens) to `close`.
    pub fn render(&mut self, open: &CameraPose, close: &CameraPose, noise: &mut impl RngCore) -> Image {
        let (width, height) = (IMAGE_WIDTH as usize, IMAGE_HEIGHT as usize);
        let mut pixels = vec![0u8; width * height];
        let mut noise_bits = 0u64;
        let (close_rows, open_rows) = (RowRays::new(close), RowRays::new(open));
        for row in 0..height {
            let r = row as f64 + 0.5;
            let (close_row, open_row) = (close_rows.row(r), open_rows.row(r));
            for edge in 0..=width {
                self.edges_close[edge] = close_row.wall(edge as f64);
                self.edges_open[edge] = open_row.wall(edge as f64);
            }
            for column in 0..width {
                let level = self.pixel(&close_row, column);
                if column % 4 == 0 {
                    noise_bits = noise.next_u64();
                }
                let shift = (column % 4) * 16;
                let (a, b) = ((noise_bits >> shift) as u8, (noise_bits >> (shift + 8)) as u8);
                // The sum of two uniform bytes: a triangular distribution, 104 levels wide at one
                // standard deviation, scaled to the sensor's noise.
                let n = (a as f32 + b as f32 - 255.0) * (NOISE_SIGMA / 104.1);
                pixels[row * width + column] = (level + n + 0.5).clamp(0.0, 255.0) as u8;
            }
        }
        Image { width: IMAGE_WIDTH, height: IMAGE_HEIGHT, pixels }
    }

    fn pixel(&self, close_row: &Row, column: usize) -> f32 {
        let corners = [
            self.edges_close[column],
            self.edges_close[column + 1],
            self.edges_open[column],
            self.edges_open[column + 1],
        ];
        let Some(centre_z) = corners[0].zip(corners[1]).map(|(a, b)| 0.5 * (a.1 + b.1)) else {
            return close_row.elsewhere(column as f64 + 0.5, self.floor_level);
        };
        if centre_z < pattern::BOARD_Z_MM.0 || centre_z > pattern::BOARD_Z_MM.1 {
            return pattern::WALL;
        }
        let ys = corners.iter().flatten().map(|c| c.0);
        let (low, high) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), y| (l.min(y), h.max(y)));
        self.profile.mean(low, high)
    }
}

/// The rays of one camera pose, in world coordinates, as a linear function of the image
/// position: the ray through (column, row) is `base + column * per_column + row * per_row`.
struct RowRays {
    origin: Vector3<f64>,
    base: Vector3<f64>,
    per_column: Vector3<f64>,
    per_row: Vector3<f64>,
}

/// The rays of one image row.
struct Row {
    origin: Vector3<f64>,
    base: Vector3<f64>,
    per_column: Vector3<f64>,
}

impl RowRays {
    fn new(pose: &CameraPose) -> Self {
        Self {
            origin: pose.translation.vector,
            base: pose.rotation * ray(0.0, 0.0),
            per_column: pose.rotation * -Vector3::y(),
            per_row: pose.rotation * -Vector3::z(),
        }
    }

    fn row(&self, row: f64) -> Row {
        Row { origin: self.origin, base: self.base + self.per_row * row, per_column: self.per_column }
    }
}

impl Row {
    /// Where the ray through `column` meets the wall, as (y, z) in mm, if it meets the wall
    /// before the floor.
    fn wall(&self, column: f64) -> Option<(f64, f64)> {
        let d = self.base + self.per_column * column;
        let to_wall = if d.x > 1e-12 { -self.origin.x / d.x } else { return None };
        if to_wall <= 0.0 || (d.z < -1e-12 && -self.origin.z / d.z < to_wall) {
            return None;
        }
        Some((self.origin.y + d.y * to_wall, self.origin.z + d.z * to_wall))
    }

    /// The level of a ray that misses the wall: the floor, or whatever lies beyond.
    fn elsewhere(&self, column: f64, floor: f32) -> f32 {
        let d = self.base + self.per_column * column;
        if d.z < -1e-12 { floor } else { pattern::BEYOND }
    }
}

/// Projects a world point (mm) into the image: (column, row) in pixels, or `None` behind the
/// camera. The inverse of [`ray`], written independently of the renderer for checking it.
pub fn project(pose: &CameraPose, point: Point3<f64>) -> Option<(f64, f64)> {
    let p = pose.inverse_transform_point(&point);
    if p.x <= 0.0 {
        return None;
    }
    let f = focal_px();
    Some((IMAGE_WIDTH as f64 / 2.0 - f * p.y / p.x, IMAGE_HEIGHT as f64 / 2.0 - f * p.z / p.x))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};
    use rand::SeedableRng;

    #[test]
    fn focal_length_matches_the_data_sheet() {
        assert!((focal_px() - 192.0).abs() < 0.5);
    }

    #[test]
    fn pattern_edges_appear_where_the_projection_puts_them() {
        // Standing 1.2 m from the wall, 200 mm to the side, turned a little, camera at 250 mm.
        let pose = CameraPose::from_parts(
            Translation3::new(-1200.0, 200.0, 250.0),
            UnitQuaternion::from_euler_angles(0.0, 0.05, -0.12),
        );
        let mut camera = Camera::new(100.0);
        let image = camera.render(&pose, &pose, &mut rand_chacha::ChaCha8Rng::seed_from_u64(1));
        let (_, row) = project(&pose, Point3::new(0.0, 0.0, 250.0)).unwrap();
        let row = row.round() as usize;
        for y in pattern::LANDMARKS_MM {
            let (column, _) = project(&pose, Point3::new(0.0, y, 250.0)).unwrap();
            // The edge is where the row crosses the midpoint between black and white.
            let mid = 0.5 * (pattern::BLACK + pattern::WHITE);
            let levels: Vec<f32> = (0..IMAGE_WIDTH as usize).map(|c| image.get(c, row).unwrap() as f32).collect();
            let c = column.floor() as usize;
            let crossing = (c.saturating_sub(3)..(c + 3))
                .find_map(|i| {
                    let (l0, l1) = (levels[i] - mid, levels[i + 1] - mid);
                    (l0.signum() != l1.signum()).then(|| i as f64 + 0.5 + (l0 / (l0 - l1)) as f64)
                })
                .expect("an edge near the projected column");
            assert!((crossing - column).abs() < 0.5, "landmark {y}: rendered {crossing}, projected {column}");
        }
    }

    #[test]
    fn motion_blurs_edges_into_ramps() {
        let close = CameraPose::from_parts(Translation3::new(-1000.0, 0.0, 250.0), UnitQuaternion::identity());
        let open = CameraPose::from_parts(Translation3::new(-1000.0, 0.0, 250.0), UnitQuaternion::from_euler_angles(0.0, 0.0, 0.03));
        let mut camera = Camera::new(100.0);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let sharp = camera.render(&close, &close, &mut rng);
        let blurred = camera.render(&open, &close, &mut rng);
        let mid_levels = |image: &Image| {
            (0..IMAGE_WIDTH as usize)
                .filter(|&c| (60..190).contains(&image.get(c, 80).unwrap()))
                .count()
        };
        assert!(mid_levels(&blurred) > mid_levels(&sharp) + 6);
    }
}
