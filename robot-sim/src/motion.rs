//! How a robot moves, from ground truth: what the top speeds, the real walks' checks and the
//! reevaluation of evolved sets measure.

use crate::ers7::Drive;
use crate::kinematics::knee_gap;
use crate::robot::{SimRobot, default_config};
use crate::world::SolverSettings;
use gaitfarm_protocol::client_to_robot::RobotConfig;
use gaitfarm_protocol::sensors::{SensorFrame, wrap_angle};
use gaitfarm_protocol::walk::{MAX_LINEAR_SPEED_MM_S, MAX_TURN_SPEED_RAD_S};
use gaitfarm_protocol::{GaitParams, HeadRequest, WalkRequest};
use serde::Serialize;

#[derive(Debug, thiserror::Error)]
pub enum MotionError {
    #[error("the parameter set is out of bounds: {0}")]
    OutOfBounds(String),
    #[error("no frame was stepped")]
    NoFrame,
}

/// What the body did over the timed stretch, in the body frame at its start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Motion {
    pub forward_mm_s: f64,
    pub left_mm_s: f64,
    pub turn_rad_s: f64,
    pub fell: bool,
    /// The least distance (mm) between one side's front and hind knee axes in any frame,
    /// run-up included (`kinematics::knee_gap`). The knees' housings meet at
    /// [`KNEE_HOUSINGS_MEET_MM`], a real ERS-7's at about [`CLOSEST_REAL_KNEE_GAP_MM`].
    pub knee_gap_mm: f64,
}

/// Walks `gait` with a constant request and measures the body's motion from ground truth after
/// `run_up_s`, over `timed_s`.
pub fn measure_motion(
    gait: GaitParams,
    settings: SolverSettings,
    request: WalkRequest,
    run_up_s: f64,
    timed_s: f64,
) -> Result<Motion, MotionError> {
    let mut robot = nominal_robot(gait, settings)?;
    measure(&mut robot, |robot| robot.step(request, HeadRequest::default()), run_up_s, timed_s)
}

/// The nominal robot walking `gait`, with the paper's servos and pipeline.
fn nominal_robot(gait: GaitParams, settings: SolverSettings) -> Result<SimRobot, MotionError> {
    let config = RobotConfig { gait, ..default_config() };
    SimRobot::with_drive(config, settings, Drive::paper()).map_err(|e| MotionError::OutOfBounds(e.to_string()))
}

/// The body's motion from ground truth while `step` advances `robot` one camera frame at a
/// time, after `run_up_s` and over `timed_s`: each frame's displacement in the body's own frame
/// then, so that a walk that also turns is measured along its own axes.
pub fn measure(
    robot: &mut SimRobot,
    mut step: impl FnMut(&mut SimRobot) -> SensorFrame,
    run_up_s: f64,
    timed_s: f64,
) -> Result<Motion, MotionError> {
    let run_up = (run_up_s * 30.0).round().max(1.0) as usize;
    let timed = (timed_s * 30.0).round().max(1.0) as usize;
    let (mut forward, mut left, mut turned) = (0.0, 0.0, 0.0);
    let mut previous: Option<(f64, gaitfarm_protocol::sensors::Pose2)> = None;
    let mut start_s = 0.0;
    let mut knee_gap_mm = f64::INFINITY;
    for i in 0..run_up + timed {
        let frame = step(robot);
        knee_gap_mm = knee_gap_mm.min(knee_gap(&robot.leg_angles()));
        if frame.ground_truth.fallen {
            return Ok(Motion { forward_mm_s: 0.0, left_mm_s: 0.0, turn_rad_s: 0.0, fell: true, knee_gap_mm });
        }
        let pose = frame.ground_truth.planar;
        if let Some((_, p0)) = previous.filter(|_| i >= run_up) {
            // The displacement in the body frame halfway through the frame's turn.
            let heading = p0.theta_rad + 0.5 * wrap_angle(pose.theta_rad - p0.theta_rad);
            let (s, c) = heading.sin_cos();
            let (dx, dy) = (pose.x_mm - p0.x_mm, pose.y_mm - p0.y_mm);
            forward += c * dx + s * dy;
            left += -s * dx + c * dy;
            turned += wrap_angle(pose.theta_rad - p0.theta_rad);
        }
        if i + 1 == run_up {
            start_s = frame.time_s;
        }
        previous = Some((frame.time_s, pose));
    }
    let seconds = previous.ok_or(MotionError::NoFrame)?.0 - start_s;
    Ok(Motion {
        forward_mm_s: forward / seconds,
        left_mm_s: left / seconds,
        turn_rad_s: turned / seconds,
        fell: false,
        knee_gap_mm,
    })
}

/// The fastest figures of real ERS-7s (shared/reference/ers7.md: rUNSWift 2005's racing walk
/// forward, its planned backward step, its PG22 log sideways and its planned turn): with
/// [`ALLOWANCE`], what no parameter set of the paper's engine may walk at any step period.
pub const REAL_TOPS: RealTops =
    RealTops { forward_mm_s: 410.0, backward_mm_s: 290.0, sideways_mm_s: 246.0, turn_rad_s: 3.86 };
