//! The simulated robot walks: the known gait carries it forward for 20 s without a fall, and
//! sideways and turning requests move the body the requested way. The physics here is the real
//! rapier world at the production settings.

use gaitfarm_protocol::client_to_robot::RobotConfig;
use gaitfarm_protocol::sensors::{Pose2, SensorFrame};
use gaitfarm_protocol::{HeadRequest, WalkRequest};
use gaitfarm_robot_sim::ers7::Leg;
use gaitfarm_robot_sim::robot::SimRobot;
use gaitfarm_robot_sim::robot::default_config;
use gaitfarm_robot_sim::world::SolverSettings;

fn walk_for(walk: WalkRequest, seconds: f64) -> Vec<SensorFrame> {
    let mut robot = SimRobot::new(default_config(), SolverSettings::PRODUCTION).unwrap();
    (0..(seconds * 30.0) as usize).map(|_| robot.step(walk, HeadRequest::default())).collect()
}

fn displacement(frames: &[SensorFrame], from_s: f64) -> (Pose2, f64) {
    let start = frames.iter().find(|f| f.time_s >= from_s).unwrap();
    let end = frames.last().unwrap();
    let (a, b) = (start.ground_truth.planar, end.ground_truth.planar);
    let turn =
        (b.theta_rad - a.theta_rad + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    (Pose2 { x_mm: b.x_mm - a.x_mm, y_mm: b.y_mm - a.y_mm, theta_rad: turn }, end.time_s - start.time_s)
}

#[test]
fn the_known_gait_walks_forward_for_20_s_at_over_120_mm_s() {
    let frames = walk_for(WalkRequest { forward_mm_s: 140.0, ..WalkRequest::STAND }, 20.0);
    assert!(frames.iter().all(|f| !f.ground_truth.fallen), "the robot fell");
    let (moved, seconds) = displacement(&frames, 1.0);
    // Forward is +x at the start; the robot drifts a little sideways, so measure the distance.
    let speed = moved.x_mm.hypot(moved.y_mm) / seconds;
    assert!(moved.x_mm > 0.0);
    assert!(speed > 120.0, "walked at {speed:.0} mm/s for 140 requested");
    let last = frames.last().unwrap();
    assert_eq!(last.ik_clamps, 0, "the known gait stays within reach and limits");
    // At a modest pace the servos are at full duty only in the quick parts of the swings.
    let joint_frames = (last.time_s / 0.008) as u64 * 14;
    assert!(last.speed_clamps * 3 < joint_frames, "{} of {joint_frames} joint-frames saturated", last.speed_clamps);
}

#[test]
fn sideways_requests_move_the_body_sideways() {
    for sign in [1.0, -1.0] {
        let frames = walk_for(WalkRequest { left_mm_s: 120.0 * sign, ..WalkRequest::STAND }, 4.0);
        let (moved, seconds) = displacement(&frames, 1.0);
        assert!(moved.y_mm * sign / seconds > 60.0, "sideways {sign}: moved {moved:?}");
        assert!(moved.y_mm.abs() > moved.x_mm.abs(), "sideways {sign}: moved {moved:?}");
    }
}

#[test]
fn turning_requests_turn_the_body_the_requested_way() {
    for sign in [1.0, -1.0] {
        let frames = walk_for(WalkRequest { turn_rad_s: 1.0 * sign, ..WalkRequest::STAND }, 3.0);
        let (moved, seconds) = displacement(&frames, 1.0);
        let rate = moved.theta_rad * sign / seconds;
        assert!(rate > 0.6 && rate < 1.4, "turn {sign}: {rate:.2} rad/s for 1 requested");
    }
}

#[test]
fn the_body_obeys_the_kinematics() {
    // Standing still, each paw is where forward kinematics of the measured angles puts it.
    let mut robot = SimRobot::new(RobotConfig { ..default_config() }, SolverSettings::PRODUCTION).unwrap();
    let frame = robot.step(WalkRequest::STAND, HeadRequest::default());
    let paws = robot.paw_positions_in_body_frame();
    for leg in Leg::ALL {
        let [j1, j2, j3] = frame.joints.legs[leg.index()].map(f64::from);
        let predicted =
            gaitfarm_robot_sim::kinematics::forward(leg, gaitfarm_robot_sim::kinematics::LegAngles { j1, j2, j3 });
        let shoulder = leg.shoulder();
        let measured = paws[leg.index()] - nalgebra::Vector3::new(shoulder[0], shoulder[1], shoulder[2]);
        assert!((measured - predicted).norm() < 1.0, "{leg:?}: measured {measured:?}, kinematics {predicted:?}");
    }
}

#[test]
fn the_same_seed_gives_bit_identical_frames() {
    let walk = WalkRequest { forward_mm_s: 200.0, left_mm_s: 30.0, turn_rad_s: 0.3 };
    let mut a = SimRobot::new(default_config(), SolverSettings::PRODUCTION).unwrap();
    let mut b = SimRobot::new(default_config(), SolverSettings::PRODUCTION).unwrap();
    for _ in 0..60 {
        let (mut fa, mut fb) = (a.step(walk, HeadRequest::default()), b.step(walk, HeadRequest::default()));
        fa.work_us = 0;
        fb.work_us = 0;
        assert_eq!(fa, fb);
    }
    // A reset replays the same frames.
    let first = a.step(walk, HeadRequest::default());
    a.reset();
    b.reset();
    let (mut fa, mut fb) = (a.step(walk, HeadRequest::default()), b.step(walk, HeadRequest::default()));
    fa.work_us = 0;
    fb.work_us = 0;
    assert_eq!(fa, fb);
    assert_eq!(fa.frame, 1);
    assert_ne!(first.frame, fa.frame);
}

#[test]
fn the_camera_pose_follows_from_the_head_joint_angles() {
    use gaitfarm_protocol::body::BodyVariant;
    use gaitfarm_protocol::eye::EyeVariant;
    // Read by sensors without offsets; a robot whose sensors have them reads them on top.
    let standing = |eye: EyeVariant| {
        let body = BodyVariant { eye, ..BodyVariant::NOMINAL };
        let mut robot = SimRobot::new(RobotConfig { body, ..default_config() }, SolverSettings::PRODUCTION).unwrap();
        let head = HeadRequest { tilt_rad: -0.4, pan_rad: 0.5 };
        let mut frame = robot.step(WalkRequest::STAND, head);
        for _ in 0..20 {
            frame = robot.step(WalkRequest::STAND, head);
        }
        frame
    };
    let frame = standing(EyeVariant::CALIBRATED);
    let offset = standing(EyeVariant::TYPICAL);
    let [tilt_offset, pan_offset] = EyeVariant::TYPICAL.reading_offsets_rad;
    assert!((offset.joints.head_tilt - frame.joints.head_tilt - tilt_offset as f32).abs() < 1e-6);
    assert!((offset.joints.head_pan - frame.joints.head_pan - pan_offset as f32).abs() < 1e-6);
    assert_eq!(offset.ground_truth.camera, frame.ground_truth.camera, "the offsets are in the readings only");
    let truth = frame.ground_truth;
    let pose = |p: gaitfarm_protocol::sensors::Pose3| {
        let [w, x, y, z] = p.rotation_wxyz;
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(p.position_mm[0], p.position_mm[1], p.position_mm[2]),
            nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z)),
        )
    };
    let (tilt, pan) = (frame.joints.head_tilt as f64, frame.joints.head_pan as f64);
    assert!((tilt + 0.4).abs() < 0.05 && (pan - 0.5).abs() < 0.05, "head at {tilt}, {pan}");
    let predicted = pose(truth.body) * gaitfarm_robot_sim::kinematics::camera_in_body(tilt, pan);
    let actual = pose(truth.camera);
    assert!((predicted.translation.vector - actual.translation.vector).norm() < 2.0);
    assert!(predicted.rotation.angle_to(&actual.rotation) < 0.01);
}

#[test]
fn any_parameter_set_within_the_bounds_simulates_without_a_panic() {
    use gaitfarm_protocol::GaitParams;
    use gaitfarm_protocol::gait_params::GENE_BOUNDS;
    use rand::{Rng, SeedableRng};
    // The evolution explores the whole box of bounds; the simulator must survive all of it,
    // falling over if it must, never crashing the process that serves other robots.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    for _ in 0..25 {
        let genes: Vec<f64> = GENE_BOUNDS.iter().map(|&(lo, hi)| rng.random_range(lo..=hi)).collect();
        let gait = GaitParams::from_genes(&genes).unwrap();
        let mut robot = SimRobot::new(RobotConfig { gait, ..default_config() }, SolverSettings::PRODUCTION).unwrap();
        let walk = WalkRequest {
            forward_mm_s: rng.random_range(-400.0..400.0),
            left_mm_s: rng.random_range(-200.0..200.0),
            turn_rad_s: rng.random_range(-2.0..2.0),
        };
        for _ in 0..30 {
            let frame = robot.step(walk, HeadRequest::default());
            assert!(frame.image.is_consistent());
            assert!(frame.time_s.is_finite());
        }
    }
}
