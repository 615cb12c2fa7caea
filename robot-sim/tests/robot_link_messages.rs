//! Every message of the robot protocol fits one zenoh batch (`connect::ROBOT_MESSAGE_LIMIT`), so
//! that a robot link never fragments, and a worker may even run it over zenoh's low-latency
//! transport, which cannot. The largest are measured at
//! their largest: a configuration whose calibration table gives every boundary and the
//! standing point a parameter set of its own, and a sensor frame of a walking robot.

use gaitfarm_protocol::calibration::CalibrationTable;
use gaitfarm_protocol::client_to_robot::{Command, Request, RobotConfig};
use gaitfarm_protocol::codec::ROBOT_MESSAGE_LIMIT;
use gaitfarm_protocol::known_gait::known_gait;
use gaitfarm_protocol::robot_to_client::{Clock, Reply, RobotInfo, Stepped};
use gaitfarm_protocol::walk_polar::Normalisation;
use gaitfarm_protocol::{ClientId, HeadRequest, RobotId, WalkRequest, codec};
use gaitfarm_robot_sim::pipeline::PipelinedRobot;
use gaitfarm_robot_sim::robot::default_config;
use gaitfarm_robot_sim::world::SolverSettings;

/// The longest names ids may have (64 characters).
fn longest_client() -> ClientId {
    ClientId::new("c".repeat(64)).unwrap()
}

fn largest_config() -> RobotConfig {
    let mut table = CalibrationTable::uncalibrated(Normalisation::default());
    for heading in &mut table.headings {
        for boundary in heading.iter_mut() {
            boundary.gait = Some(known_gait());
        }
    }
    table.stand_gait = Some(known_gait());
    table.validate(&known_gait()).expect("a table of identical parameter sets is valid");
    RobotConfig { calibration: Some(Box::new(table)), ..default_config() }
}

fn assert_fits(what: &str, bytes: Vec<u8>) {
    assert!(
        bytes.len() <= ROBOT_MESSAGE_LIMIT,
        "{what} takes {} bytes, over the robot protocol's limit of {ROBOT_MESSAGE_LIMIT}",
        bytes.len()
    );
}

#[test]
fn the_largest_configuration_and_its_description_fit_one_batch() {
    let config = largest_config();
    let configure = Request { client: longest_client(), command: Command::Configure(config.clone()) };
    assert_fits("Configure", codec::encode(&configure).unwrap());
    let info = RobotInfo {
        robot: RobotId::new("r".repeat(64)).unwrap(),
        clock: Clock::Lockstep,
        holder: Some(longest_client()),
        config,
        time_s: 1e9,
        malformed: u64::MAX,
    };
    assert_fits("Describe's answer", codec::encode(&Reply::Info(Box::new(info))).unwrap());
}

#[test]
fn a_step_answer_of_a_walking_robot_fits_one_batch() {
    let mut robot = PipelinedRobot::new(largest_config(), SolverSettings::PRODUCTION).unwrap();
    let walk = WalkRequest { forward_mm_s: 250.0, turn_rad_s: 0.5, ..WalkRequest::STAND };
    let mut largest = 0;
    for number in 1..=30 {
        let frame = robot.step(walk, HeadRequest::default());
        let answer = Stepped { stream: u64::MAX, number, reply: Reply::Sensors(Box::new(frame)) };
        let bytes = codec::encode(&answer).unwrap();
        largest = largest.max(bytes.len());
        assert_fits("a step's answer", bytes);
    }
    // The image is most of it: a frame is about 34 KB, well inside the batch.
    assert!(largest > 33_000, "a frame of {largest} bytes holds no full image");
}
