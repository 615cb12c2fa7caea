//! rUNSWift 2005's "skelliptical" walk (UNSW, RoboCup 2005), as their `SkellipticalWalk.cc`
//! describes it, written here from that description and their parameter sets:
//!
//! - A trot: front left with hind right, half a step apart from the other pair, one step every
//!   `2 * half_step_frames` motor frames.
//! - Each foot's locus in a ground-aligned frame at its shoulder or hip: on the ground it moves
//!   back at a constant speed (twice the commanded step length per step); its recovery is a
//!   half ellipse forward, its height a sine, entered and left over short "lead" stretches
//!   during which the foot already (or still) moves with the ground; a "thrust" presses it down
//!   after touch-down and a "canter" bobs the body twice a step.
//! - Forward, sideways and turning motions add up: turning moves each foot along an arc about
//!   the turn centre.
//! - The body is pitched by the difference between the hind and front heights; each leg's
//!   angles come from rUNSWift's own leg model with the point it puts on the ground (the front
//!   forearm's cowling and the hind toes, not the paws), and J1 is turned by the pitch.
//!
//! The step lengths are their "raw commands": the forward, sideways (cm) and turning (degrees)
//! locus lengths their calibration logs give the real robot's speeds for.

use crate::ers7::{FOREARM_ARC_CENTRE, FOREARM_ARC_RADIUS, HIND_TOES, Leg, LegPoint};
use crate::kinematics::{self, LegAngles};
use crate::robot::LegMotion;
use nalgebra::Vector3;
use std::f64::consts::PI;

/// rUNSWift's distance from shoulder to hip and the body's width (mm).
const BODY_LENGTH: f64 = 130.0;
const BODY_WIDTH: f64 = 134.4;

/// One parameter set of the walk (their `skelWalkParms`; lengths in mm, fractions 0 to 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parameters {
    pub half_step_frames: f64,
    /// Shoulder and hip heights above the ground point (walking forward; `front_height_sideways`
    /// walking sideways).
    pub front_height: f64,
    pub back_height: f64,
    pub front_lift_forward: f64,
    pub back_lift_forward: f64,
    /// The home point: forward of the shoulder or hip, and outward.
    pub front_forward: f64,
    pub front_out: f64,
    pub back_forward: f64,
    pub back_out: f64,
    pub front_lift_sideways: f64,
    pub back_lift_sideways: f64,
    /// Share of a step each foot is on the ground.
    pub front_duty: f64,
    pub back_duty: f64,
    pub front_lead_in: f64,
    pub front_lead_down: f64,
    pub front_lead_out: f64,
    pub front_lead_up: f64,
    pub back_lead_in: f64,
    pub back_lead_down: f64,
    pub back_lead_out: f64,
    pub back_lead_up: f64,
    pub thrust: f64,
    pub canter: f64,
    pub side_offset: f64,
    pub front_height_sideways: f64,
    pub front_back_forward_ratio: f64,
    pub front_back_left_ratio: f64,
    /// Where on the front forearm's cowling the walk stands: degrees along its arc from the
    /// arc's horizontal radius toward the paw.
    pub front_home_angle_deg: f64,
}

/// The walk they raced with, PG 22 (their `wpFastForward`): 41.0 cm/s forward on their robot.
pub const FAST_FORWARD: Parameters = Parameters {
    half_step_frames: 22.0,
    front_height: 74.4,
    back_height: 119.5,
    front_lift_forward: 34.3,
    back_lift_forward: 46.0,
    front_forward: 27.1,
    front_out: 9.6,
    back_forward: -11.2,
    back_out: 6.3,
    front_lift_sideways: 20.0,
    back_lift_sideways: 20.0,
    front_duty: 0.478,
    back_duty: 0.59,
    front_lead_in: 0.057,
    front_lead_down: 0.054,
    front_lead_out: 0.027,
    front_lead_up: 0.041,
    back_lead_in: 0.12,
    back_lead_down: 0.013,
    back_lead_out: 0.041,
    back_lead_up: 0.056,
    thrust: 5.1,
    canter: 3.0,
    side_offset: 0.0,
    front_height_sideways: 74.4,
    front_back_forward_ratio: 1.0,
    front_back_left_ratio: 1.0,
    front_home_angle_deg: 0.0,
};

