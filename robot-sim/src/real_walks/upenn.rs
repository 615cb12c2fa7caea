//! The UPennalizers' 2004 walk, as Tekkotsu's port (`Motion/UPennWalkMC.cc`) describes it,
//! written here from that description and its parameter values ("imitating Paul's walk"):
//!
//! - A trot updated once per camera frame (30 Hz): the phase counts updates from minus to plus
//!   a quarter period and back, and each time it turns the diagonal pairs swap.
//! - A foot on the ground moves back by the update's motion (the body's rotation about its
//!   centre included); a foot in the air moves toward where it will be put down, a quarter
//!   period of motion ahead of its stance centre, at a height between its initial and final
//!   lift. Feet are kept within a workspace box.
//! - Joint angles from UPenn's own leg model, which puts the paw's sole on the ground; the
//!   targets hold for the motor frames until the next update.
//!
//! The update's motion is at most 13 mm: 390 mm/s, the walk's design speed.

use crate::ers7::{Leg, LegPoint};
use crate::kinematics::{self, LegAngles};
use crate::robot::LegMotion;
use gaitfarm_protocol::walk::{CAMERA_FPS, MOTOR_FRAME_SECONDS};
use nalgebra::Vector3;

const BODY_WIDTH: f64 = 134.4;
const BODY_LENGTH: f64 = 130.0;
/// The point of the lower leg UPenn's model puts on the ground: 9 mm behind the lower leg's
/// line, 76.4 mm down it.
const SOLE: LegPoint = LegPoint { bend: -9.0, along: 76.4 };

/// The walk's parameters (mm; the motion per update).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parameters {
    pub body_tilt_rad: f64,
    pub shoulder_height: f64,
    /// Stance centres: outward and forward of the shoulder or hip.
    pub fore_x0: f64,
    pub fore_y0: f64,
    pub hind_x0: f64,
    pub hind_y0: f64,
    pub quarter_period: i32,
    pub max_distance: f64,
    pub fore_lift: (f64, f64),
    pub hind_lift: (f64, f64),
    /// Workspace boxes relative to the shoulder: (x min, x max, y min, y max), x to the right
    /// of a right leg.
    pub fore_workspace: [f64; 4],
    pub hind_workspace: [f64; 4],
}

/// "Imitating Paul's walk", the port's default.
pub const PAULS_WALK: Parameters = Parameters {
    body_tilt_rad: 0.0,
    shoulder_height: 105.0,
    fore_x0: 7.0,
    fore_y0: 60.0,
    hind_x0: 2.0,
    hind_y0: -45.0,
    quarter_period: 3,
    max_distance: 13.0,
    fore_lift: (25.0, 45.0),
    hind_lift: (25.0, 25.0),
    fore_workspace: [-10.0, 30.0, 25.0, 90.0],
    hind_workspace: [-15.0, 35.0, -70.0, -15.0],
};

/// The motion asked for, per update: forward and left (mm) and counter-clockwise (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateMotion {
    pub forward_mm: f64,
    pub left_mm: f64,
    pub turn_rad: f64,
}

pub struct UPennWalk {
    params: Parameters,
    /// The motion per update, x to the right and y forward as UPenn counts.
    x: f64,
    y: f64,
    turn: f64,
    phase: i32,
    direction: i32,
    /// Each foot's position relative to its shoulder or hip (x right, y forward), by `Leg::ALL`.
    current: [(f64, f64); 4],
    motor_frames: u64,
    updates: u64,
    angles: [LegAngles; 4],
}

/// Which diagonal pair a leg is in, as the sign UPenn gives it: a leg is in the air while it
/// equals the phase's direction.
fn pair_sign(leg: Leg) -> i32 {
    match leg {
        Leg::FrontLeft | Leg::HindRight => 1,
        Leg::FrontRight | Leg::HindLeft => -1,
    }
}

impl UPennWalk {
    pub fn new(params: Parameters, motion: UpdateMotion) -> Self {
        let mut walk = Self {
            params,
            x: -motion.left_mm,
            y: motion.forward_mm,
            turn: motion.turn_rad,
            phase: 0,
            direction: 1,
            current: [(0.0, 0.0); 4],
            motor_frames: 0,
            updates: 0,
            angles: [LegAngles { j1: 0.0, j2: 0.0, j3: 0.0 }; 4],
        };
        walk.current = Leg::ALL.map(|leg| walk.centre(leg));
        walk.angles = walk.to_angles(&walk.current.map(|(x, y)| [x, y, 0.0]));
        walk
    }

    /// A leg's stance centre relative to its shoulder or hip (x right, y forward).
    fn centre(&self, leg: Leg) -> (f64, f64) {
        let p = &self.params;
        let (x0, y0) = if leg.is_front() { (p.fore_x0, p.fore_y0) } else { (p.hind_x0, p.hind_y0) };
        // x0 is outward: to the left of a left leg, to the right of a right one.
        (-leg.side() * x0, y0)
    }

