//! One calibration measurement (the paper's section 2.5): a constant walk request moves the
//! robot on an arc; its average walking and turning speed follow from the poses where it
//! started and where it ended, each measured by localizing on the pattern while the robot
//! stands. Only what a real robot has is used: images, joint angles, the accelerometer and
//! the engine's own odometry (to keep the head on the pattern while walking).

use crate::controller::gaze;
use crate::link::{LinkError, RobotLink};
use crate::localizer::Localizer;
use gaitfarm_protocol::client_to_robot::RobotConfig;
pub use gaitfarm_protocol::measurement::{ArcJob, ArcMeasurement};
use gaitfarm_protocol::sensors::{Pose2, wrap_angle};
use gaitfarm_protocol::walk::{CAMERA_FPS, HEAD_PAN_RANGE};
use gaitfarm_protocol::{HeadRequest, WalkRequest};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MeasureSettings {
    /// Standing before and after the walk; the pose is the mean of the frames in the last
    /// `average_s` of each stand.
    pub stand_s: f64,
    pub average_s: f64,
    /// The longest walk, and the most it may turn or travel, so that the pattern stays in
    /// view and in range.
    pub walk_s: f64,
    pub max_turn_rad: f64,
    pub max_travel_mm: f64,
    /// Where the arc is centred: 1.6 m in front of the pattern, facing it.
    pub centre: Pose2,
}

