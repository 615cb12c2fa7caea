//! What a robot reports each camera frame. Everything but [`GroundTruth`] is what a real ERS-7
//! has: the image, the accelerometer, the joint angles and the paw switches.

use serde::{Deserialize, Serialize};

/// Width and height of the ERS-7's usual image layer.
pub const IMAGE_WIDTH: u16 = 208;
pub const IMAGE_HEIGHT: u16 = 160;

/// A planar pose in the world frame: millimetres and radians. The world's origin is the centre
/// landmark of the localization pattern, the pattern's wall runs along y and the robot walks on
/// the side of negative x; theta is measured counter-clockwise from +x.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose2 {
    pub x_mm: f64,
    pub y_mm: f64,
    pub theta_rad: f64,
}

/// An angle brought into [-pi, pi).
pub fn wrap_angle(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

/// A pose in space: position in millimetres, orientation as a unit quaternion (w, x, y, z).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose3 {
    pub position_mm: [f64; 3],
    pub rotation_wxyz: [f64; 4],
}

/// An 8-bit grayscale image, row-major, row 0 at the top.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Image {
    pub width: u16,
    pub height: u16,
    #[serde(with = "serde_bytes")]
    pub pixels: Vec<u8>,
}

impl Image {
    /// Whether the pixel buffer matches the stated size (a decoded image may lie).
    pub fn is_consistent(&self) -> bool {
        self.pixels.len() == self.width as usize * self.height as usize
    }

    pub fn get(&self, column: usize, row: usize) -> Option<u8> {
        if column >= self.width as usize || row >= self.height as usize {
            return None;
        }
        self.pixels.get(row * self.width as usize + column).copied()
    }
}

/// Measured joint angles in radians, in the robot's joint convention (see robot-sim's
/// `kinematics`): per leg (front left, front right, hind left, hind right) J1 rotator, J2
/// abductor, J3 knee; then the head.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct JointAngles {
    pub legs: [[f32; 3]; 4],
    pub head_tilt: f32,
    pub head_pan: f32,
}

/// The true state, for tests and plots only. A worker's fitness never reads it: a real robot
/// has no such thing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    pub body: Pose3,
    pub camera: Pose3,
    pub planar: Pose2,
    /// The body touched the floor or rolled past 60 degrees.
    pub fallen: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorFrame {
    /// Camera frames since the last reset; the first frame after a reset is 1.
    pub frame: u64,
    /// Simulated (or, on a real robot, wall-clock) seconds since the last reset.
    pub time_s: f64,
    pub image: Image,
    /// Body-frame accelerometer samples (m/s^2, x forward, y left, z up; at rest z reads +9.81),
    /// one per 8 ms motor frame since the previous camera frame.
    pub accel: Vec<[f32; 3]>,
    pub joints: JointAngles,
    /// Paw contact switches: front left, front right, hind left, hind right.
    pub paw_contact: [bool; 4],
    /// The motion the walking engine believes it made since the reset (dead reckoning from the
    /// requests it executed), in the world frame.
    pub odometry: Pose2,
    /// Foot targets the inverse kinematics had to clamp since the reset (out of reach or out of
    /// the joint limits).
    pub ik_clamps: u64,
    /// Joint-frames since the reset in which a servo was at full duty: its target was further
    /// than its controller's band, so the joint turned as fast as its motor could and lagged.
    pub speed_clamps: u64,
    /// Wall-clock microseconds the robot spent producing this frame (simulation and rendering).
    pub work_us: u32,
    pub ground_truth: GroundTruth,
}
