//! Every message type survives the codec, and no input, however broken, makes decoding panic.

use gaitfarm_protocol::calibration::CalibrationTable;
use gaitfarm_protocol::client_to_robot::{Command, Request, RobotConfig, Step, Surface};
use gaitfarm_protocol::coordinator_to_worker::{LeaseReply, ResultReply};
use gaitfarm_protocol::gait_params::GENE_BOUNDS;
use gaitfarm_protocol::robot_to_client::{Clock, Reply, RobotError, RobotInfo, Stepped};
use gaitfarm_protocol::sensors::{GroundTruth, Image, JointAngles, Pose2, Pose3, SensorFrame};
use gaitfarm_protocol::walk_polar::Normalisation;
use gaitfarm_protocol::worker_to_coordinator::{JobResult, LeaseRequest};
use gaitfarm_protocol::{ClientId, GaitParams, HeadRequest, RobotId, WalkRequest, decode, encode};
use proptest::prelude::*;

fn gait() -> GaitParams {
    GaitParams::from_genes(&GENE_BOUNDS.map(|(lo, hi)| 0.3 * lo + 0.7 * hi)).unwrap()
}

fn config() -> RobotConfig {
    RobotConfig {
        gait: gait(),
        surface: Surface::HardFloor,
        seed: 42,
        start: Pose2 { x_mm: -1000.0, y_mm: 20.0, theta_rad: 0.1 },
        calibration: Some(Box::new(CalibrationTable::uncalibrated(Normalisation::default()))),
    }
}

fn frame() -> SensorFrame {
    let pose = Pose3 { position_mm: [1.0, 2.0, 3.0], rotation_wxyz: [1.0, 0.0, 0.0, 0.0] };
    SensorFrame {
        frame: 7,
        time_s: 0.233,
        image: Image { width: 208, height: 160, pixels: (0..208 * 160).map(|i| (i % 251) as u8).collect() },
        accel: vec![[0.1, -0.2, 9.81]; 4],
        joints: JointAngles { legs: [[0.1, 0.2, 0.3]; 4], head_tilt: -0.2, head_pan: 0.3 },
        paw_contact: [true, false, false, true],
        odometry: Pose2 { x_mm: 1.0, y_mm: 2.0, theta_rad: 0.5 },
        ik_clamps: 3,
        speed_clamps: 5,
        work_us: 1234,
        ground_truth: GroundTruth { body: pose, camera: pose, planar: Pose2::default(), fallen: false },
    }
}

fn requests() -> Vec<Request> {
    let client = ClientId::new("worker-1").unwrap();
    let walk = WalkRequest { forward_mm_s: 120.0, left_mm_s: -30.0, turn_rad_s: 0.4 };
    let head = HeadRequest { tilt_rad: -0.3, pan_rad: 0.2 };
    [
        Command::Describe,
        Command::Claim,
        Command::Renew,
        Command::Release,
        Command::Configure(config()),
        Command::SetGait(gait()),
        Command::Reset,
        Command::Drive { walk, head },
    ]
    .into_iter()
    .map(|command| Request { client: client.clone(), command })
    .collect()
}

fn replies() -> Vec<Reply> {
    let info = RobotInfo {
        robot: RobotId::new("sim0-1").unwrap(),
        clock: Clock::Realtime,
        holder: Some(ClientId::new("w").unwrap()),
        config: config(),
        time_s: 3.5,
    };
    vec![
        Reply::Done,
        Reply::Info(Box::new(info)),
        Reply::Sensors(Box::new(frame())),
        Reply::Error(RobotError::WrongClock { clock: Clock::Lockstep, hint: "x".into() }),
        Reply::Error(RobotError::InvalidParams("gp_f".into())),
    ]
}

#[test]
fn every_message_round_trips() {
    for request in requests() {
        assert_eq!(decode::<Request>(&encode(&request).unwrap()).unwrap(), request);
    }
    for reply in replies() {
        assert_eq!(decode::<Reply>(&encode(&reply).unwrap()).unwrap(), reply);
    }
    let step = Step {
        client: ClientId::new("worker-1").unwrap(),
        stream: 0x5eed,
        number: 41,
        walk: WalkRequest { forward_mm_s: 120.0, left_mm_s: -30.0, turn_rad_s: 0.4 },
        head: HeadRequest { tilt_rad: -0.3, pan_rad: 0.2 },
    };
    assert_eq!(decode::<Step>(&encode(&step).unwrap()).unwrap(), step);
    let stepped = Stepped { stream: 0x5eed, number: 41, reply: Reply::Sensors(Box::new(frame())) };
    assert_eq!(decode::<Stepped>(&encode(&stepped).unwrap()).unwrap(), stepped);
}