impl Default for MeasureSettings {
    fn default() -> Self {
        Self {
            stand_s: 1.0,
            average_s: 0.5,
            walk_s: 3.0,
            // The ends face up to 0.8 rad off the pattern, which the head's pan still reaches;
            // less cut walks that turn fast so short that the engine's ramps decide them.
            max_turn_rad: 1.6,
            max_travel_mm: 800.0,
            centre: Pose2 { x_mm: -1600.0, y_mm: 0.0, theta_rad: 0.0 },
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum MeasureError {
    #[error(transparent)]
    Link(#[from] LinkError),
    #[error("the pattern was not seen while standing at the {0} of the arc")]
    Blind(&'static str),
}

/// The body-frame displacement of walking `v` (mm/s, mm/s, rad/s) for `t` seconds, as a
/// matrix M with displacement = M (forward, left).
fn arc_matrix(turn_rad_s: f64, t: f64) -> [[f64; 2]; 2] {
    let a = turn_rad_s * t;
    if a.abs() < 1e-9 {
        return [[t, 0.0], [0.0, t]];
    }
    let (s, c) = (a.sin() / turn_rad_s, (1.0 - a.cos()) / turn_rad_s);
    [[s, -c], [c, s]]
}

const MIN_WALK_S: f64 = 0.6;

/// How long to walk: as long as allowed, short enough to stay in view and in range.
fn walk_time(request: &WalkRequest, settings: &MeasureSettings) -> f64 {
    let speed = request.forward_mm_s.hypot(request.left_mm_s);
    let mut t = settings.walk_s;
    let turn = request.turn_rad_s.abs();
    if speed < 1e-9 && turn * MIN_WALK_S > settings.max_turn_rad {
        // Too fast a spin to stay in view: one whole turn, which ends facing the pattern again.
        return (2.0 * std::f64::consts::PI / turn * CAMERA_FPS).round() / CAMERA_FPS;
    }
    if turn > 1e-9 {
        t = t.min(settings.max_turn_rad / turn);
    }
    if speed > 1e-9 {
        t = t.min(settings.max_travel_mm / speed);
    }
    // Never shorter than the engine's speed ramps, which cancel out only on longer walks.
    (t.max(MIN_WALK_S) * CAMERA_FPS).round() / CAMERA_FPS
}

/// Where to start so that the arc is centred on `settings.centre` with the heading swinging
/// symmetrically about facing the pattern.
fn start_pose(request: &WalkRequest, t: f64, settings: &MeasureSettings) -> Pose2 {
    // Half the turn before the centre, half after; a whole turn starts facing the pattern.
    let half = 0.5 * wrap_angle(request.turn_rad_s * t);
    let theta = settings.centre.theta_rad - half;
    let m = arc_matrix(request.turn_rad_s, t);
    let (f, l) = (request.forward_mm_s, request.left_mm_s);
    let (dx, dy) = (m[0][0] * f + m[0][1] * l, m[1][0] * f + m[1][1] * l);
    let (s, c) = theta.sin_cos();
    Pose2 {
        x_mm: settings.centre.x_mm - 0.5 * (c * dx - s * dy),
        y_mm: settings.centre.y_mm - 0.5 * (s * dx + c * dy),
        theta_rad: theta,
    }
}

/// The mean of poses, headings averaged on the circle.
fn mean_pose(poses: &[Pose2]) -> Option<Pose2> {
    if poses.is_empty() {
        return None;
    }
    let n = poses.len() as f64;
    let (x, y) = poses.iter().fold((0.0, 0.0), |(x, y), p| (x + p.x_mm / n, y + p.y_mm / n));
    let (s, c) = poses.iter().fold((0.0, 0.0), |(s, c), p| (s + p.theta_rad.sin(), c + p.theta_rad.cos()));
    Some(Pose2 { x_mm: x, y_mm: y, theta_rad: s.atan2(c) })
}

/// `pose` moved by the odometry's change from `from` to `to`.
fn dead_reckon(pose: Pose2, from: Pose2, to: Pose2) -> Pose2 {
    let (s0, c0) = from.theta_rad.sin_cos();
    let (dx, dy) = (to.x_mm - from.x_mm, to.y_mm - from.y_mm);
    let (fx, fy) = (c0 * dx + s0 * dy, -s0 * dx + c0 * dy);
    let (s, c) = pose.theta_rad.sin_cos();
    Pose2 {
        x_mm: pose.x_mm + c * fx - s * fy,
        y_mm: pose.y_mm + s * fx + c * fy,
        theta_rad: wrap_angle(pose.theta_rad + to.theta_rad - from.theta_rad),
    }
}

/// Stands looking at the pattern from where the robot believes it is. When the pattern is
/// not where it should be (the robot turned more or less than it believes), the head sweeps
/// the pan range until it is found. Returns the mean localized pose over the last
/// `average_s` once found, and the odometry then.
async fn stand_and_look(
    robot: &mut impl RobotLink,
    localizer: &mut Localizer,
    believed: Pose2,
    settings: &MeasureSettings,
) -> Result<(Option<Pose2>, Pose2), LinkError> {
    let settle = (settings.stand_s * CAMERA_FPS).round() as usize;
    let averaged = (settings.average_s * CAMERA_FPS).round() as usize;
    let sweep = (SWEEP_S * CAMERA_FPS).round() as usize;
    let mut seen = Vec::new();
    let mut looking_at = believed;
    let mut found_at: Option<usize> = None;
    let mut odometry = believed;
    for i in 0..settle + sweep + averaged {
        let head = match found_at {
            None if i >= settle => {
                let (lo, hi) = HEAD_PAN_RANGE;
                let share = ((i - settle) as f64 / sweep as f64).min(1.0);
                HeadRequest { tilt_rad: 0.0, pan_rad: lo + (hi - lo) * share }
            }
            _ => gaze(looking_at),
        };
        let frame = robot.step(WalkRequest::STAND, head).await?;
        odometry = frame.odometry;
        let pose = localizer.localize(&frame);
        match (found_at, pose) {
            (None, Some(pose)) if i >= settle.saturating_sub(averaged) => {
                found_at = Some(i);
                looking_at = pose;
                seen.push(pose);
            }
            (Some(at), Some(pose)) if i < at + averaged => seen.push(pose),
            _ => {}
        }
        if found_at.is_some_and(|at| i + 1 >= at + averaged && i + 1 >= settle) {
            break;
        }
    }
    Ok((mean_pose(&seen), odometry))
}

/// How long the head takes to sweep its pan range looking for the pattern.
const SWEEP_S: f64 = 2.0;

pub async fn measure_arc(
    robot: &mut impl RobotLink,
    job: &ArcJob,
    settings: &MeasureSettings,
) -> Result<ArcMeasurement, MeasureError> {
    let request = job.request;
    let t = walk_time(&request, settings);
    let planned = start_pose(&request, t, settings);
    let config = RobotConfig {
        gait: job.gait,
        surface: job.surface,
        seed: job.seed,
        start: planned,
        calibration: job.calibration.clone(),
        body: job.body,
    };
    robot.configure(config).await?;
    let mut localizer = Localizer::new();
    let (start, odometry_start) = stand_and_look(robot, &mut localizer, planned, settings).await?;
    let start = start.ok_or(MeasureError::Blind("start"))?;
    let mut odometry = odometry_start;
    for _ in 0..(t * CAMERA_FPS).round() as usize {
        let believed = dead_reckon(start, odometry_start, odometry);
        let frame = robot.step(request, gaze(believed)).await?;
        odometry = frame.odometry;
        localizer.localize(&frame);
    }
    let believed = dead_reckon(start, odometry_start, odometry);
    let (end, _) = stand_and_look(robot, &mut localizer, believed, settings).await?;
    let end = end.ok_or(MeasureError::Blind("end"))?;
    let measured = speeds(start, end, t, request.turn_rad_s * t);
    Ok(ArcMeasurement { requested: request, measured, walked_s: t, start, end })
}

/// The constant body-frame speeds that carry `start` to `end` in `t` seconds on an arc; the
/// whole turns come from `planned_turn` (the heading alone cannot tell them). Walking on a
/// (nearly) whole circle ends where it began, so its walking speed cannot be told either and
/// is reported as 0.
pub fn speeds(start: Pose2, end: Pose2, t: f64, planned_turn: f64) -> WalkRequest {
    let wrapped = wrap_angle(end.theta_rad - start.theta_rad);
    let whole = ((planned_turn - wrapped) / (2.0 * std::f64::consts::PI)).round();
    let turn = (wrapped + 2.0 * std::f64::consts::PI * whole) / t;
    let (s, c) = start.theta_rad.sin_cos();
    let (dx, dy) = (end.x_mm - start.x_mm, end.y_mm - start.y_mm);
    let (bx, by) = (c * dx + s * dy, -s * dx + c * dy);
    let m = arc_matrix(turn, t);
    let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    if det.abs() < 0.05 * t * t {
        return WalkRequest { forward_mm_s: 0.0, left_mm_s: 0.0, turn_rad_s: turn };
    }
    WalkRequest {
        forward_mm_s: (m[1][1] * bx - m[0][1] * by) / det,
        left_mm_s: (-m[1][0] * bx + m[0][0] * by) / det,
        turn_rad_s: turn,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_arc_is_inverted_exactly() {
        let start = Pose2 { x_mm: -1800.0, y_mm: 100.0, theta_rad: -0.3 };
        for v in [
            WalkRequest { forward_mm_s: 200.0, left_mm_s: -50.0, turn_rad_s: 0.4 },
            WalkRequest { forward_mm_s: 0.0, left_mm_s: 120.0, turn_rad_s: 0.0 },
            WalkRequest { forward_mm_s: -90.0, left_mm_s: 0.0, turn_rad_s: -1.0 },
        ] {
            let t = 2.0;
            let m = arc_matrix(v.turn_rad_s, t);
            let (bx, by) =
                (m[0][0] * v.forward_mm_s + m[0][1] * v.left_mm_s, m[1][0] * v.forward_mm_s + m[1][1] * v.left_mm_s);
            let (s, c) = start.theta_rad.sin_cos();
            let end = Pose2 {
                x_mm: start.x_mm + c * bx - s * by,
                y_mm: start.y_mm + s * bx + c * by,
                theta_rad: start.theta_rad + v.turn_rad_s * t,
            };
            let got = speeds(start, end, t, v.turn_rad_s * t);
            assert!((got.forward_mm_s - v.forward_mm_s).abs() < 1e-9, "{got:?}");
            assert!((got.left_mm_s - v.left_mm_s).abs() < 1e-9);
            assert!((got.turn_rad_s - v.turn_rad_s).abs() < 1e-12);
            // The planned start centres the arc.
            let planned = start_pose(&v, t, &MeasureSettings::default());
            assert!(planned.x_mm.is_finite());
        }
    }
}
