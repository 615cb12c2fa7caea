//! What a client asks the robot to do each frame: walk, and where to point the head.

use serde::{Deserialize, Serialize};

/// The walking engine's clock: motor targets are computed every 8 ms, the paper's frame.
pub const MOTOR_FRAME_SECONDS: f64 = 0.008;

/// The camera's rate; a lockstep step advances exactly one camera frame.
pub const CAMERA_FPS: f64 = 30.0;

/// The largest speeds a request may name. Beyond these no gait of the ERS-7 can go; the gait
/// engine limits further to what the current parameter set can step.
pub const MAX_LINEAR_SPEED_MM_S: f64 = 800.0;
pub const MAX_TURN_SPEED_RAD_S: f64 = 6.0;

/// A walk request in the body frame: forward speed, sideways (left) speed and turning speed
/// (counter-clockwise seen from above).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct WalkRequest {
    pub forward_mm_s: f64,
    pub left_mm_s: f64,
    pub turn_rad_s: f64,
}

/// Head joint targets (radians): neck tilt (negative looks down) and pan (positive looks left).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct HeadRequest {
    pub tilt_rad: f64,
    pub pan_rad: f64,
}

/// Neck tilt range of the ERS-7 (tilt1), radians.
pub const HEAD_TILT_RANGE: (f64, f64) = (-75.0 * std::f64::consts::PI / 180.0, 0.0);
/// Head pan range of the ERS-7, radians.
pub const HEAD_PAN_RANGE: (f64, f64) = (-88.0 * std::f64::consts::PI / 180.0, 88.0 * std::f64::consts::PI / 180.0);

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RequestError {
    #[error("{name} = {value} is not a finite number")]
    NotFinite { name: &'static str, value: f64 },
    #[error("{name} = {value} is outside [{min}, {max}]")]
    OutOfRange { name: &'static str, value: f64, min: f64, max: f64 },
}

fn check(name: &'static str, value: f64, min: f64, max: f64) -> Result<(), RequestError> {
    if !value.is_finite() {
        Err(RequestError::NotFinite { name, value })
    } else if value < min || value > max {
        Err(RequestError::OutOfRange { name, value, min, max })
    } else {
        Ok(())
    }
}

impl WalkRequest {
    pub const STAND: WalkRequest = WalkRequest { forward_mm_s: 0.0, left_mm_s: 0.0, turn_rad_s: 0.0 };

    pub fn validate(&self) -> Result<(), RequestError> {
        let v = MAX_LINEAR_SPEED_MM_S;
        check("forward_mm_s", self.forward_mm_s, -v, v)?;
        check("left_mm_s", self.left_mm_s, -v, v)?;
        check("turn_rad_s", self.turn_rad_s, -MAX_TURN_SPEED_RAD_S, MAX_TURN_SPEED_RAD_S)
    }
}

impl HeadRequest {
    pub fn validate(&self) -> Result<(), RequestError> {
        check("tilt_rad", self.tilt_rad, HEAD_TILT_RANGE.0, HEAD_TILT_RANGE.1)?;
        check("pan_rad", self.pan_rad, HEAD_PAN_RANGE.0, HEAD_PAN_RANGE.1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_are_checked() {
        assert!(WalkRequest::STAND.validate().is_ok());
        let nan = WalkRequest { turn_rad_s: f64::NAN, ..WalkRequest::STAND };
        assert!(matches!(nan.validate(), Err(RequestError::NotFinite { name: "turn_rad_s", .. })));
        let fast = WalkRequest { forward_mm_s: 5000.0, ..WalkRequest::STAND };
        assert!(matches!(fast.validate(), Err(RequestError::OutOfRange { .. })));
        assert!(HeadRequest { tilt_rad: 0.5, pan_rad: 0.0 }.validate().is_err());
    }
}
