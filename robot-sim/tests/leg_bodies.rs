//! The legs have bodies: a front and a hind leg swung toward each other stop where their knees'
//! housings meet, where without them the knees would pass through each other.

use gaitfarm_protocol::HeadRequest;
use gaitfarm_robot_sim::ers7::{self, Leg};
use gaitfarm_robot_sim::kinematics::{LegAngles, knee_gap};
use gaitfarm_robot_sim::robot::{LegMotion, SimRobot, default_config};
use gaitfarm_robot_sim::world::SolverSettings;

/// Every frame the same targets: the left legs swung toward each other, the front back and the
/// hind forward, their knees folded; the right legs standing.
struct KneesTogether([LegAngles; 4]);

impl LegMotion for KneesTogether {
    fn next_frame(&mut self) -> [LegAngles; 4] {
        self.0
    }
}

/// The swung legs' knees, folded so that their paws come off the floor.
const KNEE_FOLDED: f64 = 100.0;

fn knees_together(swing: f64) -> [LegAngles; 4] {
    let stand = LegAngles { j1: 0.0, j2: ers7::deg(5.0), j3: ers7::deg(40.0) };
    let mut legs = [stand; 4];
    for (leg, j1) in [(Leg::FrontLeft, -swing), (Leg::HindLeft, swing)] {
        legs[leg.index()] = LegAngles { j1, j2: ers7::deg(5.0), j3: ers7::deg(KNEE_FOLDED) };
    }
    legs
}

#[test]
fn a_front_and_a_hind_knee_swung_together_stop_where_their_housings_meet() {
    // The swing that would put the left knees' axes closest, had the legs no bodies.
    let swing = (0..=90)
        .map(|degrees| ers7::deg(degrees as f64))
        .min_by(|a, b| knee_gap(&knees_together(*a)).total_cmp(&knee_gap(&knees_together(*b))))
        .unwrap();
    let commanded_gap = knee_gap(&knees_together(swing));
    let housings = 2.0 * ers7::SHANK_RADIUS;
    assert!(commanded_gap < housings / 2.0, "the commanded knees stay {commanded_gap:.1} mm apart: no test");

    let mut robot = SimRobot::new(default_config(), SolverSettings::PRODUCTION).unwrap();
    let mut legs = KneesTogether(knees_together(swing));
    let mut closest = f64::INFINITY;
    for _ in 0..60 {
        robot.step_with(&mut legs, HeadRequest::default());
        closest = closest.min(knee_gap(&robot.leg_angles()));
    }
    // Pressed together at the servos' full torque rapier's soft contacts give 3 to 4 mm; without
    // the legs' bodies these knees come within 6 mm of each other.
    assert!(
        closest > housings - 4.0,
        "the knees came {closest:.1} mm together (asked for {commanded_gap:.1}); their housings are {housings} mm across"
    );
}