/// Their all-round PG 22 set (`wpPG22`), calibrated in every direction.
pub const PG22: Parameters = Parameters {
    half_step_frames: 22.0,
    front_height: 95.0,
    back_height: 110.0,
    front_lift_forward: 20.0,
    back_lift_forward: 20.0,
    front_forward: 35.0,
    front_out: 10.0,
    back_forward: -20.0,
    back_out: 5.0,
    front_lift_sideways: 20.0,
    back_lift_sideways: 20.0,
    front_duty: 0.50,
    back_duty: 0.60,
    front_lead_in: 0.05,
    front_lead_down: 0.05,
    front_lead_out: 0.02,
    front_lead_up: 0.02,
    back_lead_in: 0.11,
    back_lead_down: 0.02,
    back_lead_out: 0.02,
    back_lead_up: 0.04,
    thrust: 3.0,
    canter: 1.0,
    side_offset: 0.0,
    front_height_sideways: 105.0,
    front_back_forward_ratio: 1.0,
    front_back_left_ratio: 1.0,
    front_home_angle_deg: 0.0,
};

/// Their grab-dribble set (`wpGrabDribble`), PG 18 (288 ms a step), the quickest step of any
/// real ERS-7 walk found: the racing walk's stance with the front feet further forward and
/// moving half as far as the hind ones, standing further down the cowling, for a ball held
/// under the chin. Its calibrated top forward step is 9.57 cm a step (`Action.py`).
pub const GRAB_DRIBBLE: Parameters = Parameters {
    half_step_frames: 18.0,
    front_forward: 40.0,
    front_lift_sideways: 34.0,
    back_lift_sideways: 30.0,
    front_back_forward_ratio: 0.5,
    front_home_angle_deg: 15.0,
    ..FAST_FORWARD
};

/// A raw command: the locus lengths (their `fwdLen`, `leftLen` in cm, `turnLen` in degrees).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepLengths {
    pub forward_cm: f64,
    pub left_cm: f64,
    pub turn_ccw_deg: f64,
}

/// The point of each leg rUNSWift's walk puts on the ground: on the front forearm's cowling
/// `front_angle` along its arc from where it meets the arc's horizontal radius (toward the
/// paw), and the hind toes.
fn ground_point(leg: Leg, front_angle: f64) -> LegPoint {
    if leg.is_front() {
        let (s, c) = front_angle.sin_cos();
        LegPoint {
            bend: FOREARM_ARC_CENTRE.bend - FOREARM_ARC_RADIUS * c,
            along: FOREARM_ARC_CENTRE.along + FOREARM_ARC_RADIUS * s,
        }
    } else {
        HIND_TOES
    }
}

/// When in a step (motor frames since the foot passed its home point on the ground) one leg
/// kind lifts and lands.
#[derive(Debug, Clone, Copy)]
struct Timing {
    start_lead_out: f64,
    end_lead_out: f64,
    start_lead_in: f64,
    end_lead_in: f64,
    lead_up: f64,
    lead_down: f64,
}

impl Timing {
    fn new(period: f64, duty: f64, lead_in: f64, lead_out: f64, lead_up: f64, lead_down: f64) -> Self {
        let half_ground = period / 2.0 * duty;
        Self {
            start_lead_out: half_ground * (1.0 - lead_out),
            end_lead_out: half_ground,
            start_lead_in: period - half_ground,
            end_lead_in: period - half_ground * (1.0 - lead_in),
            lead_up,
            lead_down,
        }
    }
}

