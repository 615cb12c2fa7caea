//! rUNSWift 2005's "NormalWalk", their slow, sure walk (UNSW, RoboCup 2005), as their
//! `NormalWalk.cc` and `QuadWalk.cc` describe it, written here from that description and its
//! parameter values:
//!
//! - A trot whose half step lasts `pg` motor frames (PG 40: 640 ms a full step): front left
//!   with hind right, the other pair half a step later.
//! - Each foot's locus is a rectangle in the plane of the ground: on the ground for half the
//!   step, moving back by the whole stroke at a constant speed; then lifted straight up, carried
//!   forward at the lift's height and lowered straight down, the carry taking the share of the
//!   other half that its length has of the carry and the two lifts together.
//! - The stroke of each foot adds the forward, sideways and turning commands (`fc`, `sc`, `tc`:
//!   half the stroke, mm); a turn moves each foot along the tangent of the circle about the body's
//!   centre, at the angle of the body's diagonal.
//! - A command whose rectangle's corners are further than the legs reach is shortened until they
//!   are not (their `binSearch`, whose leg model knows no joint limits: a corner too close for
//!   the knee's limit is left to the servos, which stop at it).
//! - The body is pitched by the difference of the shoulder and hip heights; the point each leg
//!   puts on the ground is their leg model's paw, 9 mm behind the lower leg's line.

use crate::ers7::{Leg, LegPoint};
use crate::kinematics::{self, IkOutcome, LegAngles};
use crate::robot::LegMotion;
use nalgebra::Vector3;

/// rUNSWift's distance from shoulder to hip and the body's width (mm).
const BODY_LENGTH: f64 = 130.0;
const BODY_WIDTH: f64 = 134.4;

/// The points of the lower legs their leg model stands on (`RobotDef.h`: knee to paw 77.36 mm at
/// the front, 83.14 at the back, 9 mm off the leg's line).
const FRONT_PAW: LegPoint = LegPoint { bend: -9.0, along: 77.36 };
const HIND_PAW: LegPoint = LegPoint { bend: -9.0, along: 83.14 };

/// The walk's parameters (their `normWalkParms`; mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parameters {
    /// Motor frames of half a step.
    pub pg: u32,
    /// Shoulder and hip heights above the ground.
    pub front_height: f64,
    pub back_height: f64,
    /// How high each foot is lifted.
    pub front_lift: f64,
    pub back_lift: f64,
    /// The home points, forward and outward of the shoulder or hip.
    pub front_forward: f64,
    pub front_out: f64,
    pub back_forward: f64,
    pub back_out: f64,
}

/// Their default set (`normWalkParms::init`, QuadWalk's `DEFAULT` minor walk type).
pub const NORMAL: Parameters = Parameters {
    pg: 40,
    front_height: 90.0,
    back_height: 110.0,
    front_lift: 20.0,
    back_lift: 20.0,
    front_forward: 59.0,
    front_out: 10.0,
    back_forward: -50.0,
    back_out: 5.0,
};

/// A raw command: half of each foot's stroke (mm) forward, leftward and turning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stroke {
    pub forward_mm: f64,
    pub left_mm: f64,
    pub turn_mm: f64,
}

/// One foot's rectangle: where its ground stroke starts and ends (forward, outward) and how
/// many frames its lifts and its carry take.
#[derive(Debug, Clone, Copy)]
struct Rectangle {
    start: (f64, f64),
    end: (f64, f64),
    lift_frames: u32,
    carry_frames: u32,
}

pub struct NormalWalk {
    params: Parameters,
    stroke: Stroke,
    /// Each leg's rectangle for `stroke`, in `Leg::ALL`'s order.
    rectangles: [Rectangle; 4],
    tilt: f64,
    /// Frames into the full step of the front left and hind right feet (0 to 2 PG).
    step: u32,
}