#[test]
fn a_sensor_frame_is_compact() {
    let bytes = encode(&Reply::Sensors(Box::new(frame()))).unwrap();
    assert!(bytes.len() < 34_000, "{} bytes", bytes.len());
}

#[test]
fn every_truncation_is_an_error() {
    let mut encoded: Vec<Vec<u8>> = requests().iter().map(|r| encode(r).unwrap()).collect();
    encoded.extend(replies().iter().map(|r| encode(r).unwrap()));
    for bytes in encoded {
        for len in 0..bytes.len() {
            assert!(decode::<Request>(&bytes[..len]).is_err() || decode::<Reply>(&bytes[..len]).is_err());
            assert!(decode::<Reply>(&bytes[..len]).is_err(), "a reply cut to {len} bytes decoded");
        }
    }
}

#[test]
fn oversized_input_is_refused_before_decoding() {
    let mut bytes = encode(&Reply::Done).unwrap();
    bytes.resize(5 * 1024 * 1024, 0);
    assert!(matches!(decode::<Reply>(&bytes), Err(gaitfarm_protocol::CodecError::TooLarge { .. })));
}

#[test]
fn a_hostile_length_prefix_is_refused_without_allocating_it() {
    // A header, then a varint length of 2^62 (0xFD: eight little-endian bytes follow), as the
    // first thing a decoder reads: a vector's or a string's length. Reserving it would abort
    // the process; the decoders reserve only what the input can hold (serde caps a vector's
    // first reservation, bincode checks a string's length against the bytes left) and run out
    // of input.
    let mut hostile = encode(&()).unwrap();
    hostile.push(0xFD);
    hostile.extend((1u64 << 62).to_le_bytes());
    assert!(matches!(decode::<Vec<u8>>(&hostile), Err(gaitfarm_protocol::CodecError::Malformed(_))));
    assert!(matches!(decode::<Vec<f64>>(&hostile), Err(gaitfarm_protocol::CodecError::Malformed(_))));
    assert!(matches!(decode::<String>(&hostile), Err(gaitfarm_protocol::CodecError::Malformed(_))));
    // And every message that starts with an id or a vector.
    assert!(decode::<Request>(&hostile).is_err());
    assert!(decode::<LeaseRequest>(&hostile).is_err());
    assert!(decode::<JobResult>(&hostile).is_err());
}

#[test]
fn an_invalid_id_inside_a_message_is_refused() {
    #[derive(serde::Serialize)]
    struct FakeRequest {
        client: String,
        command: u32,
    }
    let bytes = encode(&FakeRequest { client: "bad/id/*".into(), command: 0 }).unwrap();
    assert!(decode::<Request>(&bytes).is_err());
}

proptest! {
    #[test]
    fn garbage_never_panics(body in proptest::collection::vec(any::<u8>(), 0..512)) {
        let mut bytes = b"GF".to_vec();
        bytes.extend_from_slice(&gaitfarm_protocol::codec::PROTOCOL_VERSION.to_le_bytes());
        bytes.extend_from_slice(&body);
        let _ = decode::<Request>(&bytes);
        let _ = decode::<Reply>(&bytes);
        let _ = decode::<Step>(&bytes);
        let _ = decode::<Stepped>(&bytes);
        let _ = decode::<LeaseRequest>(&bytes);
        let _ = decode::<LeaseReply>(&bytes);
        let _ = decode::<JobResult>(&bytes);
        let _ = decode::<ResultReply>(&bytes);
        let _ = decode::<Request>(&body);
    }

    #[test]
    fn flipped_bytes_never_panic(index in 0usize..2000, value in any::<u8>()) {
        let mut bytes = encode(&Reply::Sensors(Box::new(frame()))).unwrap();
        let i = index % bytes.len();
        bytes[i] = value;
        let _ = decode::<Reply>(&bytes);
    }
}
