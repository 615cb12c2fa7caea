//! Localization on real simulated frames: standing and walking robots at several distances,
//! against the ground truth the frames carry. The algorithm is checked on a robot whose eye is
//! the calibration the localization assumes; the farm's typical eye errs as the paper's robot
//! did, which `gaitfarm bench localization` measures (docs/benchmarks.md).

use gaitfarm_protocol::body::BodyVariant;
use gaitfarm_protocol::client_to_robot::RobotConfig;
use gaitfarm_protocol::eye::EyeVariant;
use gaitfarm_protocol::sensors::Pose2;
use gaitfarm_protocol::{HeadRequest, WalkRequest};
use gaitfarm_robot_sim::robot::SimRobot;
use gaitfarm_robot_sim::robot::default_config;
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::localizer::Localizer;

/// The head turned toward the pattern's centre from where the robot truly is, as the course's
/// head controller turns it from where the robot believes it is: the robot's walk veers.
fn looking_at_the_pattern(at: Pose2) -> HeadRequest {
    let bearing = (-at.y_mm).atan2(-at.x_mm) - at.theta_rad;
    HeadRequest { tilt_rad: 0.0, pan_rad: gaitfarm_protocol::sensors::wrap_angle(bearing) }
}

fn robot_at(x_mm: f64, y_mm: f64, theta_rad: f64, eye: EyeVariant) -> SimRobot {
    let body = BodyVariant { eye, ..BodyVariant::NOMINAL };
    let config = RobotConfig { start: Pose2 { x_mm, y_mm, theta_rad }, body, ..default_config() };
    SimRobot::new(config, SolverSettings::PRODUCTION).unwrap()
}

#[test]
fn a_standing_robot_is_localized_within_two_percent_of_its_distance() {
    // The camera sits about 170 mm ahead of the body: 0.8 to 2.3 m from the wall. The robot
    // comes to rest a few millimetres off its start and about 0.06 rad askew as it is lowered
    // into its crouch, and then stands still.
    for (x, y, theta) in [(-1000.0, 0.0, 0.0), (-1500.0, 300.0, -0.2), (-2500.0, -500.0, 0.15)] {
        let mut robot = robot_at(x, y, theta, EyeVariant::CALIBRATED);
        let mut localizer = Localizer::new();
        // A second to come to rest and for the accelerometer's filtered "up" to settle.
        for _ in 0..30 {
            localizer.localize(&robot.step(WalkRequest::STAND, HeadRequest::default()));
        }
        // Then half a second of single images, which differ by the sensor's noise alone.
        let (mut errors, mut headings) = (Vec::new(), Vec::new());
        for _ in 0..15 {
            let frame = robot.step(WalkRequest::STAND, HeadRequest::default());
            let truth = frame.ground_truth.planar;
            let seen = localizer.localize(&frame).unwrap_or_else(|| panic!("not localized at ({x}, {y})"));
            errors.push((seen.x_mm - truth.x_mm).hypot(seen.y_mm - truth.y_mm));
            headings.push((seen.theta_rad - truth.theta_rad).abs());
        }
        errors.sort_by(f64::total_cmp);
        headings.sort_by(f64::total_cmp);
        // At 2.5 m, seen obliquely, a thirtieth of a pixel in the angle between two landmarks
        // moves the estimate by about 35 mm along the wall: there the median is 49 mm (the
        // paper's robot: 38 mm mean across the line of sight from 0.6 to 2.6 m).
        let tolerance = 5.0 + 0.02 * (-x);
        assert!(errors[7] < tolerance, "at ({x}, {y}): median error {:.1} mm, all {errors:.1?}", errors[7]);
        assert!(headings[7] < 0.03, "at ({x}, {y}): median heading error {:.3} rad", headings[7]);
    }
}

/// The share of frames the pattern was recognised in, and the median position error (mm), of
/// a robot walking toward the pattern from 2.2 m with its head on the pattern.
fn walking_toward_the_pattern(eye: EyeVariant) -> (f64, f64) {
    let mut robot = robot_at(-2200.0, 100.0, 0.0, eye);
    let walk = WalkRequest { forward_mm_s: 200.0, ..WalkRequest::STAND };
    let (mut seen, mut errors) = (0, Vec::new());
    let mut localizer = Localizer::new();
    let frames = 180;
    let mut head = HeadRequest::default();
    for _ in 0..frames {
        let frame = robot.step(walk, head);
        head = looking_at_the_pattern(frame.ground_truth.planar);
        if let Some(pose) = localizer.localize(&frame) {
            seen += 1;
            let t = frame.ground_truth.planar;
            errors.push((pose.x_mm - t.x_mm).hypot(pose.y_mm - t.y_mm));
        }
    }
    errors.sort_by(f64::total_cmp);
    (seen as f64 / frames as f64, errors.get(errors.len() / 2).copied().unwrap_or(f64::INFINITY))
}

#[test]
fn a_walking_robot_is_localized_in_most_frames() {
    let (seen, median) = walking_toward_the_pattern(EyeVariant::CALIBRATED);
    assert!(seen >= 0.8, "pattern recognised in {:.0} % of the frames", 100.0 * seen);
    assert!(median < 15.0, "median position error {median:.1} mm while walking");
    // The typical eye sees as often and errs more, within 1.5 times the paper's 38 mm.
    let (typical_seen, typical_median) = walking_toward_the_pattern(EyeVariant::TYPICAL);
    assert!(typical_seen >= 0.8, "the typical eye recognised the pattern in {:.0} %", 100.0 * typical_seen);
    assert!(
        typical_median > median && typical_median < 57.0,
        "median error {typical_median:.1} mm with the typical eye, {median:.1} with the calibrated one"
    );
}
