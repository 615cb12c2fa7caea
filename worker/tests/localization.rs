//! Localization on real simulated frames: standing and walking robots at several distances,
//! against the ground truth the frames carry.

use gaitfarm_protocol::client_to_robot::RobotConfig;
use gaitfarm_protocol::sensors::Pose2;
use gaitfarm_protocol::{HeadRequest, WalkRequest};
use gaitfarm_robot_sim::robot::SimRobot;
use gaitfarm_robot_sim::robot::default_config;
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::localizer::Localizer;

fn robot_at(x_mm: f64, y_mm: f64, theta_rad: f64) -> SimRobot {
    let config = RobotConfig { start: Pose2 { x_mm, y_mm, theta_rad }, ..default_config() };
    SimRobot::new(config, SolverSettings::PRODUCTION).unwrap()
}

#[test]
fn a_standing_robot_is_localized_within_two_percent_of_its_distance() {
    // The camera sits about 170 mm ahead of the body: 0.8 to 2.3 m from the wall. (At the
    // production solver settings a standing robot creeps forward by about 31 mm/s, turning by
    // 0.02 rad/s, after settling 30 mm forward and 0.06 rad askew from its drop into the crouch,
    // docs/benchmarks.md: from 0.9 m that takes the pattern's ends out of the image within a
    // second.)
    for (x, y, theta) in [(-1000.0, 0.0, 0.0), (-1500.0, 300.0, -0.2), (-2500.0, -500.0, 0.15)] {
        let mut robot = robot_at(x, y, theta);
        let mut localizer = Localizer::new();
        // A second to come to rest (the servos lower the body into its crouch no faster than
        // the joints turn) and for the accelerometer's filtered "up" to settle.
        let mut frame = robot.step(WalkRequest::STAND, HeadRequest::default());
        for _ in 0..30 {
            localizer.localize(&frame);
            frame = robot.step(WalkRequest::STAND, HeadRequest::default());
        }
        let truth = frame.ground_truth.planar;
        let seen = localizer.localize(&frame).unwrap_or_else(|| panic!("not localized at ({x}, {y})"));
        let error = (seen.x_mm - truth.x_mm).hypot(seen.y_mm - truth.y_mm);
        // A single image: at 2.5 m, seen obliquely, a thirtieth of a pixel in the angle between
        // two landmarks moves the estimate by about 35 mm along the wall.
        let tolerance = 5.0 + 0.015 * (-x);
        assert!(error < tolerance, "at ({x}, {y}): seen {seen:?}, truth {truth:?}");
        assert!((seen.theta_rad - truth.theta_rad).abs() < 0.03, "heading {seen:?} vs {truth:?}");
    }
}

#[test]
fn a_walking_robot_is_localized_in_most_frames() {
    let mut robot = robot_at(-2200.0, 100.0, 0.0);
    let walk = WalkRequest { forward_mm_s: 200.0, ..WalkRequest::STAND };
    let (mut seen, mut errors) = (0, Vec::new());
    let mut localizer = Localizer::new();
    let frames = 180;
    for _ in 0..frames {
        let frame = robot.step(walk, HeadRequest::default());
        if let Some(pose) = localizer.localize(&frame) {
            seen += 1;
            let t = frame.ground_truth.planar;
            errors.push((pose.x_mm - t.x_mm).hypot(pose.y_mm - t.y_mm));
        }
    }
    assert!(seen * 10 >= frames * 8, "pattern recognised in {seen} of {frames} frames");
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    assert!(median < 15.0, "median position error {median:.1} mm while walking");
}
