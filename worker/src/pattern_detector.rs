//! Finds the localization pattern in a camera image and the image lines of its three landmark
//! edges.
//!
//! Row by row: the dark runs (below the midpoint between the pattern's black and white) are
//! found with sub-pixel ends; every five consecutive runs are tried against the bar code's ten
//! edges by fitting a one-dimensional homography (column as a projective function of the wall's
//! y), which holds exactly for a pinhole camera at any angle to the wall. A row that fits
//! within a fraction of a pixel gives the columns of A, M and B from the fitted map, so all ten
//! edges steady each landmark. Across rows, a straight line is fitted to each landmark's
//! columns: the landmarks are vertical edges, straight lines in the image.

use gaitfarm_protocol::sensors::Image;
use gaitfarm_robot::pattern::{BARS_MM, LANDMARKS_MM};

/// Gray level separating the bars from the board: halfway between black (25) and white (230).
const DARK_BELOW: f32 = 128.0;
/// Largest RMS residual (px) of a row's ten edges against the fitted homography.
const MAX_ROW_RESIDUAL_PX: f64 = 0.6;
/// Largest difference between a run's edge and the model's after mapping A and B onto each
/// other, as a share of the distance from A to B (the first, cheap test of a row).
const AFFINE_TOLERANCE: f64 = 0.13;
/// Rows needed before the pattern counts as seen.
pub const MIN_ROWS: usize = 5;
/// Rows left out at each end of the rows that show the pattern.
const EDGE_ROWS_DROPPED: usize = 2;
/// A row whose landmark columns sit further than this (px) from the fitted lines is dropped.
const MAX_LINE_RESIDUAL_PX: f64 = 1.0;

/// A landmark edge in the image: column = `column` + `slope` * (row - `row`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeLine {
    pub row: f64,
    pub column: f64,
    pub slope: f64,
}

impl EdgeLine {
    pub fn column_at(&self, row: f64) -> f64 {
        self.column + self.slope * (row - self.row)
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// A, M and B, in the order of `pattern::LANDMARKS_MM`.
    pub landmarks: [EdgeLine; 3],
    /// The first and last image rows (pixel centres) the pattern was found in.
    pub rows: (f64, f64),
    pub rows_used: usize,
}

/// The bar code's edges in image order (left to right: decreasing wall y), millimetres.
fn model_edges() -> [f64; 10] {
    let mut edges = [0.0; 10];
    for (i, (low, high)) in BARS_MM.iter().rev().enumerate() {
        edges[2 * i] = *high;
        edges[2 * i + 1] = *low;
    }
    edges
}

/// Dark runs of one row as (left end, right end), sub-pixel, in pixel coordinates whose
/// integer k is the left edge of pixel k (so pixel k's centre is k + 0.5). A run cut off by the
/// image's border has `None` for the end it would have beyond it.
fn dark_runs(row: &[u8]) -> Vec<(Option<f64>, Option<f64>)> {
    let mut runs = Vec::new();
    let crossing = |i: usize| {
        // Between the centres of pixels i - 1 and i.
        let (a, b) = (row[i - 1] as f32, row[i] as f32);
        (i as f64 - 0.5) + ((DARK_BELOW - a) / (b - a)) as f64
    };
    let dark = |i: usize| (row[i] as f32) < DARK_BELOW;
    let mut start = match row.first() {
        Some(_) if dark(0) => Some(None),
        _ => None,
    };
    for i in 1..row.len() {
        if !dark(i - 1) && dark(i) {
            start = Some(Some(crossing(i)));
        } else if dark(i - 1) && !dark(i) {
            if let Some(left) = start.take() {
                runs.push((left, Some(crossing(i))));
            }
        }
    }
    if let Some(left) = start {
        runs.push((left, None));
    }
    runs
}

/// Least-squares fit of column = (h0 y + h1) / (h2 y + 1); returns the map and its RMS residual.
fn fit_homography(ys: &[f64], columns: &[f64]) -> Option<([f64; 3], f64)> {
    // Linear in h: h0 y + h1 - column y h2 = column. Scale y to keep the system well conditioned.
    let scale = 1.0 / 300.0;
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut atb = nalgebra::Vector3::<f64>::zeros();
    for (&y, &c) in ys.iter().zip(columns) {
        let ys = y * scale;
        let row = nalgebra::Vector3::new(ys, 1.0, -c * ys);
        ata += row * row.transpose();
        atb += row * c;
    }
    let h = ata.lu().solve(&atb)?;
    let map = [h[0] * scale, h[1], h[2] * scale];
    let residual = ys.iter().zip(columns).map(|(&y, &c)| (apply(&map, y) - c).powi(2)).sum::<f64>() / ys.len() as f64;
    Some((map, residual.sqrt()))
}

fn apply(map: &[f64; 3], y: f64) -> f64 {
    (map[0] * y + map[1]) / (map[2] * y + 1.0)
}

/// Columns of A, M and B in one row, if the row shows the bar code. The outer end of an outer
/// bar may be cut off by the image's border (a pattern that fills the image from near by):
/// the landmarks are the outer bars' inner edges, and the other nine edges still fix the map.
fn match_row(row: &[u8]) -> Option<[f64; 3]> {
    let runs = dark_runs(row);
    let model = model_edges();
    // Edges 1 and 8 are B and A, the outer bars' inner edges: always inside the image.
    let (model_b, model_span) = (model[1], model[8] - model[1]);
    let mut best: Option<(f64, [f64; 3])> = None;
    for window in runs.windows(5) {
        let edges: Vec<Option<f64>> = window.iter().flat_map(|&(l, r)| [l, r]).collect();
        // Only the window's two outermost ends may be cut.
        if edges[1..9].iter().any(Option::is_none) {
            continue;
        }
        let (b, span) = (edges[1]?, edges[8]? - edges[1]?);
        if span < 6.0 {
            continue;
        }
        // A cheap affine check first: normalised edge positions near the model's.
        let affine_ok = edges
            .iter()
            .zip(model)
            .all(|(e, m)| e.is_none_or(|e| ((e - b) / span - (m - model_b) / model_span).abs() < AFFINE_TOLERANCE));
        if !affine_ok {
            continue;
        }
        let (ys, columns): (Vec<f64>, Vec<f64>) =
            model.iter().zip(&edges).filter_map(|(&m, e)| e.map(|e| (m, e))).unzip();
        let Some((map, residual)) = fit_homography(&ys, &columns) else { continue };
        if residual > MAX_ROW_RESIDUAL_PX || best.is_some_and(|(r, _)| r <= residual) {
            continue;
        }
        best = Some((residual, LANDMARKS_MM.map(|y| apply(&map, y))));
    }
    best.map(|(_, columns)| columns)
}

fn fit_line(points: &[(f64, f64)]) -> EdgeLine {
    let n = points.len() as f64;
    let row = points.iter().map(|p| p.0).sum::<f64>() / n;
    let column = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 - row).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - row) * (p.1 - column)).sum();
    let slope = if sxx > 1e-9 { sxy / sxx } else { 0.0 };
    EdgeLine { row, column, slope }
}