/// The walk, frame by frame, for one raw command.
pub struct Skelliptical {
    params: Parameters,
    period: f64,
    /// Motor frames into the step of the front left and hind right feet.
    step: f64,
    standing: bool,
    forward: f64,
    left: f64,
    turn: f64,
    front_height: f64,
    tilt: f64,
    front_lift: f64,
    back_lift: f64,
    front: Timing,
    back: Timing,
    /// Each foot's home point relative to the turn centre (forward, left), by `Leg::ALL`.
    from_turn_centre: [(f64, f64); 4],
}

impl Skelliptical {
    pub fn new(params: Parameters, command: StepLengths) -> Self {
        let p = params;
        let period = 2.0 * p.half_step_frames;
        let (forward, left, turn) =
            (command.forward_cm * 10.0, command.left_cm * 10.0, command.turn_ccw_deg.to_radians());
        let standing = forward == 0.0 && left == 0.0 && turn == 0.0;
        let forward_share =
            if forward == 0.0 && left == 0.0 { 1.0 } else { forward.abs() / (forward.abs() + left.abs()) };
        let front_height = forward_share * p.front_height + (1.0 - forward_share) * p.front_height_sideways;
        let tilt = ((p.back_height - front_height) / BODY_LENGTH).asin();
        let half_length = BODY_LENGTH * tilt.cos() / 2.0;
        let from_turn_centre = Leg::ALL.map(|leg| {
            let (f, out) = if leg.is_front() {
                (half_length + p.front_forward, p.front_out)
            } else {
                (-half_length + p.back_forward, p.back_out)
            };
            (f, leg.side() * (BODY_WIDTH / 2.0 + out) - p.side_offset)
        });
        // The lifts blend from the forward heights to the sideways and turning ones by how much
        // of the motion is forward (a turn counted by the front left foot's arc).
        let radius = from_turn_centre[0].0.hypot(from_turn_centre[0].1);
        let lift_share =
            if standing { 1.0 } else { forward.abs() / (forward.abs() + left.abs() + turn.abs() * radius) };
        let mix = |forward_lift: f64, other: f64| lift_share * forward_lift + (1.0 - lift_share) * other;
        Self {
            params,
            period,
            step: 0.0,
            standing,
            forward,
            left,
            turn,
            front_height,
            tilt,
            front_lift: mix(p.front_lift_forward, p.front_lift_sideways),
            back_lift: mix(p.back_lift_forward, p.back_lift_sideways),
            front: Timing::new(
                period,
                p.front_duty,
                p.front_lead_in,
                p.front_lead_out,
                p.front_lead_up,
                p.front_lead_down,
            ),
            back: Timing::new(period, p.back_duty, p.back_lead_in, p.back_lead_out, p.back_lead_up, p.back_lead_down),
            from_turn_centre,
        }
    }

    /// `step` counted from the home point either way: negative before it, in the step's second
    /// half.
    fn wrapped(&self, step: f64) -> f64 {
        if step > self.period / 2.0 { step - self.period } else { step }
    }

    /// How far through the recovery `step` is, as an angle from 0 (lift-off) to pi (touch-down).
    fn recovery_angle(&self, step: f64, timing: &Timing) -> f64 {
        let half = self.period / 2.0;
        if step < half {
            (step - timing.end_lead_out) / (half - timing.end_lead_out) * PI / 2.0
        } else {
            PI - (timing.start_lead_in - step) / (timing.start_lead_in - half) * PI / 2.0
        }
    }

    /// The locus's position along its stroke for `length` (per half step of ground travel).
    fn along_stroke(&self, step: f64, timing: &Timing, length: f64) -> f64 {
        let speed = 2.0 * length / self.period;
        if step <= timing.end_lead_out || step >= timing.start_lead_in {
            return -self.wrapped(step) * speed;
        }
        let reach = if step < self.period / 2.0 {
            speed * timing.end_lead_out
        } else {
            speed * (self.period - timing.start_lead_in)
        };
        -reach * self.recovery_angle(step, timing).cos()
    }

