//! Steering along the course (the paper's figure 3b): the walk request comes from the
//! difference between where the robot believes it is and where the target will be 0.85 s
//! later, so the robot corrects its own mistakes instead of being reset onto the path. The head
//! looks at the pattern's centre from the believed pose.
//!
//! The target races: its place on the path is ahead of the robot's own progress by what the
//! race pace covers in the lookahead time, a pace no ERS-7 walk reaches, so the request always
//! asks for more than the gait can step and the walking engine's own limit decides the speed
//! (docs/robot-model.md, "The course"). The orientation asked for is the course's where the
//! robot will be after the lookahead time at its own pace, so that a fast target does not make
//! the robot turn early.

use crate::course::Part;
use gaitfarm_protocol::sensors::{Pose2, wrap_angle};
use gaitfarm_protocol::walk::{HEAD_PAN_RANGE, MAX_LINEAR_SPEED_MM_S, MAX_TURN_SPEED_RAD_S};
use gaitfarm_protocol::{HeadRequest, WalkRequest};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Controller {
    /// How far ahead the target is taken (s): the paper's 0.85.
    pub lookahead_s: f64,
    /// How fast the target runs ahead of the robot's progress (mm/s).
    pub race_pace_mm_s: f64,
    /// Limits of the requests. The defaults are the protocol's largest requests, so that the
    /// walking engine, which knows what each parameter set can step, is the only limit.
    pub max_forward_mm_s: f64,
    pub max_sideways_mm_s: f64,
    pub max_turn_rad_s: f64,
}

impl Default for Controller {
    fn default() -> Self {
        Self {
            lookahead_s: 0.85,
            race_pace_mm_s: 600.0,
            max_forward_mm_s: MAX_LINEAR_SPEED_MM_S,
            max_sideways_mm_s: MAX_LINEAR_SPEED_MM_S,
            max_turn_rad_s: MAX_TURN_SPEED_RAD_S,
        }
    }
}

impl Controller {
    /// The target for a robot believed at `believed`, moving at `pace_mm_s` along `part`.
    pub fn target(&self, part: &Part, believed: Pose2, pace_mm_s: f64) -> Pose2 {
        let (along, _) = part.project(believed.x_mm, believed.y_mm);
        let place = part.point_at(along + self.race_pace_mm_s * self.lookahead_s);
        let facing = part.point_at(along + pace_mm_s.max(0.0) * self.lookahead_s);
        Pose2 { theta_rad: facing.theta_rad, ..place }
    }

    /// The request that would bring the robot from `believed` to `target` in the lookahead
    /// time, in the body frame, within the limits.
    pub fn walk(&self, believed: Pose2, target: Pose2) -> WalkRequest {
        let (dx, dy) = (target.x_mm - believed.x_mm, target.y_mm - believed.y_mm);
        let (s, c) = believed.theta_rad.sin_cos();
        let forward = (c * dx + s * dy) / self.lookahead_s;
        let left = (-s * dx + c * dy) / self.lookahead_s;
        let turn = wrap_angle(target.theta_rad - believed.theta_rad) / self.lookahead_s;
        WalkRequest {
            forward_mm_s: forward.clamp(-self.max_forward_mm_s, self.max_forward_mm_s),
            left_mm_s: left.clamp(-self.max_sideways_mm_s, self.max_sideways_mm_s),
            turn_rad_s: turn.clamp(-self.max_turn_rad_s, self.max_turn_rad_s),
        }
    }
}

/// Points the head at the pattern's centre (the world origin) from the believed pose.
pub fn gaze(believed: Pose2) -> HeadRequest {
    let bearing = wrap_angle((-believed.y_mm).atan2(-believed.x_mm) - believed.theta_rad);
    HeadRequest { tilt_rad: 0.0, pan_rad: bearing.clamp(HEAD_PAN_RANGE.0, HEAD_PAN_RANGE.1) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::course::Keyframe;

    #[test]
    fn the_request_closes_the_gap_in_the_lookahead_time() {
        let c = Controller { max_forward_mm_s: 400.0, ..Controller::default() };
        // Facing +y (left of the world's x axis), the target 170 mm ahead and 85 mm to the right.
        let believed = Pose2 { x_mm: 0.0, y_mm: 0.0, theta_rad: std::f64::consts::FRAC_PI_2 };
        let target = Pose2 { x_mm: 85.0, y_mm: 170.0, theta_rad: std::f64::consts::FRAC_PI_2 + 0.17 };
        let walk = c.walk(believed, target);
        assert!((walk.forward_mm_s - 200.0).abs() < 1e-9);
        assert!((walk.left_mm_s + 100.0).abs() < 1e-9);
        assert!((walk.turn_rad_s - 0.2).abs() < 1e-9);
        let far = c.walk(believed, Pose2 { x_mm: 0.0, y_mm: 5000.0, ..target });
        assert_eq!(far.forward_mm_s, 400.0);
    }

    #[test]
    fn the_target_races_ahead_of_the_robot_and_faces_where_the_robot_will_be() {
        let part = Part {
            keyframes: vec![
                Keyframe { x_mm: 0.0, y_mm: 0.0, theta_rad: 0.0 },
                Keyframe { x_mm: 2000.0, y_mm: 0.0, theta_rad: 1.0 },
            ],
            time_limit_s: 10.0,
        };
        let c = Controller::default();
        // 30 mm beside the path at 400 mm along it, walking 200 mm/s.
        let believed = Pose2 { x_mm: 400.0, y_mm: 30.0, theta_rad: 0.0 };
        let target = c.target(&part, believed, 200.0);
        assert!((target.x_mm - (400.0 + 600.0 * 0.85)).abs() < 1e-9 && target.y_mm == 0.0);
        assert!((target.theta_rad - (400.0 + 200.0 * 0.85) / 2000.0).abs() < 1e-12);
        // Whatever the gait, the request asks for the race pace: more than any ERS-7 walks.
        let walk = c.walk(believed, target);
        assert!(walk.forward_mm_s > 590.0, "{walk:?}");
    }

    #[test]
    fn the_head_looks_at_the_pattern() {
        let straight = gaze(Pose2 { x_mm: -1500.0, y_mm: 0.0, theta_rad: 0.0 });
        assert!(straight.pan_rad.abs() < 1e-12);
        let turned = gaze(Pose2 { x_mm: -1000.0, y_mm: 0.0, theta_rad: 0.3 });
        assert!((turned.pan_rad + 0.3).abs() < 1e-12);
        assert!(turned.validate().is_ok());
    }
}
