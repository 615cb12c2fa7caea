//! Horizontal directions of the landmarks, relative to the robot's heading, from their image
//! lines, the head's joint angles and the direction of gravity.
//!
//! A landmark is a vertical edge; its image line and the camera centre span a plane that holds
//! the edge. That plane's horizontal direction is the landmark's bearing: the cross product of
//! the plane's normal with "up". "Up" comes from the accelerometer (in the body frame) turned
//! into the camera frame through the head's kinematics, so bearings stay horizontal while the
//! body pitches and rolls.

use crate::pattern_detector::Detection;
use gaitfarm_robot::kinematics::camera_in_body;
use gaitfarm_robot::lens::Lens;
use nalgebra::{Unit, Vector2, Vector3};

/// Bearings of A, M and B (radians, counter-clockwise from the body's level heading), and the
/// camera's horizontal offset from the body centre in the same level frame (mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bearings {
    pub landmarks: [f64; 3],
    pub camera_offset: Vector2<f64>,
}

/// `pinhole`: the distortion-free camera of the image the detection came from. `up_body`: the
/// measured specific force (the accelerometer's mean over the frame), which at rest points up.
/// `tilt`, `pan`: the head's measured joint angles.
pub fn bearings(detection: &Detection, pinhole: &Lens, tilt: f64, pan: f64, up_body: Vector3<f64>) -> Option<Bearings> {
    let up_body = Unit::try_new(up_body, 1e-6)?;
    let camera = camera_in_body(tilt, pan);
    let to_body = camera.rotation;
    let up_camera = to_body.inverse() * up_body.into_inner();
    // The body's heading, levelled.
    let forward = Unit::try_new(Vector3::x() - up_body.into_inner() * up_body.x, 1e-6)?;
    let left = up_body.cross(&forward);
    let (top, bottom) = detection.rows;
    let mut landmarks = [0.0; 3];
    for (bearing, line) in landmarks.iter_mut().zip(&detection.landmarks) {
        let (r0, r1) = if bottom - top > 2.0 { (top, bottom) } else { (top - 5.0, top + 5.0) };
        let d0 = pinhole.ray(line.column_at(r0), r0);
        let d1 = pinhole.ray(line.column_at(r1), r1);
        let normal = d0.cross(&d1);
        let mut horizontal = up_camera.cross(&normal);
        if horizontal.dot(&(d0 + d1)) < 0.0 {
            horizontal = -horizontal;
        }
        let h = to_body * horizontal;
        *bearing = h.dot(&left).atan2(h.dot(&forward));
    }
    let t = camera.translation.vector;
    Some(Bearings { landmarks, camera_offset: Vector2::new(t.dot(&forward), t.dot(&left)) })
}