pub const ALLOWANCE: f64 = 1.25;

/// The closest one side's knee axes come in any real walk on this robot (`bench real-walks`:
/// rUNSWift's NormalWalk forward, 26.4 mm; UPenn's 26.9): real robots walked so, their knee
/// housings (13 to 19 mm from the axis fore and aft, touretzkyds/Tekkotsu's
/// `tools/mirage/media/ERS-7/*Knee.mesh`) touching or nearly. This robot's knee housings
/// (`world::leg_bodies`) meet at 26 mm and give a few millimetres when pressed hard: a set whose
/// knees come closer knocks them together harder than any real walk was seen to.
pub const CLOSEST_REAL_KNEE_GAP_MM: f64 = 26.4;

/// The knee gap at which this robot's knee housings meet (`world::leg_bodies`: the lower legs'
/// capsules about the knees' axes).
pub const KNEE_HOUSINGS_MEET_MM: f64 = 2.0 * crate::ers7::SHANK_RADIUS;

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RealTops {
    pub forward_mm_s: f64,
    pub backward_mm_s: f64,
    pub sideways_mm_s: f64,
    pub turn_rad_s: f64,
}

/// A set's top speeds in the four motions real ERS-7s have figures for, from ground truth;
/// `None` where the body fell.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TopSpeeds {
    pub forward_mm_s: Option<f64>,
    pub backward_mm_s: Option<f64>,
    pub left_mm_s: Option<f64>,
    pub turn_rad_s: Option<f64>,
    /// The least knee gap over the four motions ([`Motion::knee_gap_mm`]).
    pub knee_gap_mm: f64,
}

impl TopSpeeds {
    /// Whether its knees come closer than in any real walk ([`CLOSEST_REAL_KNEE_GAP_MM`]).
    pub fn knees_closer_than_real(&self) -> bool {
        self.knee_gap_mm < CLOSEST_REAL_KNEE_GAP_MM
    }

    /// Which of the four beat the real ERS-7s by more than [`ALLOWANCE`].
    pub fn beyond_real(&self) -> Vec<&'static str> {
        let t = REAL_TOPS;
        [
            ("forward", self.forward_mm_s, t.forward_mm_s),
            ("backward", self.backward_mm_s, t.backward_mm_s),
            ("sideways", self.left_mm_s, t.sideways_mm_s),
            ("turning", self.turn_rad_s, t.turn_rad_s),
        ]
        .into_iter()
        .filter(|(_, speed, real)| speed.is_some_and(|s| s > ALLOWANCE * real))
        .map(|(name, _, _)| name)
        .collect()
    }
}

/// The top speeds of the robot `new_robot` builds, each motion on a fresh one: requests no
/// walk reaches (the engine steps what the set can), a run-up, then the timed stretch.
pub fn top_speeds<E: From<MotionError>>(
    mut new_robot: impl FnMut() -> Result<SimRobot, E>,
    run_up_s: f64,
    timed_s: f64,
) -> Result<TopSpeeds, E> {
    let top = MAX_LINEAR_SPEED_MM_S;
    let mut knee_gap_mm = f64::INFINITY;
    let mut speed = |request: WalkRequest, along: fn(&Motion) -> f64| -> Result<Option<f64>, E> {
        let mut robot = new_robot()?;
        let motion = measure(&mut robot, |robot| robot.step(request, HeadRequest::default()), run_up_s, timed_s)?;
        knee_gap_mm = knee_gap_mm.min(motion.knee_gap_mm);
        Ok((!motion.fell).then(|| along(&motion)))
    };
    let straight = |forward_mm_s: f64, left_mm_s: f64| WalkRequest { forward_mm_s, left_mm_s, turn_rad_s: 0.0 };
    let forward_mm_s = speed(straight(top, 0.0), |m| m.forward_mm_s)?;
    let backward_mm_s = speed(straight(-top, 0.0), |m| -m.forward_mm_s)?;
    let left_mm_s = speed(straight(0.0, top), |m| m.left_mm_s)?;
    let turn = WalkRequest { turn_rad_s: MAX_TURN_SPEED_RAD_S, ..WalkRequest::STAND };
    let turn_rad_s = speed(turn, |m| m.turn_rad_s)?;
    Ok(TopSpeeds { forward_mm_s, backward_mm_s, left_mm_s, turn_rad_s, knee_gap_mm })
}

/// [`top_speeds`] of `gait` on the nominal robot under the production settings.
pub fn nominal_top_speeds(gait: GaitParams, run_up_s: f64, timed_s: f64) -> Result<TopSpeeds, MotionError> {
    top_speeds(|| nominal_robot(gait, SolverSettings::PRODUCTION), run_up_s, timed_s)
}