    /// One update of the walk: every foot's new position and lift.
    fn update(&mut self) {
        let p = self.params;
        let (mut x, mut y, mut turn) = (self.x, self.y, self.turn);
        let turn_lever = 0.85 * BODY_LENGTH * turn;
        let norm = (turn_lever * turn_lever + x * x + y * y).sqrt();
        if norm > p.max_distance {
            let scale = p.max_distance / norm;
            (x, y, turn) = (x * scale, y * scale, turn * scale);
        }
        let q = p.quarter_period;
        let from_switch = q + self.direction * self.phase;
        let to_switch = q - self.direction * self.phase;
        let half_width = BODY_WIDTH / 2.0;
        let half_length = BODY_LENGTH / 2.0 * p.body_tilt_rad.cos();
        let mut positions = [[0.0; 3]; 4];
        for leg in Leg::ALL {
            let i = leg.index();
            let (cx, cy) = self.centre(leg);
            let offset_x = -leg.side() * half_width + cx;
            let offset_y = if leg.is_front() { half_length } else { -half_length } + cy;
            let (lift_initial, lift_final) = if leg.is_front() { p.fore_lift } else { p.hind_lift };
            let [x_low, x_high, y_low, y_high] = if leg.is_front() { p.fore_workspace } else { p.hind_workspace };
            // The box is given for a right leg: mirrored for a left one.
            let (x_low, x_high) = if leg.side() > 0.0 { (-x_high, -x_low) } else { (x_low, x_high) };
            let (x_low, x_high, y_low, y_high) = (x_low - cx, x_high - cx, y_low - cy, y_high - cy);
            let (mut px, mut py) = (self.current[i].0 - cx, self.current[i].1 - cy);
            let moved = |ox: f64, oy: f64| {
                let (s, c) = turn.sin_cos();
                (x + (c - 1.0) * ox - s * oy, y + s * ox + (c - 1.0) * oy)
            };
            if pair_sign(leg) == self.direction {
                // In the air: toward a quarter period of motion ahead of the stance centre.
                if from_switch > 0 {
                    let (dx, dy) = moved(offset_x, offset_y);
                    let steps = (to_switch + 1) as f64;
                    px += (q as f64 * dx - px) / steps;
                    py += (q as f64 * dy - py) / steps;
                }
                px = px.clamp(x_low, x_high);
                py = py.clamp(y_low, y_high);
                let lift = (from_switch as f64 * lift_final + to_switch as f64 * lift_initial) / (2 * q) as f64;
                positions[i] = [px, py, lift];
            } else {
                // On the ground: back by the motion, then kept inside the box for next time.
                let (dx, dy) = moved(offset_x + px, offset_y + py);
                px -= dx;
                py -= dy;
                positions[i] = [px, py, 0.0];
                px = px.clamp(x_low, x_high);
                py = py.clamp(y_low, y_high);
            }
            self.current[i] = (px + cx, py + cy);
        }
        self.phase += self.direction;
        if self.phase > q || self.phase < -q {
            self.phase = self.direction * q;
            self.direction = -self.direction;
        }
        let centres = Leg::ALL.map(|leg| self.centre(leg));
        let absolute =
            std::array::from_fn(|i| [positions[i][0] + centres[i].0, positions[i][1] + centres[i].1, positions[i][2]]);
        self.angles = self.to_angles(&absolute);
    }

    /// Joint angles for feet at (x right, y forward, lift) relative to their shoulders or hips.
    fn to_angles(&self, feet: &[[f64; 3]; 4]) -> [LegAngles; 4] {
        let p = &self.params;
        let (s, c) = p.body_tilt_rad.sin_cos();
        Leg::ALL.map(|leg| {
            let [x, y, lift] = feet[leg.index()];
            let height = if leg.is_front() { p.shoulder_height } else { p.shoulder_height - BODY_LENGTH * s };
            let (forward, up) = (y, lift - height);
            // Into the body's frame, pitched by the tilt (positive: nose up).
            let target = Vector3::new(c * forward + s * up, -x, -s * forward + c * up);
            kinematics::inverse_point(leg, target, SOLE).0
        })
    }
}

impl LegMotion for UPennWalk {
    fn next_frame(&mut self) -> [LegAngles; 4] {
        // One update per camera frame: at the first motor frame of each.
        let due = (self.motor_frames as f64 * MOTOR_FRAME_SECONDS * CAMERA_FPS + 1e-9).floor() as u64;
        if due >= self.updates {
            self.update();
            self.updates += 1;
        }
        self.motor_frames += 1;
        self.angles
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_design_speed_is_thirteen_millimetres_an_update() {
        let mut walk = UPennWalk::new(PAULS_WALK, UpdateMotion { forward_mm: 40.0, left_mm: 0.0, turn_rad: 0.0 });
        // A foot on the ground moves back by 13 mm per update.
        let mut moved = Vec::new();
        for _ in 0..40 {
            let before = walk.current;
            walk.update();
            for leg in Leg::ALL {
                if pair_sign(leg) != walk.direction {
                    moved.push(before[leg.index()].1 - walk.current[leg.index()].1);
                }
            }
        }
        assert!(moved.iter().any(|&m| (m - 13.0).abs() < 1e-9), "{moved:?}");
        assert!(moved.iter().all(|&m| m <= 13.0 + 1e-9));
    }

    #[test]
    fn it_updates_once_per_camera_frame() {
        let mut walk = UPennWalk::new(PAULS_WALK, UpdateMotion { forward_mm: 13.0, left_mm: 0.0, turn_rad: 0.0 });
        for _ in 0..125 {
            walk.next_frame();
        }
        // 125 motor frames are 1 s: 30 updates.
        assert_eq!(walk.updates, 30);
    }
}