    /// The foot's height above the ground.
    fn height(&self, step: f64, timing: &Timing, lift: f64) -> f64 {
        let wrapped = self.wrapped(step);
        let share = if wrapped > 0.0 { timing.lead_up } else { timing.lead_down };
        let mut h = if step <= timing.start_lead_out || step >= timing.end_lead_in {
            0.0
        } else if step < timing.end_lead_out || step > timing.start_lead_in {
            let into = if wrapped > 0.0 {
                (step - timing.start_lead_out) / (timing.end_lead_out - timing.start_lead_out)
            } else {
                (timing.end_lead_in - step) / (timing.end_lead_in - timing.start_lead_in)
            };
            into * lift * share
        } else {
            lift * share + lift * (1.0 - share) * self.recovery_angle(step, timing).sin()
        };
        // The thrust into the ground after touch-down, and the canter twice a step.
        if step < timing.start_lead_out {
            h -= step / timing.start_lead_out * self.params.thrust;
        } else if step < timing.end_lead_out {
            h -= (timing.end_lead_out - step) / (timing.end_lead_out - timing.start_lead_out) * self.params.thrust;
        }
        h - self.params.canter * (step / self.period * 4.0 * PI).cos()
    }

    fn leg_angles(&self, leg: Leg, step: f64) -> LegAngles {
        let point = ground_point(leg, self.params.front_home_angle_deg.to_radians());
        let (mut angles, _) = kinematics::inverse_point(leg, self.foot_target(leg, step), point);
        // The targets were for a level body: turn the legs with its pitch.
        angles.j1 += self.tilt;
        angles
    }

    /// Where the leg's ground point is to be, relative to its J1 pivot, in the level frame.
    fn foot_target(&self, leg: Leg, step: f64) -> Vector3<f64> {
        let p = &self.params;
        let front = leg.is_front();
        let timing = if front { &self.front } else { &self.back };
        let h = self.height(step, timing, if front { self.front_lift } else { self.back_lift });
        // Forward and outward displacements of the foot from its home point.
        let mut f = self.along_stroke(step, timing, self.forward);
        let mut out = leg.side() * self.along_stroke(step, timing, self.left);
        let turned = self.along_stroke(step, timing, self.turn);
        let (home_forward, home_left) = self.from_turn_centre[leg.index()];
        let radius = home_forward.hypot(home_left);
        let start = home_forward.atan2(-home_left);
        f += (turned + start).sin() * radius - home_forward;
        out += leg.side() * ((turned + start).cos() * -radius - home_left);
        if front {
            f *= p.front_back_forward_ratio;
            out *= p.front_back_left_ratio;
        }
        let (home_f, home_out, height) = if front {
            (p.front_forward, p.front_out, self.front_height)
        } else {
            (p.back_forward, p.back_out, p.back_height)
        };
        let out = home_out + out - leg.side() * p.side_offset;
        Vector3::new(home_f + f, leg.side() * out, -(height - h))
    }
}

