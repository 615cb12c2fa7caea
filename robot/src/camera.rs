//! The head camera: the ERS-7's 208 x 160 grayscale image of the world as its camera forms it
//! (`lens::CameraModel`), rendered analytically from the pattern's geometry rather than by
//! casting rays into the physics.
//!
//! Each row is exposed on its own: a rolling shutter reads the rows one after the other over
//! the readout time, and each row's exposure lasts the shutter time, so a row sees the world
//! from where the head was during its own exposure. For each pixel the renderer intersects the
//! rays through the pixel's left and right edges (bent by the lens's distortion) with the wall,
//! once where the row's exposure opened and once where it closed, and averages the pattern's
//! gray-level profile exactly over that footprint: motion smears edges into ramps as a real
//! shutter does, and a panning head skews vertical edges row by row. Then the light falls off
//! toward the corners (vignetting) and the sensor adds its noise, from a seeded generator, so
//! the same seed gives the same image.

use crate::lens::CameraModel;
use crate::pattern::{self, Profile};
use gaitfarm_protocol::sensors::{IMAGE_HEIGHT, IMAGE_WIDTH, Image};
use nalgebra::{Isometry3, Matrix3, Point3, Vector3};
use rand::RngCore;
use std::collections::VecDeque;
use std::sync::{Arc, OnceLock};

/// Camera pose in the world, millimetres; the camera looks along its +x, +y to its left, +z up.
pub type CameraPose = Isometry3<f64>;

/// Where the camera was over the last moments, oldest first: enough for one exposure.
#[derive(Debug, Clone)]
pub struct PoseHistory {
    samples: VecDeque<(f64, CameraPose)>,
    keep_s: f64,
}

impl PoseHistory {
    /// A history that keeps `keep_s` seconds of poses.
    pub fn new(keep_s: f64) -> Self {
        Self { samples: VecDeque::new(), keep_s }
    }

    /// A camera that stood still at `pose`, with the frame at `time_s`.
    pub fn still(pose: CameraPose, time_s: f64) -> Self {
        let mut history = Self::new(1.0);
        history.push(time_s, pose);
        history
    }

    /// Adds the pose at `time_s` (later than every pose before).
    pub fn push(&mut self, time_s: f64, pose: CameraPose) {
        self.samples.push_back((time_s, pose));
        // Keep one sample older than the span, to interpolate from.
        while self.samples.len() > 2 && self.samples[1].0 <= time_s - self.keep_s {
            self.samples.pop_front();
        }
    }

    pub fn clear(&mut self) {
        self.samples.clear();
    }

    /// The time of the newest pose: the frame's time.
    pub fn latest_s(&self) -> Option<f64> {
        self.samples.back().map(|s| s.0)
    }

    /// The pose at `time_s`, interpolated between the samples around it (held at the ends).
    pub fn at(&self, time_s: f64) -> Option<CameraPose> {
        let i = self.samples.partition_point(|s| s.0 <= time_s);
        if i == 0 {
            return self.samples.front().map(|s| s.1);
        }
        if i == self.samples.len() {
            return self.samples.back().map(|s| s.1);
        }
        let ((t0, a), (t1, b)) = (self.samples[i - 1], self.samples[i]);
        let share = if t1 > t0 { (time_s - t0) / (t1 - t0) } else { 0.0 };
        Some(a.lerp_slerp(&b, share))
    }
}

/// What a camera model does to each pixel, computed once per model: the rays of the pixel
/// edges through the lens, and the vignetting.
struct Optics {
    /// Per row, per column edge (0..=208): the undistorted normalised coordinates (right, down)
    /// of the point of the pixel edge at the row's centre.
    edge_directions: Vec<[f64; 2]>,
    /// The same, in single precision and one array per coordinate, for the rows that may see
    /// the board: four edges fit in a vector register, and a fifth of a micrometre on a wall
    /// 1.5 m away is far finer than the millimetres a pixel spans there.
    edge_right: Vec<f32>,
    edge_down: Vec<f32>,
    /// Per pixel: the share of the light vignetting leaves.
    vignette: Vec<f32>,
}

