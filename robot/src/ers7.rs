//! The Sony Aibo ERS-7 as built here, from `shared/reference/ers7.md`. Lengths in millimetres,
//! masses in kilograms, angles in radians.
//!
//! Simplifications, on purpose: J1 and J2 of a leg share one pivot; each lower leg is its
//! straight knee-to-paw length (rUNSWift's figures), leaving out the knee's 9 mm offset; the
//! head has two joints, neck tilt and pan (tilt2, the nod, is held at zero).

use std::f64::consts::PI;

pub const fn deg(d: f64) -> f64 {
    d * PI / 180.0
}

/// J1 pivots relative to the body centre: x = +-65 mm, y = +-62.5 mm.
pub const SHOULDER_X: f64 = 65.0;
pub const SHOULDER_Y: f64 = 62.5;
/// J1 to knee.
pub const UPPER_LEG: f64 = 69.5;
/// Knee to paw centre, front and hind.
pub const LOWER_LEG_FRONT: f64 = 77.36;
pub const LOWER_LEG_HIND: f64 = 83.14;
pub const PAW_RADIUS: f64 = 13.0;

/// Torso box half extents (mm); the outer width is 134.4 mm.
pub const TORSO_HALF: [f64; 3] = [95.0, 55.0, 40.0];
/// Neck base (tilt joint) relative to the body centre.
pub const NECK_BASE: [f64; 3] = [70.0, 0.0, 59.5];
/// Tilt joint to pan joint.
pub const NECK_LENGTH: f64 = 80.0;
/// Camera relative to the pan joint, in the head frame: 81.06 mm forward, 14.6 mm up.
pub const CAMERA_OFFSET: [f64; 3] = [81.06, 0.0, 14.6];

/// Masses; together 1.6 kg, the figure with battery.
pub const TORSO_MASS: f64 = 0.97;
pub const HIP_MASS: f64 = 0.02;
pub const UPPER_LEG_MASS: f64 = 0.06;
pub const LOWER_LEG_MASS: f64 = 0.04;
pub const NECK_MASS: f64 = 0.05;
pub const HEAD_MASS: f64 = 0.10;

/// Joint limits in this crate's convention (see `kinematics`): J1 positive swings the paw
/// forward, J2 positive spreads it outward, J3 positive bends the knee.
pub const J1_LIMITS: (f64, f64) = (deg(-115.0), deg(130.0));
pub const J2_LIMITS: (f64, f64) = (deg(-10.0), deg(88.0));
pub const J3_LIMITS: (f64, f64) = (deg(-25.0), deg(122.0));

/// How fast each joint can turn (rad/s): Sony's figures for the ERS-7, as Tekkotsu's ERS7Info.h
/// gives them (ers7.md). The servos' references never move faster (see `actuators`).
pub const J1_MAX_SPEED: f64 = 4.865;
pub const J2_MAX_SPEED: f64 = 5.280;
pub const J3_MAX_SPEED: f64 = 5.280;
pub const NECK_TILT_MAX_SPEED: f64 = 3.185;
pub const HEAD_PAN_MAX_SPEED: f64 = 10.057;

/// The servo-driven joints in the order every per-joint array uses: J1, J2, J3 of each leg (in
/// [`Leg::ALL`]'s order), then neck tilt and head pan.
pub const JOINTS: usize = 14;
pub const NECK_TILT: usize = 12;
pub const HEAD_PAN: usize = 13;

/// Each joint's speed limit, in the order of [`JOINTS`].
pub const MAX_JOINT_SPEED: [f64; JOINTS] = {
    let mut speeds = [0.0; JOINTS];
    let mut leg = 0;
    while leg < 4 {
        speeds[3 * leg] = J1_MAX_SPEED;
        speeds[3 * leg + 1] = J2_MAX_SPEED;
        speeds[3 * leg + 2] = J3_MAX_SPEED;
        leg += 1;
    }
    speeds[NECK_TILT] = NECK_TILT_MAX_SPEED;
    speeds[HEAD_PAN] = HEAD_PAN_MAX_SPEED;
    speeds
};

/// Position servos: stiffness (N m / rad), damping (N m s / rad) and the torque limit (N m).
/// The stiffness holds the 1.6 kg robot in its crouch within a degree or two without the tiny
/// links ringing. No torque figure for the ERS-7's leg motors is published; the limit is
/// bounded from what the robot does (docs/architecture.md, "The actuators"): standing in the
/// walking crouch takes 0.4 to 0.6 N m at J1 and J3, rising from a deep crouch 0.7 N m, and
/// the battery could not feed twelve servos much stronger than 1.5 N m at their top speed.
pub const LEG_SERVO: Servo = Servo { stiffness: 30.0, damping: 0.3, max_torque: 1.5 };
pub const HEAD_SERVO: Servo = Servo { stiffness: 6.0, damping: 0.08, max_torque: 0.8 };

#[derive(Debug, Clone, Copy)]
pub struct Servo {
    pub stiffness: f64,
    pub damping: f64,
    pub max_torque: f64,
}

/// The four legs, in the order every per-leg array uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Leg {
    FrontLeft,
    FrontRight,
    HindLeft,
    HindRight,
}

impl Leg {
    pub const ALL: [Leg; 4] = [Leg::FrontLeft, Leg::FrontRight, Leg::HindLeft, Leg::HindRight];

    pub fn index(self) -> usize {
        self as usize
    }
    pub fn is_front(self) -> bool {
        matches!(self, Leg::FrontLeft | Leg::FrontRight)
    }
    /// +1 for left legs, -1 for right legs.
    pub fn side(self) -> f64 {
        if matches!(self, Leg::FrontLeft | Leg::HindLeft) { 1.0 } else { -1.0 }
    }
    /// J1 pivot in the body frame.
    pub fn shoulder(self) -> [f64; 3] {
        let x = if self.is_front() { SHOULDER_X } else { -SHOULDER_X };
        [x, self.side() * SHOULDER_Y, 0.0]
    }
    pub fn lower_leg(self) -> f64 {
        if self.is_front() { LOWER_LEG_FRONT } else { LOWER_LEG_HIND }
    }
    /// Which way the knee bends: front knees point backward (a positive bend moves the paw
    /// forward of the knee), hind knees point forward.
    pub fn knee_sign(self) -> f64 {
        if self.is_front() { 1.0 } else { -1.0 }
    }
}