/// Finds the pattern, or `None` if fewer than [`MIN_ROWS`] rows show it consistently.
pub fn detect(image: &Image) -> Option<Detection> {
    if !image.is_consistent() {
        return None;
    }
    let width = image.width as usize;
    let mut matches: Vec<(f64, [f64; 3])> = image
        .pixels
        .chunks_exact(width)
        .enumerate()
        .filter_map(|(r, row)| match_row(row).map(|columns| (r as f64 + 0.5, columns)))
        .collect();
    // Rows at the board's top and bottom mix the board with the wall and pull the edges; the
    // outermost rows of the run are left out.
    if matches.len() >= MIN_ROWS + 2 * EDGE_ROWS_DROPPED {
        matches.drain(..EDGE_ROWS_DROPPED);
        matches.truncate(matches.len() - EDGE_ROWS_DROPPED);
    }
    for _ in 0..2 {
        if matches.len() < MIN_ROWS {
            return None;
        }
        let lines: [EdgeLine; 3] =
            std::array::from_fn(|k| fit_line(&matches.iter().map(|(r, c)| (*r, c[k])).collect::<Vec<_>>()));
        let before = matches.len();
        matches.retain(|(r, c)| (0..3).all(|k| (lines[k].column_at(*r) - c[k]).abs() <= MAX_LINE_RESIDUAL_PX));
        if matches.len() == before {
            break;
        }
    }
    if matches.len() < MIN_ROWS {
        return None;
    }
    let landmarks = std::array::from_fn(|k| fit_line(&matches.iter().map(|(r, c)| (*r, c[k])).collect::<Vec<_>>()));
    let rows = (matches.first()?.0, matches.last()?.0);
    Some(Detection { landmarks, rows, rows_used: matches.len() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::undistort::Undistorter;
    use gaitfarm_protocol::sensors::IMAGE_WIDTH;
    use gaitfarm_robot::camera::{Camera, CameraPose, PoseHistory, project};
    use gaitfarm_robot::lens::CameraModel;
    use nalgebra::{Point3, Translation3, UnitQuaternion};
    use rand::SeedableRng;

    /// A still frame of the ERS-7's camera, undistorted as the robot does.
    fn still_frame(pose: &CameraPose, seed: u64) -> Image {
        let raw = Camera::new(CameraModel::ERS7, 100.0)
            .render(&PoseHistory::still(*pose, 1.0), &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed));
        undistorter().apply(&raw).into_owned()
    }

    fn undistorter() -> Undistorter {
        Undistorter::new(&CameraModel::ERS7)
    }

    #[test]
    fn finds_the_landmarks_where_the_projection_puts_them() {
        for (x, y, yaw, roll) in [
            (-800.0, 0.0, 0.0, 0.0),
            (-1500.0, 300.0, -0.15, 0.05),
            (-2500.0, -600.0, 0.2, -0.03),
            (-700.0, -250.0, 0.3, 0.1),
        ] {
            let pose = CameraPose::from_parts(
                Translation3::new(x, y, 260.0),
                UnitQuaternion::from_euler_angles(roll, 0.02, yaw),
            );
            let detection = detect(&still_frame(&pose, 3)).unwrap_or_else(|| panic!("no pattern seen from ({x}, {y})"));
            assert_landmarks_where_projected(&detection, &pose, &format!("from ({x}, {y})"));
        }
    }

    /// Each landmark's line crosses the detection's middle row within 0.3 px of where the
    /// landmark's vertical edge, projected through the undistorted camera, crosses it.
    fn assert_landmarks_where_projected(detection: &Detection, pose: &CameraPose, case: &str) {
        let row = 0.5 * (detection.rows.0 + detection.rows.1);
        let pinhole = undistorter().pinhole().to_owned();
        for (k, landmark) in LANDMARKS_MM.iter().enumerate() {
            // Intersect the projected edge (two points) with the row.
            let (c0, r0) = project(&pinhole, pose, Point3::new(0.0, *landmark, 120.0)).unwrap();
            let (c1, r1) = project(&pinhole, pose, Point3::new(0.0, *landmark, 380.0)).unwrap();
            let expected = c0 + (c1 - c0) * (row - r0) / (r1 - r0);
            let found = detection.landmarks[k].column_at(row);
            assert!((found - expected).abs() < 0.3, "{case}: landmark {landmark} at {found}, projected {expected}");
        }
    }

    #[test]
    fn finds_the_pattern_in_still_frames_from_0_6_to_2_6_m() {
        // The camera 0.6 to 2.6 m from the wall, straight in front of the pattern and off to
        // either side, facing the pattern's centre; every distance, every side, three seeds.
        for step in 0..=10 {
            let distance = 600.0 + 200.0 * step as f64;
            for side in [-0.25, 0.0, 0.25] {
                let (x, y) = (-distance, side * distance);
                let yaw = (-y).atan2(-x);
                for seed in 0..3 {
                    let pose = CameraPose::from_parts(
                        Translation3::new(x, y, 230.0),
                        UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
                    );
                    assert!(
                        detect(&still_frame(&pose, seed)).is_some(),
                        "the pattern was not found from {distance} mm, side {side}, seed {seed}"
                    );
                }
            }
        }
    }

    #[test]
    fn an_outer_bar_cut_off_by_the_image_border_still_gives_the_landmarks() {
        // 0.6 m from the wall, turned so that one outer bar runs off the image's side.
        for (yaw, border) in [(-0.13, 0usize), (0.13, IMAGE_WIDTH as usize - 1)] {
            let pose = CameraPose::from_parts(
                Translation3::new(-600.0, 0.0, 250.0),
                UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
            );
            let image = still_frame(&pose, 5);
            let middle = &image.pixels[80 * IMAGE_WIDTH as usize..81 * IMAGE_WIDTH as usize];
            assert!((middle[border] as f32) < DARK_BELOW, "the bar reaches the border (yaw {yaw})");
            let detection = detect(&image).unwrap_or_else(|| panic!("no pattern seen with yaw {yaw}"));
            assert_landmarks_where_projected(&detection, &pose, &format!("yaw {yaw}"));
        }
    }

    #[test]
    fn an_image_without_the_pattern_gives_nothing() {
        let away = CameraPose::from_parts(
            Translation3::new(-1000.0, 0.0, 260.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 2.5),
        );
        assert!(detect(&still_frame(&away, 3)).is_none());
        let broken = Image { width: 208, height: 160, pixels: vec![0; 10] };
        assert!(detect(&broken).is_none());
    }
}
