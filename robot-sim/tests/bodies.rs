//! A robot's body as its configuration says: the nominal body is the default robot to the last
//! bit, another body walks differently, and a body no robot could have is refused.

use gaitfarm_protocol::body::BodyVariant;
use gaitfarm_protocol::client_to_robot::RobotConfig;
use gaitfarm_protocol::sensors::SensorFrame;
use gaitfarm_protocol::{HeadRequest, WalkRequest};
use gaitfarm_robot_sim::robot::{SimRobot, default_config};
use gaitfarm_robot_sim::world::SolverSettings;

fn walk(body: BodyVariant) -> SensorFrame {
    let mut robot = SimRobot::new(RobotConfig { body, ..default_config() }, SolverSettings::PRODUCTION).unwrap();
    let request = WalkRequest { forward_mm_s: 300.0, ..WalkRequest::STAND };
    let mut last = None;
    for _ in 0..45 {
        last = Some(robot.step(request, HeadRequest::default()));
    }
    let mut frame = last.unwrap();
    frame.work_us = 0;
    frame
}

#[test]
fn the_nominal_body_is_the_default_robot_and_every_factor_changes_the_walk() {
    let nominal = walk(BodyVariant::NOMINAL);
    let mut robot = SimRobot::new(default_config(), SolverSettings::PRODUCTION).unwrap();
    let request = WalkRequest { forward_mm_s: 300.0, ..WalkRequest::STAND };
    let mut default = (0..45).map(|_| robot.step(request, HeadRequest::default())).last().unwrap();
    default.work_us = 0;
    assert_eq!(nominal, default);
    let n = BodyVariant::NOMINAL;
    for body in [
        BodyVariant { no_load_speed: 0.8, ..n },
        BodyVariant { armature: 1.3, ..n },
        BodyVariant { dry_friction: 3.0, ..n },
        BodyVariant { paw_friction: 0.7, ..n },
        BodyVariant { mass: 1.2, ..n },
        BodyVariant { extra_delay_frames: 4, ..n },
    ] {
        let other = walk(body);
        assert_ne!(other.ground_truth.body, nominal.ground_truth.body, "{body} walked as the nominal robot");
    }
}

#[test]
fn a_body_no_robot_could_have_is_refused() {
    let config = RobotConfig { body: BodyVariant { mass: f64::NAN, ..BodyVariant::NOMINAL }, ..default_config() };
    let error = SimRobot::new(config, SolverSettings::PRODUCTION).err().expect("refused");
    assert!(error.to_string().contains("mass"), "{error}");
}