impl Optics {
    fn of(model: &CameraModel) -> Self {
        let (width, height) = (IMAGE_WIDTH as usize, IMAGE_HEIGHT as usize);
        let edge_directions: Vec<[f64; 2]> = (0..height)
            .flat_map(|row| {
                (0..EDGES).map(move |edge| {
                    let (x, y) = model.lens.normalised(edge as f64, row as f64 + 0.5);
                    [x, y]
                })
            })
            .collect();
        let vignette = (0..height)
            .flat_map(|row| {
                (0..width).map(move |column| match model.vignetting {
                    Some(v) => v.gain(column as f64 + 0.5, row as f64 + 0.5) as f32,
                    None => 1.0,
                })
            })
            .collect();
        let edge_right = edge_directions.iter().map(|d| d[0] as f32).collect();
        let edge_down = edge_directions.iter().map(|d| d[1] as f32).collect();
        Self { edge_directions, edge_right, edge_down, vignette }
    }

    /// The optics of `model`; the ERS-7's are computed once per process (a few milliseconds,
    /// which every robot configured would otherwise pay again).
    fn shared(model: &CameraModel) -> Arc<Self> {
        static ERS7: OnceLock<Arc<Optics>> = OnceLock::new();
        if *model == CameraModel::ERS7 {
            ERS7.get_or_init(|| Arc::new(Optics::of(&CameraModel::ERS7))).clone()
        } else {
            Arc::new(Optics::of(model))
        }
    }
}

pub struct Camera {
    model: CameraModel,
    profile: Profile,
    floor_level: f32,
    optics: Arc<Optics>,
    /// Where the current row's pixel edges meet the wall at the closing and at the opening
    /// pose. Each pixel's footprint is bounded by four of these.
    hits_close: RowHits,
    hits_open: RowHits,
    /// The current row's gray levels before the sensor's vignetting and noise.
    levels: [f32; IMAGE_WIDTH as usize],
    /// Gaussian noise at the 256 quantiles (k + 0.5) / 256: a uniform random byte indexes it.
    noise_quantiles: [f32; 256],
    noise_bytes: Vec<u8>,
}

const EDGES: usize = IMAGE_WIDTH as usize + 1;

impl Camera {
    pub fn new(model: CameraModel, floor_level: f32) -> Self {
        let (width, height) = (IMAGE_WIDTH as usize, IMAGE_HEIGHT as usize);
        Self {
            model,
            profile: Profile::of_pattern(),
            floor_level,
            optics: Optics::shared(&model),
            hits_close: RowHits::default(),
            hits_open: RowHits::default(),
            levels: [0.0; IMAGE_WIDTH as usize],
            noise_quantiles: std::array::from_fn(|k| {
                model.noise_sigma * normal_quantile((k as f64 + 0.5) / 256.0) as f32
            }),
            noise_bytes: vec![0; width * height],
        }
    }

    pub fn model(&self) -> &CameraModel {
        &self.model
    }

