//! The robot's pose from one sensor frame: the image undistorted, the pattern's landmarks in
//! it, their bearings, the resection, and the heading from the bearing of the centre landmark.
//! Uses only what a real robot has: the image, its camera's calibration, the head's joint
//! angles and the accelerometer.

use crate::bearings::bearings;
use crate::pattern_detector::detect;
use crate::resection::resect;
use crate::undistort::Undistorter;
use gaitfarm_protocol::sensors::{Pose2, SensorFrame, wrap_angle};
use gaitfarm_protocol::walk::MOTOR_FRAME_SECONDS;
use gaitfarm_robot::lens::CameraModel;
use gaitfarm_robot::pattern::{A_MM, B_MM};
use nalgebra::Vector3;
use std::sync::{Arc, OnceLock};

/// Time constant of the low-pass filter on the accelerometer that gives "up": a trotting body
/// is shaken by several m/s^2 at each paw impact, while its attitude changes slowly. A tilted
/// "up" would tilt the plane the bearings are measured in and skew the angles between them.
pub const GRAVITY_TIME_CONSTANT_S: f64 = 0.4;

/// Localizes frame after frame, keeping the filtered direction of gravity between frames.
#[derive(Debug, Clone)]
pub struct Localizer {
    gravity: Option<Vector3<f64>>,
    undistorter: Arc<Undistorter>,
}

impl Default for Localizer {
    fn default() -> Self {
        Self::new()
    }
}

impl Localizer {
    /// A localizer for the ERS-7's camera.
    pub fn new() -> Self {
        static ERS7: OnceLock<Arc<Undistorter>> = OnceLock::new();
        let undistorter = ERS7.get_or_init(|| Arc::new(Undistorter::new(&CameraModel::ERS7)));
        Self { gravity: None, undistorter: undistorter.clone() }
    }

    /// A localizer for another camera (for comparing camera models).
    pub fn for_camera(model: &CameraModel) -> Self {
        Self { gravity: None, undistorter: Arc::new(Undistorter::new(model)) }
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
        localize_with_up(frame, &self.undistorter, self.gravity?)
    }
}

/// The pose (world frame, body centre) seen in this frame with "up" given in the body frame,
/// or `None` if the pattern was not recognised.
pub fn localize_with_up(frame: &SensorFrame, undistorter: &Undistorter, up: Vector3<f64>) -> Option<Pose2> {
    let image = undistorter.apply(&frame.image);
    let detection = detect(&image)?;
    let (tilt, pan) = (frame.joints.head_tilt as f64, frame.joints.head_pan as f64);
    let seen = bearings(&detection, undistorter.pinhole(), tilt, pan, up)?;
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
