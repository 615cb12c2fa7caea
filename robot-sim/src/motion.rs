//! How a robot moves, from ground truth: what the top speeds, the real walks' checks and the
//! reevaluation of evolved sets measure.

use crate::ers7::Drive;
use crate::robot::{SimRobot, default_config};
use crate::world::SolverSettings;
use gaitfarm_protocol::client_to_robot::RobotConfig;
use gaitfarm_protocol::sensors::{SensorFrame, wrap_angle};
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
    let config = RobotConfig { gait, ..default_config() };
    let mut robot =
        SimRobot::with_drive(config, settings, Drive::paper()).map_err(|e| MotionError::OutOfBounds(e.to_string()))?;
    measure(&mut robot, |robot| robot.step(request, HeadRequest::default()), run_up_s, timed_s)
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
    for i in 0..run_up + timed {
        let frame = step(robot);
        if frame.ground_truth.fallen {
            return Ok(Motion { forward_mm_s: 0.0, left_mm_s: 0.0, turn_rad_s: 0.0, fell: true });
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
    Ok(Motion { forward_mm_s: forward / seconds, left_mm_s: left / seconds, turn_rad_s: turned / seconds, fell: false })
}