    /// Renders the frame whose exposure ended at the history's latest pose.
    pub fn render(&mut self, history: &PoseHistory, noise: &mut impl RngCore) -> Image {
        let (width, height) = (IMAGE_WIDTH as usize, IMAGE_HEIGHT as usize);
        let mut pixels = vec![0u8; width * height];
        let frame_s = history.latest_s().unwrap_or(0.0);
        let pose_at = |t: f64| history.at(t).unwrap_or_else(CameraPose::identity);
        // One random byte per pixel, turned into Gaussian noise by the quantile table.
        noise.fill_bytes(&mut self.noise_bytes);
        // The tables are read while the row buffers are written: hold them apart from `self`.
        let optics = Arc::clone(&self.optics);
        for row in 0..height {
            let close_s = frame_s - self.model.row_close_before_s(row);
            let close = RowRays::new(&pose_at(close_s));
            let open = RowRays::new(&pose_at(close_s - self.model.shutter_s));
            let directions = &optics.edge_directions[row * EDGES..(row + 1) * EDGES];
            if misses_board(&close, &open, directions) {
                self.levels = plain_row_levels(&close, directions, self.floor_level);
            } else {
                let row_edges = row * EDGES..(row + 1) * EDGES;
                let (right, down) = (&optics.edge_right[row_edges.clone()], &optics.edge_down[row_edges]);
                close.hit_wall(right, down, &mut self.hits_close);
                open.hit_wall(right, down, &mut self.hits_open);
                self.board_row_levels();
            }
            let row_pixels = &mut pixels[row * width..(row + 1) * width];
            let row_noise = &self.noise_bytes[row * width..(row + 1) * width];
            let row_vignette = &optics.vignette[row * width..(row + 1) * width];
            for (((pixel, &level), &vignette), &random) in
                row_pixels.iter_mut().zip(&self.levels).zip(row_vignette).zip(row_noise)
            {
                *pixel = self.expose(level, vignette, random);
            }
        }
        Image { width: IMAGE_WIDTH, height: IMAGE_HEIGHT, pixels }
    }

    /// A scene's gray level as the sensor records it: dimmed by vignetting above the black
    /// level, plus the noise that a uniform random byte stands for.
    #[inline]
    fn expose(&self, level: f32, vignette: f32, random: u8) -> u8 {
        let black = self.model.vignetting.map_or(0.0, |v| v.black_level);
        let dimmed = black + (level - black) * vignette;
        (dimmed + self.noise_quantiles[random as usize] + 0.5).clamp(0.0, 255.0) as u8
    }

