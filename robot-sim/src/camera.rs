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

#[derive(Debug, Clone, Copy)]
struct EdgeHit {
    y: f64,
    z: f64,
    integral: f64,
}

pub struct Camera {
    profile: Profile,
    floor_level: f32,
    /// Per column edge (0..=208) of the current row: where the edge's ray meets the wall at the
    /// closing and at the opening pose, and the profile's integral there. Each pixel's
    /// footprint is bounded by four of these, so its mean level needs no search.
    edges_close: Vec<Option<EdgeHit>>,
    edges_open: Vec<Option<EdgeHit>>,
    /// Gaussian noise of [`NOISE_SIGMA`] at the 256 quantiles (k + 0.5) / 256: a uniform random
    /// byte indexes it.
    noise_quantiles: [f32; 256],
    noise_bytes: Vec<u8>,
}

impl Camera {
    pub fn new(floor_level: f32) -> Self {
        let edges = IMAGE_WIDTH as usize + 1;
        Self {
            profile: Profile::of_pattern(),
            floor_level,
            edges_close: vec![None; edges],
            edges_open: vec![None; edges],
            noise_quantiles: std::array::from_fn(|k| NOISE_SIGMA * normal_quantile((k as f64 + 0.5) / 256.0) as f32),
            noise_bytes: vec![0; IMAGE_WIDTH as usize * IMAGE_HEIGHT as usize],
        }
    }

    /// Renders the image of an exposure from `open` (shutter opens) to `close`.
    pub fn render(&mut self, open: &CameraPose, close: &CameraPose, noise: &mut impl RngCore) -> Image {
        let (width, height) = (IMAGE_WIDTH as usize, IMAGE_HEIGHT as usize);
        let mut pixels = vec![0u8; width * height];
        // One random byte per pixel, turned into Gaussian noise by the quantile table.
        noise.fill_bytes(&mut self.noise_bytes);
        let (close_rows, open_rows) = (RowRays::new(close), RowRays::new(open));
        for row in 0..height {
            let r = row as f64 + 0.5;
            let (close_row, open_row) = (close_rows.row(r), open_rows.row(r));
            let row_pixels = &mut pixels[row * width..(row + 1) * width];
            if misses_board(&close_row, &open_row) {
                let row_noise = &self.noise_bytes[row * width..(row + 1) * width];
                for (column, (pixel, &n)) in row_pixels.iter_mut().zip(row_noise).enumerate() {
                    let level = close_row.elsewhere_or_wall(column as f64 + 0.5, self.floor_level);
                    *pixel = self.with_noise(level, n);
                }
                continue;
            }
            let (mut close_segment, mut open_segment) = (0, 0);
            for edge in 0..=width {
                let profile = &self.profile;
                self.edges_close[edge] = close_row.wall(edge as f64).map(|(y, z)| EdgeHit {
                    y,
                    z,
                    integral: profile.integral_near(y, &mut close_segment),
                });
                self.edges_open[edge] = open_row.wall(edge as f64).map(|(y, z)| EdgeHit {
                    y,
                    z,
                    integral: profile.integral_near(y, &mut open_segment),
                });
            }
            let row_noise = &self.noise_bytes[row * width..(row + 1) * width];
            for (column, (pixel, &n)) in row_pixels.iter_mut().zip(row_noise).enumerate() {
                *pixel = self.with_noise(self.pixel(&close_row, column), n);
            }
        }
        Image { width: IMAGE_WIDTH, height: IMAGE_HEIGHT, pixels }
    }

    /// A gray level plus the noise that a uniform random byte stands for.
    #[inline]
    fn with_noise(&self, level: f32, random: u8) -> u8 {
        (level + self.noise_quantiles[random as usize] + 0.5).clamp(0.0, 255.0) as u8
    }

    fn pixel(&self, close_row: &Row, column: usize) -> f32 {
        let (Some(left), Some(right)) = (self.edges_close[column], self.edges_close[column + 1]) else {
            return close_row.elsewhere(column as f64 + 0.5, self.floor_level);
        };
        let centre_z = 0.5 * (left.z + right.z);
        if centre_z < pattern::BOARD_Z_MM.0 || centre_z > pattern::BOARD_Z_MM.1 {
            return pattern::WALL;
        }
        let (mut low, mut high) = if left.y <= right.y { (left, right) } else { (right, left) };
        for corner in [self.edges_open[column], self.edges_open[column + 1]].into_iter().flatten() {
            if corner.y < low.y {
                low = corner;
            }
            if corner.y > high.y {
                high = corner;
            }
        }
        if high.y - low.y < 1e-9 {
            return self.profile.level(low.y);
        }
        ((high.integral - low.integral) / (high.y - low.y)) as f32
    }
}

/// The standard normal distribution's quantile function (Acklam's rational approximation,
/// relative error below 1.2e-9).
fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.38357751867269e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] =
        [-5.447609879822406e1, 1.615858368580409e2, -1.556989798598866e2, 6.680131188771972e1, -1.328068155288572e1];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [7.784695709041462e-3, 3.224671290700398e-1, 2.445134137142996, 3.754408661907416];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// Whether a row cannot see the board: its rays meet the wall at both ends, at both poses,
/// all above or all below the board. The height of the wall hit is monotonic along a row (a
/// straight line in the image maps to a straight line on the wall), so the ends decide.
fn misses_board(close: &Row, open: &Row) -> bool {
    let ends = [close.wall(0.0), close.wall(IMAGE_WIDTH as f64), open.wall(0.0), open.wall(IMAGE_WIDTH as f64)];
    let Some(heights) = ends.iter().map(|hit| hit.map(|(_, z)| z)).collect::<Option<Vec<f64>>>() else {
        return false;
    };
    heights.iter().all(|&z| z < pattern::BOARD_Z_MM.0) || heights.iter().all(|&z| z > pattern::BOARD_Z_MM.1)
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

    /// The level of a ray in a row that does not see the board: the plain wall, the floor, or
    /// whatever lies beyond.
    fn elsewhere_or_wall(&self, column: f64, floor: f32) -> f32 {
        if self.wall(column).is_some() { pattern::WALL } else { self.elsewhere(column, floor) }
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
    fn noise_has_the_stated_spread() {
        let camera = Camera::new(100.0);
        let mean = camera.noise_quantiles.iter().sum::<f32>() / 256.0;
        let sd = (camera.noise_quantiles.iter().map(|n| n * n).sum::<f32>() / 256.0).sqrt();
        assert!(mean.abs() < 1e-4);
        assert!((sd - NOISE_SIGMA).abs() < 0.05 * NOISE_SIGMA, "sd {sd}");
        assert!((normal_quantile(0.975) - 1.959964).abs() < 1e-6);
    }

    #[test]
    fn motion_blurs_edges_into_ramps() {
        let close = CameraPose::from_parts(Translation3::new(-1000.0, 0.0, 250.0), UnitQuaternion::identity());
        let open = CameraPose::from_parts(
            Translation3::new(-1000.0, 0.0, 250.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.03),
        );
        let mut camera = Camera::new(100.0);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let sharp = camera.render(&close, &close, &mut rng);
        let blurred = camera.render(&open, &close, &mut rng);
        let mid_levels = |image: &Image| {
            (0..IMAGE_WIDTH as usize).filter(|&c| (60..190).contains(&image.get(c, 80).unwrap())).count()
        };
        assert!(mid_levels(&blurred) > mid_levels(&sharp) + 6);
    }
}
