//! The robot's pose from one sensor frame: the pattern's landmarks in the image, their
//! bearings, the resection, and the heading from the bearing of the centre landmark. Uses only
//! what a real robot has: the image, the head's joint angles and the accelerometer.

use crate::bearings::bearings;
use crate::pattern_detector::detect;
use crate::resection::resect;
use gaitfarm_protocol::sensors::{Pose2, SensorFrame, wrap_angle};
use gaitfarm_robot_sim::pattern::{A_MM, B_MM};
use nalgebra::Vector3;

/// The pose (world frame, body centre) seen in this frame, or `None` if the pattern was not
/// recognised.
pub fn localize(frame: &SensorFrame) -> Option<Pose2> {
    let detection = detect(&frame.image)?;
    let samples = frame.accel.len().max(1) as f64;
    let up =
        frame.accel.iter().fold(Vector3::zeros(), |sum, a| sum + Vector3::new(a[0] as f64, a[1] as f64, a[2] as f64))
            / samples;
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
