//! The robot's pose from one sensor frame: the pattern's landmarks in the image, their
//! bearings, the resection, and the heading from the bearing of the centre landmark. Uses only
//! what a real robot has: the image, the head's joint angles and the accelerometer.

use crate::bearings::bearings;
use crate::pattern_detector::detect;
use crate::resection::resect;
use gaitfarm_protocol::sensors::{Pose2, SensorFrame, wrap_angle};
use gaitfarm_protocol::walk::MOTOR_FRAME_SECONDS;
use gaitfarm_robot_sim::pattern::{A_MM, B_MM};
use nalgebra::Vector3;

/// Time constant of the low-pass filter on the accelerometer that gives "up": a trotting body
/// is shaken by several m/s^2 at each paw impact, while its attitude changes slowly. A tilted
/// "up" would tilt the plane the bearings are measured in and skew the angles between them.
pub const GRAVITY_TIME_CONSTANT_S: f64 = 0.4;

/// Localizes frame after frame, keeping the filtered direction of gravity between frames.
#[derive(Debug, Clone, Default)]
pub struct Localizer {
    gravity: Option<Vector3<f64>>,
}

impl Localizer {
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes the frame's accelerometer samples into the gravity estimate, then localizes.
    pub fn localize(&mut self, frame: &SensorFrame) -> Option<Pose2> {
        let share = MOTOR_FRAME_SECONDS / GRAVITY_TIME_CONSTANT_S;
        for a in &frame.accel {
            let sample = Vector3::new(a[0] as f64, a[1] as f64, a[2] as f64);
            if !sample.iter().all(|v| v.is_finite()) {
                continue;
            }
            self.gravity = Some(match self.gravity {
                Some(g) => g + (sample - g) * share,
                None => sample,
            });
        }
        localize_with_up(frame, self.gravity?)
    }
}

/// The pose (world frame, body centre) seen in this frame with "up" given in the body frame,
/// or `None` if the pattern was not recognised.
pub fn localize_with_up(frame: &SensorFrame, up: Vector3<f64>) -> Option<Pose2> {
    let detection = detect(&frame.image)?;
    let seen = bearings(&detection, frame.joints.head_tilt as f64, frame.joints.head_pan as f64, up)?;
    let [a, m, b] = seen.landmarks;
    let camera = resect(m - a, b - m, A_MM, B_MM).ok()?;
    // The world bearing from the camera to M, less M's bearing relative to the body, is the
    // body's heading.
    let to_m = (-camera.y_mm).atan2(-camera.x_mm);
    let theta = to_m - m;
    let (s, c) = theta.sin_cos();
    let o = seen.camera_offset;
    Some(Pose2 {
        x_mm: camera.x_mm - (c * o.x - s * o.y),
        y_mm: camera.y_mm - (s * o.x + c * o.y),
        theta_rad: wrap_angle(theta),
    })
}