impl NormalWalk {
    /// The walk for one command, shortened as theirs shortens a command its legs cannot reach.
    pub fn new(params: Parameters, command: Stroke) -> Self {
        let tilt = ((params.back_height - params.front_height) / BODY_LENGTH).asin();
        let unset = Rectangle { start: (0.0, 0.0), end: (0.0, 0.0), lift_frames: 0, carry_frames: 0 };
        let mut walk = Self { params, stroke: command, rectangles: [unset; 4], tilt, step: 0 };
        let scaled = |alpha: f64| Stroke {
            forward_mm: command.forward_mm * alpha,
            left_mm: command.left_mm * alpha,
            turn_mm: command.turn_mm * alpha,
        };
        if !walk.reachable(command) {
            let (mut low, mut high) = (0.0, 1.0);
            let size = command.forward_mm.hypot(command.left_mm).hypot(command.turn_mm);
            while (high - low) * size > 0.1 {
                let mid = 0.5 * (low + high);
                if walk.reachable(scaled(mid)) {
                    low = mid;
                } else {
                    high = mid;
                }
            }
            walk.stroke = scaled(low);
        }
        walk.rectangles = Leg::ALL.map(|leg| walk.rectangle(leg, walk.stroke));
        walk
    }

    /// The command walked after shortening.
    pub fn stroke(&self) -> Stroke {
        self.stroke
    }

    /// Whether no corner of any leg's rectangle for `stroke` is further than the leg reaches.
    fn reachable(&self, stroke: Stroke) -> bool {
        Leg::ALL.iter().all(|&leg| {
            let r = self.rectangle(leg, stroke);
            let (height, lift) = self.heights(leg);
            [(r.start, height), (r.start, height - lift), (r.end, height - lift), (r.end, height)].iter().all(
                |&(at, h)| {
                    let (target, point) = (Self::target(leg, at, h), Self::paw(leg));
                    let (angles, outcome) = kinematics::inverse_point(leg, target, point);
                    outcome != IkOutcome::ClampedReach
                        || target.norm() <= kinematics::forward_point(leg, angles, point).norm() + 1e-6
                },
            )
        })
    }

    fn paw(leg: Leg) -> LegPoint {
        if leg.is_front() { FRONT_PAW } else { HIND_PAW }
    }

    /// (forward, outward) of the shoulder or hip and `height` below it, in the ground's frame.
    fn target(leg: Leg, at: (f64, f64), height: f64) -> Vector3<f64> {
        Vector3::new(at.0, leg.side() * at.1, -height)
    }

    fn heights(&self, leg: Leg) -> (f64, f64) {
        let p = &self.params;
        if leg.is_front() { (p.front_height, p.front_lift) } else { (p.back_height, p.back_lift) }
    }

    fn rectangle(&self, leg: Leg, stroke: Stroke) -> Rectangle {
        let p = &self.params;
        let diagonal = (BODY_WIDTH / BODY_LENGTH).atan();
        let (sin5, cos5) = diagonal.sin_cos();
        let (fc, sc, tc) = (stroke.forward_mm, stroke.left_mm, stroke.turn_mm);
        // A turn counter-clockwise moves the left feet forward on the ground and the right ones
        // back, the front left and hind right feet inward and the others outward (their
        // getXXStartEnd): each along the tangent at the body's corner.
        let turn_forward = -leg.side() * tc * sin5;
        let turn_out = leg.side() * if leg.is_front() { tc * cos5 } else { -tc * cos5 };
        let (home_forward, home_out) =
            if leg.is_front() { (p.front_forward, p.front_out) } else { (p.back_forward, p.back_out) };
        let start = (fc + turn_forward + home_forward, leg.side() * sc + turn_out + home_out);
        let end = (-fc - turn_forward + home_forward, -leg.side() * sc - turn_out + home_out);
        let length = (start.0 - end.0).hypot(start.1 - end.1);
        let lift = self.heights(leg).1;
        let carry_frames = if length == 0.0 { p.pg } else { (p.pg as f64 / (1.0 + lift / length)).floor() as u32 };
        Rectangle { start, end, lift_frames: (p.pg - carry_frames) / 2, carry_frames }
    }

    /// Joint angles that put the leg's paw point at (forward, outward) of its shoulder or hip,
    /// `height` below it, in the ground's frame; the legs then turn with the body's pitch.
    fn angles(&self, leg: Leg, at: (f64, f64), height: f64) -> LegAngles {
        let (mut angles, _) = kinematics::inverse_point(leg, Self::target(leg, at, height), Self::paw(leg));
        angles.j1 += self.tilt;
        angles
    }