impl LegMotion for Skelliptical {
    fn next_frame(&mut self) -> [LegAngles; 4] {
        if self.standing {
            self.step = 0.0;
        }
        let other = (self.step + self.period / 2.0).rem_euclid(self.period);
        let angles = Leg::ALL.map(|leg| {
            let step = match leg {
                Leg::FrontLeft | Leg::HindRight => self.step,
                Leg::FrontRight | Leg::HindLeft => other,
            };
            self.leg_angles(leg, step)
        });
        self.step = (self.step + 1.0).rem_euclid(self.period);
        angles
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn locus(walk: &Skelliptical, leg: Leg) -> Vec<Vector3<f64>> {
        (0..walk.period as usize).map(|step| walk.foot_target(leg, step as f64)).collect()
    }

    #[test]
    fn the_ground_stroke_is_twice_the_length_per_step_and_the_recovery_lifts_the_foot() {
        let walk = Skelliptical::new(PG22, StepLengths { forward_cm: 4.0, left_cm: 0.0, turn_ccw_deg: 0.0 });
        let points = locus(&walk, Leg::FrontLeft);
        // From touch-down (x largest on the ground) to lift-off the foot moves back at 2 * 40 mm
        // per 44 frames.
        let ground: Vec<&Vector3<f64>> = points.iter().filter(|p| (p.z + PG22.front_height).abs() < 1.5).collect();
        let speed = (ground[1].x - ground[2].x).abs();
        assert!((speed - 80.0 / 44.0).abs() < 0.05, "{speed} mm per frame");
        // The top of the recovery, less the canter's bob there.
        let top = points.iter().map(|p| p.z).fold(f64::MIN, f64::max);
        assert!((top + PG22.front_height - (PG22.front_lift_forward - PG22.canter)).abs() < 0.5, "top at {top}");
        // The joint angles put the ground point there, the body's pitch undone.
        let mut angles = walk.leg_angles(Leg::FrontLeft, 5.0);
        angles.j1 -= walk.tilt;
        let reached = kinematics::forward_point(Leg::FrontLeft, angles, ground_point(Leg::FrontLeft, 0.0));
        assert!((reached - walk.foot_target(Leg::FrontLeft, 5.0)).norm() < 0.1, "{reached:?}");
    }

    #[test]
    fn the_home_angle_moves_the_ground_point_along_the_cowling_toward_the_paw() {
        let at_zero = ground_point(Leg::FrontLeft, 0.0);
        let grab = ground_point(Leg::FrontLeft, GRAB_DRIBBLE.front_home_angle_deg.to_radians());
        for p in [at_zero, grab] {
            let radius = (p.bend - FOREARM_ARC_CENTRE.bend).hypot(p.along - FOREARM_ARC_CENTRE.along);
            assert!((radius - FOREARM_ARC_RADIUS).abs() < 1e-9, "on the arc");
        }
        assert!(grab.along > at_zero.along, "further down the lower leg, toward the paw");
        assert_eq!(ground_point(Leg::HindLeft, 1.0), HIND_TOES);
    }

    #[test]
    fn a_turn_moves_the_feet_along_arcs_about_the_centre() {
        let walk = Skelliptical::new(PG22, StepLengths { forward_cm: 0.0, left_cm: 0.0, turn_ccw_deg: 20.0 });
        let half_length = BODY_LENGTH * walk.tilt.cos() / 2.0;
        for leg in Leg::ALL {
            let (f, l) = walk.from_turn_centre[leg.index()];
            let radius = f.hypot(l);
            let shoulder_forward = if leg.is_front() { half_length } else { -half_length };
            for p in locus(&walk, leg) {
                // The foot relative to the turn centre, in the level frame rUNSWift plans in.
                let (x, y) = (shoulder_forward + p.x, leg.side() * BODY_WIDTH / 2.0 + p.y);
                assert!((x.hypot(y) - radius).abs() < 0.5, "{leg:?}: {x}, {y} off the circle of {radius}");
            }
        }
    }

    #[test]
    fn the_trot_pairs_diagonal_legs_half_a_step_apart() {
        let mut walk =
            Skelliptical::new(FAST_FORWARD, StepLengths { forward_cm: 8.2, left_cm: 0.0, turn_ccw_deg: 0.0 });
        let frames: Vec<[LegAngles; 4]> = (0..88).map(|_| walk.next_frame()).collect();
        for k in 0..44 {
            let (a, b) = (frames[k], frames[k + 22]);
            assert!((a[0].j1 - b[1].j1).abs() < 1e-9 && (a[3].j3 - b[2].j3).abs() < 1e-9, "frame {k}");
            assert_eq!(frames[k][0], frames[k + 44][0]);
        }
    }
}
