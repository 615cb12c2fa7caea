//! The simulated ERS-7's joints turn as its servos can: a target far away is approached at
//! about the motor's no-load speed, slower under load, never faster, and every joint-frame the
//! servo spent at full duty is counted.

use gaitfarm_protocol::known_gait::known_gait;
use gaitfarm_protocol::{HeadRequest, WalkRequest};
use gaitfarm_robot_sim::ers7::{self, LEG_NO_LOAD_SPEED, NECK_TILT, NECK_TILT_SERVO};
use gaitfarm_robot_sim::robot::SimRobot;
use gaitfarm_robot_sim::robot::default_config;
use gaitfarm_robot_sim::world::SolverSettings;

/// Records one joint's angle at every camera frame for `frames` frames.
fn angles(robot: &mut SimRobot, head: HeadRequest, joint: usize, frames: usize) -> Vec<(f64, f64, u64)> {
    (0..frames)
        .map(|_| {
            let frame = robot.step(WalkRequest::STAND, head);
            (frame.time_s, robot.joint_positions()[joint], frame.speed_clamps)
        })
        .collect()
}

/// The fastest the angle moved between two camera frames, and its mean speed over the move
/// from 10 % to 90 % of the way.
fn speeds(track: &[(f64, f64, u64)], from: f64, to: f64) -> (f64, f64) {
    let peak = track.windows(2).map(|w| ((w[1].1 - w[0].1) / (w[1].0 - w[0].0)).abs()).fold(0.0, f64::max);
    let at = |share: f64| {
        let level = from + (to - from) * share;
        let i = track.iter().position(|s| (s.1 - level) * (to - from).signum() >= 0.0).expect("the joint gets there");
        track[i].0
    };
    (peak, 0.8 * (to - from).abs() / (at(0.9) - at(0.1)))
}

#[test]
fn the_neck_tilts_at_about_its_motors_speed_and_arrives() {
    let mut robot = SimRobot::new(default_config(), SolverSettings::PRODUCTION).unwrap();
    let start = robot.joint_positions()[NECK_TILT];
    let down = HeadRequest { tilt_rad: -1.2, pan_rad: 0.0 };
    let track = angles(&mut robot, down, NECK_TILT, 30);
    let (peak, mean) = speeds(&track, start, -1.2);
    // 1.2 rad at about 3.2 rad/s: some 0.4 s, where an ideal servo would be there in a frame.
    // The head's weight helps it down a little.
    let top = NECK_TILT_SERVO.no_load_speed;
    assert!(mean > 0.8 * top && mean < 1.25 * top, "mean {mean:.2} rad/s");
    assert!(peak < 1.35 * top, "peak {peak:.2} rad/s");
    assert!((track.last().unwrap().1 + 1.2).abs() < 0.03, "the target is reached in the end");
    // Most motor frames of the move were at full duty.
    let saturated = track.last().unwrap().2;
    assert!(saturated >= 30, "{saturated} saturated joint-frames");
}

#[test]
fn a_leg_asked_to_swing_far_lags_behind_at_its_motors_speed() {
    let mut robot = SimRobot::new(default_config(), SolverSettings::PRODUCTION).unwrap();
    let joint = 3 * ers7::Leg::FrontLeft.index();
    let start = robot.joint_positions()[joint];
    // The front feet 40 mm further forward: J1 of the front legs turns by about 0.4 rad,
    // which the reference asks for at once.
    let reaching = gaitfarm_protocol::GaitParams { x_f: known_gait().x_f + 40.0, ..known_gait() };
    robot.set_gait(reaching).unwrap();
    let track = angles(&mut robot, HeadRequest::default(), joint, 15);
    let end = track.last().unwrap().1;
    assert!(end - start > 0.3, "J1 moved from {start:.2} to {end:.2}");
    let (peak, mean) = speeds(&track, start, end);
    // It takes several frames, at no more than the motor's no-load speed.
    assert!(mean > 0.2 * LEG_NO_LOAD_SPEED && peak < 1.1 * LEG_NO_LOAD_SPEED, "mean {mean:.2}, peak {peak:.2} rad/s");
    assert!(track[0].1 - start < 0.9 * (end - start), "the first frame does not get there");
    assert!(track.last().unwrap().2 > 0, "the wait is counted");
}