    /// Where the foot is `step` frames into its full step: (forward, outward) and height below
    /// the shoulder.
    fn foot(&self, leg: Leg, step: u32) -> ((f64, f64), f64) {
        let r = self.rectangles[leg.index()];
        let (height, lift) = self.heights(leg);
        let pg = self.params.pg;
        let half = pg / 2;
        let along = |from: (f64, f64), to: (f64, f64), share: f64| {
            (from.0 + (to.0 - from.0) * share, from.1 + (to.1 - from.1) * share)
        };
        let middle = along(r.start, r.end, 0.5);
        let ground_step = 1.0 / pg as f64;
        let lifted = half + r.lift_frames;
        let carried = lifted + r.carry_frames;
        let lowered = carried + r.lift_frames;
        if step < half {
            (along(middle, r.end, 2.0 * step as f64 * ground_step), height)
        } else if step < lifted {
            (r.end, height - (step - half) as f64 * lift / r.lift_frames as f64)
        } else if step < carried {
            (along(r.end, r.start, (step - lifted) as f64 / r.carry_frames as f64), height - lift)
        } else if step < lowered {
            (r.start, height - lift + (step - carried) as f64 * lift / r.lift_frames as f64)
        } else {
            (along(r.start, r.end, (step - lowered) as f64 * ground_step), height)
        }
    }
}

impl LegMotion for NormalWalk {
    fn next_frame(&mut self) -> [LegAngles; 4] {
        let period = 2 * self.params.pg;
        let other = (self.step + self.params.pg) % period;
        let angles = Leg::ALL.map(|leg| {
            let step = match leg {
                Leg::FrontLeft | Leg::HindRight => self.step,
                Leg::FrontRight | Leg::HindLeft => other,
            };
            let (at, height) = self.foot(leg, step);
            self.angles(leg, at, height)
        });
        self.step = (self.step + 1) % period;
        angles
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn forward(mm: f64) -> Stroke {
        Stroke { forward_mm: mm, left_mm: 0.0, turn_mm: 0.0 }
    }

    #[test]
    fn the_foot_is_on_the_ground_half_the_step_and_moves_back_by_twice_the_command() {
        let walk = NormalWalk::new(NORMAL, forward(30.0));
        let points: Vec<((f64, f64), f64)> = (0..80).map(|s| walk.foot(Leg::FrontLeft, s)).collect();
        let on_ground = points.iter().filter(|(_, h)| (h - NORMAL.front_height).abs() < 1e-9).count();
        assert!((40..=42).contains(&on_ground), "{on_ground} of 80 frames on the ground");
        let xs: Vec<f64> =
            points.iter().filter(|(_, h)| (h - NORMAL.front_height).abs() < 1e-9).map(|p| p.0.0).collect();
        let stroke = xs.iter().cloned().fold(f64::MIN, f64::max) - xs.iter().cloned().fold(f64::MAX, f64::min);
        assert!((stroke - 60.0).abs() < 2.0, "a stroke of {stroke} mm");
        let top = points.iter().map(|p| p.1).fold(f64::MAX, f64::min);
        assert!((top - (NORMAL.front_height - NORMAL.front_lift)).abs() < 1e-9);
    }

    #[test]
    fn a_command_the_legs_cannot_reach_is_shortened_until_they_can() {
        let walk = NormalWalk::new(NORMAL, forward(200.0));
        let walked = walk.stroke().forward_mm;
        assert!(walked > 20.0 && walked < 200.0, "{walked} mm");
        assert!(walk.reachable(walk.stroke()));
        assert_eq!(NormalWalk::new(NORMAL, forward(20.0)).stroke().forward_mm, 20.0);
    }

    #[test]
    fn diagonal_legs_step_together_half_a_step_after_the_others() {
        let mut walk = NormalWalk::new(NORMAL, forward(30.0));
        let frames: Vec<[LegAngles; 4]> = (0..160).map(|_| walk.next_frame()).collect();
        for k in 0..80 {
            assert_eq!(frames[k][0], frames[k + 80][0], "the step repeats");
            let (a, b) = (frames[k], frames[k + 40]);
            assert!((a[0].j1 - b[1].j1).abs() < 1e-9 && (a[3].j3 - b[2].j3).abs() < 1e-9, "frame {k}");
        }
    }
}