    /// The levels of a row that may see the board, from its edges' wall hits: each pixel's
    /// level is the pattern's mean over the span of wall its four corners bound.
    fn board_row_levels(&mut self) {
        let (hits, open) = (&self.hits_close, &self.hits_open);
        let mut cursors = [0, 0];
        for (column, level) in self.levels.iter_mut().enumerate() {
            let (left, right) = (hits.y[column], hits.y[column + 1]);
            if left.is_nan() || right.is_nan() {
                // The ray through the pixel's centre, halfway between its edges' rays, looks
                // down at the floor or up at what lies beyond.
                let down = hits.dz[column] + hits.dz[column + 1] < 0.0;
                *level = if down { self.floor_level } else { pattern::BEYOND };
                continue;
            }
            let centre_z = 0.5 * (hits.z[column] + hits.z[column + 1]);
            if !(pattern::BOARD_Z_MM.0 as f32..=pattern::BOARD_Z_MM.1 as f32).contains(&centre_z) {
                *level = pattern::WALL;
                continue;
            }
            // `min` and `max` pass over an opening edge that missed the wall (NaN).
            let low = left.min(right).min(open.y[column]).min(open.y[column + 1]);
            let high = left.max(right).max(open.y[column]).max(open.y[column + 1]);
            *level = self.profile.mean_near(low as f64, high as f64, &mut cursors);
        }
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

/// Pixels apart at which a row that misses the board is probed: between two probes that see
/// the same thing (wall, floor or what lies beyond) every pixel does, since the wall's foot is
/// a straight line that crosses a row once.
const PLAIN_ROW_PROBE: usize = 16;

/// The levels of a row that misses the board, from probes and, between probes that differ,
/// every pixel.
fn plain_row_levels(rays: &RowRays, directions: &[[f64; 2]], floor: f32) -> [f32; IMAGE_WIDTH as usize] {
    let width = IMAGE_WIDTH as usize;
    let mut levels = [0.0; IMAGE_WIDTH as usize];
    let level = |column: usize| rays.elsewhere_or_wall(directions, column, floor);
    let mut start = 0;
    let mut start_level = level(0);
    while start < width - 1 {
        let end = (start + PLAIN_ROW_PROBE).min(width - 1);
        let end_level = level(end);
        if end_level == start_level {
            levels[start..=end].fill(start_level);
        } else {
            levels[start] = start_level;
            for (column, slot) in levels.iter_mut().enumerate().take(end + 1).skip(start + 1) {
                *slot = level(column);
            }
        }
        (start, start_level) = (end, end_level);
    }
    levels
}

/// Whether a row cannot see the board: its rays meet the wall's plane, at both poses, all above
/// or all below the board. The height where they meet changes smoothly along a row (a straight
/// line on the wall, bent a little by the lens), so five rays across the row decide. A ray that
/// meets the floor first meets the wall's plane below the floor, so rows of floor are decided
/// here too; a ray that looks away from the wall leaves the row to be rendered pixel by pixel.
fn misses_board(close: &RowRays, open: &RowRays, directions: &[[f64; 2]]) -> bool {
    let last = directions.len() - 1;
    let probes = [0, last / 4, last / 2, 3 * last / 4, last];
    let (mut below, mut above) = (true, true);
    for rays in [close, open] {
        for &edge in &probes {
            let Some(z) = rays.wall_plane_z(&directions[edge]) else { return false };
            below &= z < pattern::BOARD_Z_MM.0;
            above &= z > pattern::BOARD_Z_MM.1;
        }
    }
    below || above
}

/// Where a row's pixel edges meet the wall, (y, z) in mm, NaN for an edge whose ray meets the
/// floor first or nothing; and each edge ray's upward component, which tells the floor from
/// what lies beyond.
struct RowHits {
    y: [f32; EDGES],
    z: [f32; EDGES],
    dz: [f32; EDGES],
}

impl Default for RowHits {
    fn default() -> Self {
        Self { y: [f32::NAN; EDGES], z: [f32::NAN; EDGES], dz: [0.0; EDGES] }
    }
}

/// The rays of one row at one pose, in world coordinates: the ray through the undistorted
/// normalised point (x right, y down) is `forward - x * left - y * up`.
struct RowRays {
    origin: Vector3<f64>,
    axes: Matrix3<f64>,
}

impl RowRays {
    fn new(pose: &CameraPose) -> Self {
        Self { origin: pose.translation.vector, axes: pose.rotation.to_rotation_matrix().into_inner() }
    }

    #[inline(always)]
    fn direction(&self, normalised: &[f64; 2]) -> Vector3<f64> {
        self.axes.column(0) - self.axes.column(1) * normalised[0] - self.axes.column(2) * normalised[1]
    }

    /// Where the ray through a pixel edge meets the wall, as (y, z) in mm, if it meets the wall
    /// before the floor.
    fn wall(&self, normalised: &[f64; 2]) -> Option<(f64, f64)> {
        let d = self.direction(normalised);
        let o = &self.origin;
        // In front of the wall (o.x < 0) looking at it (d.x > 0), and not down at the floor
        // first: with d.z < 0 the floor is nearer when -o.z / d.z < -o.x / d.x, which is
        // o.x d.z > o.z d.x without dividing.
        if d.x <= 1e-12 || o.x >= 0.0 || (d.z < -1e-12 && o.x * d.z > o.z * d.x) {
            return None;
        }
        let to_wall = -o.x / d.x;
        Some((o.y + d.y * to_wall, o.z + d.z * to_wall))
    }

    /// The height (mm) at which the ray meets the wall's plane, floor or not, if it looks at
    /// the wall from in front of it.
    fn wall_plane_z(&self, normalised: &[f64; 2]) -> Option<f64> {
        let d = self.direction(normalised);
        let o = &self.origin;
        (d.x > 1e-12 && o.x < 0.0).then(|| o.z + d.z * (-o.x / d.x))
    }

    /// Every pixel edge's wall hit along the row, from the edges' normalised coordinates, as
    /// [`RowRays::wall`] finds them but in single precision and without branches, so that the
    /// row computes four edges at a time.
    fn hit_wall(&self, right: &[f32], down: &[f32], hits: &mut RowHits) {
        let [fx, fy, fz] = [0, 1, 2].map(|i| self.axes[(i, 0)] as f32);
        let [lx, ly, lz] = [0, 1, 2].map(|i| self.axes[(i, 1)] as f32);
        let [ux, uy, uz] = [0, 1, 2].map(|i| self.axes[(i, 2)] as f32);
        let [ox, oy, oz] = [0, 1, 2].map(|i| self.origin[i] as f32);
        let edges = right.iter().zip(down).zip(hits.y.iter_mut().zip(hits.z.iter_mut()).zip(hits.dz.iter_mut()));
        for ((&x, &y), ((hit_y, hit_z), up)) in edges {
            let (dx, dy, dz) = (fx - lx * x - ux * y, fy - ly * x - uy * y, fz - lz * x - uz * y);
            let meets = (dx > 1e-9) & (ox < 0.0) & !((dz < -1e-9) & (ox * dz > oz * dx));
            let to_wall = if meets { -ox / dx } else { f32::NAN };
            (*hit_y, *hit_z, *up) = (oy + dy * to_wall, oz + dz * to_wall, dz);
        }
    }

    /// The level of pixel `column` in a row that does not see the board: the plain wall, the
    /// floor, or whatever lies beyond.
    fn elsewhere_or_wall(&self, directions: &[[f64; 2]], column: usize, floor: f32) -> f32 {
        let centre = centre_of(directions, column);
        if self.wall(&centre).is_some() { pattern::WALL } else { self.elsewhere(directions, column, floor) }
    }

    /// The level of a pixel whose ray misses the wall: the floor, or whatever lies beyond.
    fn elsewhere(&self, directions: &[[f64; 2]], column: usize, floor: f32) -> f32 {
        if self.direction(&centre_of(directions, column)).z < -1e-12 { floor } else { pattern::BEYOND }
    }
}

/// The normalised point of a pixel's centre, between its two edges.
fn centre_of(directions: &[[f64; 2]], column: usize) -> [f64; 2] {
    let (a, b) = (directions[column], directions[column + 1]);
    [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])]
}

/// Projects a world point (mm) into the image of `lens` at `pose`: (column, row) in pixels, or
/// `None` behind the camera. Written independently of the renderer, for checking it.
pub fn project(lens: &crate::lens::Lens, pose: &CameraPose, point: Point3<f64>) -> Option<(f64, f64)> {
    lens.project(pose.inverse_transform_point(&point).coords)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lens::Vignetting;
    use nalgebra::{Translation3, UnitQuaternion};
    use rand::SeedableRng;

    fn ers7() -> Camera {
        Camera::new(CameraModel::ERS7, 100.0)
    }

    /// Where a row's levels cross `mid` near `column`, sub-pixel.
    fn crossing(image: &Image, row: usize, column: f64, mid: impl Fn(usize) -> f32) -> Option<f64> {
        let levels: Vec<f32> = (0..IMAGE_WIDTH as usize).map(|c| image.get(c, row).unwrap() as f32).collect();
        let c = column.floor() as usize;
        (c.saturating_sub(4)..(c + 4).min(levels.len() - 1)).find_map(|i| {
            let (l0, l1) = (levels[i] - mid(i), levels[i + 1] - mid(i + 1));
            (l0.signum() != l1.signum()).then(|| i as f64 + 0.5 + (l0 / (l0 - l1)) as f64)
        })
    }

    #[test]
    fn pattern_edges_appear_where_the_lens_projects_them() {
        // Standing 1.2 m from the wall, 200 mm to the side, turned a little, camera at 250 mm.
        let pose = CameraPose::from_parts(
            Translation3::new(-1200.0, 200.0, 250.0),
            UnitQuaternion::from_euler_angles(0.0, 0.05, -0.12),
        );
        for model in [CameraModel::ERS7, CameraModel::data_sheet_pinhole()] {
            let mut camera = Camera::new(model, 100.0);
            let image = camera.render(&PoseHistory::still(pose, 1.0), &mut rand_chacha::ChaCha8Rng::seed_from_u64(1));
            let (_, row) = project(&model.lens, &pose, Point3::new(0.0, 0.0, 250.0)).unwrap();
            let row = row.floor() as usize;
            // The midpoint between black and white as the sensor records it, vignetting included.
            let black = model.vignetting.map_or(0.0, |v| v.black_level);
            let mid = |c: usize| {
                let gain = model.vignetting.map_or(1.0, |v| v.gain(c as f64 + 0.5, row as f64 + 0.5)) as f32;
                black + (0.5 * (pattern::BLACK + pattern::WHITE) - black) * gain
            };
            for y in pattern::LANDMARKS_MM {
                // The edge where it crosses the row's centre line.
                let (c0, r0) = project(&model.lens, &pose, Point3::new(0.0, y, 200.0)).unwrap();
                let (c1, r1) = project(&model.lens, &pose, Point3::new(0.0, y, 300.0)).unwrap();
                let column = c0 + (c1 - c0) * (row as f64 + 0.5 - r0) / (r1 - r0);
                let found = crossing(&image, row, column, mid).expect("an edge near the projected column");
                assert!((found - column).abs() < 0.5, "landmark {y}: rendered {found}, projected {column}");
            }
        }
    }

    #[test]
    fn noise_has_the_stated_spread() {
        let camera = ers7();
        let mean = camera.noise_quantiles.iter().sum::<f32>() / 256.0;
        let sd = (camera.noise_quantiles.iter().map(|n| n * n).sum::<f32>() / 256.0).sqrt();
        let sigma = CameraModel::ERS7.noise_sigma;
        assert!(mean.abs() < 1e-4);
        assert!((sd - sigma).abs() < 0.05 * sigma, "sd {sd}");
        assert!((normal_quantile(0.975) - 1.959964).abs() < 1e-6);
    }

    #[test]
    fn rows_of_floor_take_the_plain_path_and_show_the_floor() {
        // 1 m from the wall, looking 60 degrees down: the bottom rows see only the floor.
        let pose = CameraPose::from_parts(
            Translation3::new(-1000.0, 0.0, 250.0),
            UnitQuaternion::from_euler_angles(0.0, 60f64.to_radians(), 0.0),
        );
        let model = CameraModel { vignetting: None, noise_sigma: 0.0, ..CameraModel::ERS7 };
        let optics = Optics::of(&model);
        let rays = RowRays::new(&pose);
        let bottom = &optics.edge_directions[(IMAGE_HEIGHT as usize - 1) * EDGES..];
        assert!(rays.wall(&bottom[EDGES / 2]).is_none(), "the bottom row looks at the floor");
        assert!(misses_board(&rays, &rays, bottom));
        let image = Camera::new(model, 100.0)
            .render(&PoseHistory::still(pose, 1.0), &mut rand_chacha::ChaCha8Rng::seed_from_u64(3));
        let last = IMAGE_HEIGHT as usize - 1;
        assert!((0..IMAGE_WIDTH as usize).all(|c| image.get(c, last) == Some(100)), "the floor's level, 100");
    }

    #[test]
    fn the_corners_are_darker_than_the_centre() {
        // The plain wall, far to the side of the board, fills the image evenly.
        let pose = CameraPose::from_parts(Translation3::new(-300.0, 2000.0, 250.0), UnitQuaternion::identity());
        let image = ers7().render(&PoseHistory::still(pose, 1.0), &mut rand_chacha::ChaCha8Rng::seed_from_u64(2));
        let mean = |c0: usize, r0: usize| {
            let pixels = (r0..r0 + 6).flat_map(|r| (c0..c0 + 6).map(move |c| (c, r)));
            pixels.map(|(c, r)| image.get(c, r).unwrap() as f64).sum::<f64>() / 36.0
        };
        let (middle, corner) = (mean(101, 77), mean(0, 0));
        assert!((middle - pattern::WALL as f64).abs() < 2.0, "middle {middle}");
        let v = Vignetting::ERS7;
        let expected = v.black_level as f64 + (pattern::WALL - v.black_level) as f64 * v.gain(3.0, 3.0);
        assert!((corner - expected).abs() < 2.0, "corner {corner}, expected {expected}");
        assert!(corner < 0.75 * middle, "corner {corner}, middle {middle}");
    }

    /// A camera 1.5 m from the wall, panning left at `rate` rad/s through the frame ending at 1 s.
    fn panning(rate: f64) -> PoseHistory {
        let mut history = PoseHistory::new(0.1);
        for k in 0..=20 {
            let t = 1.0 - 0.04 + 0.002 * k as f64;
            let yaw = rate * (t - 1.0);
            history.push(
                t,
                CameraPose::from_parts(
                    Translation3::new(-1500.0, 0.0, 250.0),
                    UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
                ),
            );
        }
        history
    }

    #[test]
    fn a_fast_pan_smears_edges_along_the_pan_and_skews_them_row_by_row() {
        let model = CameraModel::ERS7;
        let mut camera = ers7();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let rate = 4.0;
        let (still_history, pan_history) = (panning(0.0), panning(rate));
        let still = camera.render(&still_history, &mut rng);
        let panned = camera.render(&pan_history, &mut rng);
        // Smear: in a middle row, the ramps across the bars' edges widen by about the shutter's
        // sweep, rate * 1/100 s * f = 8 px each.
        let ramp_pixels = |image: &Image, row: usize| {
            (0..IMAGE_WIDTH as usize).filter(|&c| (70..180).contains(&image.get(c, row).unwrap())).count()
        };
        let widening = ramp_pixels(&panned, 80) as f64 - ramp_pixels(&still, 80) as f64;
        let sweep = rate * model.shutter_s * model.lens.fx;
        assert!(
            widening > 0.5 * sweep * 6.0,
            "ramps widened by {widening} px over the six edges in view, sweep {sweep:.1}"
        );
        // Skew: row by row, M sits where the head pointed in the middle of that row's own
        // exposure. The camera turns left, so the world moves right in the image, and later
        // rows see M further right.
        let m_column = |image: &Image, history: &PoseHistory, row: usize| {
            let middle_s = 1.0 - model.row_close_before_s(row) - 0.5 * model.shutter_s;
            let pose = history.at(middle_s).unwrap();
            let z = 250.0 - (row as f64 + 0.5 - model.lens.cy) / model.lens.fy * 1500.0;
            let (expected, _) = project(&model.lens, &pose, Point3::new(0.0, 0.0, z)).unwrap();
            let mid = |_: usize| 0.5 * (pattern::BLACK + pattern::WHITE);
            let found = crossing(image, row, expected, mid).expect("M near where the lens puts it");
            (found, expected)
        };
        let (top, top_expected) = m_column(&panned, &pan_history, 70);
        let (bottom, bottom_expected) = m_column(&panned, &pan_history, 90);
        assert!(
            (top - top_expected).abs() < 1.0 && (bottom - bottom_expected).abs() < 1.0,
            "{top} {top_expected} {bottom} {bottom_expected}"
        );
        let skew = bottom - top;
        let expected = rate * model.readout_s * 20.0 / 160.0 * model.lens.fx;
        assert!(skew > 0.6 * expected && skew < 1.4 * expected, "skew {skew:.2} px, expected {expected:.2}");
        let still_skew = m_column(&still, &still_history, 90).0 - m_column(&still, &still_history, 70).0;
        assert!(still_skew.abs() < 0.3, "a still camera's edge is straight: {still_skew}");
        // A global shutter does not skew.
        let global_model = CameraModel { readout_s: 0.0, ..model };
        let image = Camera::new(global_model, 100.0).render(&pan_history, &mut rng);
        let pose = pan_history.at(1.0 - 0.5 * model.shutter_s).unwrap();
        let (near, _) = project(&model.lens, &pose, Point3::new(0.0, 0.0, 250.0)).unwrap();
        let at_row = |row| crossing(&image, row, near, |_| 127.5).expect("M in a globally exposed row");
        let global_skew = at_row(90) - at_row(70);
        assert!(global_skew.abs() < 0.3, "global shutter skew {global_skew}");
    }
}
