//! One value of every message the protocol carries, for the codec's tests.

#![allow(dead_code)]

use gaitfarm_protocol::calibration::CalibrationTable;
use gaitfarm_protocol::client_to_robot::{Command, Request, RobotConfig, Step, Surface};
use gaitfarm_protocol::coordinator_to_worker::{Lease, LeaseReply, ResultReply, Task};
use gaitfarm_protocol::evaluation::{Abort, Job, Outcome, PartName, Terms};
use gaitfarm_protocol::gait_params::GENE_BOUNDS;
use gaitfarm_protocol::measurement::{ArcJob, ArcMeasurement};
use gaitfarm_protocol::robot_to_client::{Clock, Reply, RobotError, RobotInfo, Stepped};
use gaitfarm_protocol::sensors::{GroundTruth, Image, JointAngles, Pose2, Pose3, SensorFrame};
use gaitfarm_protocol::walk_polar::Normalisation;
use gaitfarm_protocol::worker_to_coordinator::{JobResult, LeaseRequest, TaskOutcome};
use gaitfarm_protocol::{ClientId, GaitParams, HeadRequest, RobotId, WalkRequest};

/// Scoring settings as a job carries them: the protocol leaves their type to the scoring crate,
/// so its tests carry one of their own, with a list and a text as the real one has.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Scoring {
    pub weights: Vec<f64>,
    pub course: String,
}

pub type SampleLeaseReply = LeaseReply<Scoring>;

pub const WALK: WalkRequest = WalkRequest { forward_mm_s: 120.0, left_mm_s: -30.0, turn_rad_s: 0.4 };
pub const HEAD: HeadRequest = HeadRequest { tilt_rad: -0.3, pan_rad: 0.2 };

pub fn worker() -> ClientId {
    ClientId::new("worker-1").unwrap()
}

pub fn gait() -> GaitParams {
    GaitParams::from_genes(&GENE_BOUNDS.map(|(lo, hi)| 0.3 * lo + 0.7 * hi)).unwrap()
}

pub fn config() -> RobotConfig {
    RobotConfig {
        gait: gait(),
        surface: Surface::HardFloor,
        seed: 42,
        start: Pose2 { x_mm: -1000.0, y_mm: 20.0, theta_rad: 0.1 },
        calibration: Some(Box::new(CalibrationTable::uncalibrated(Normalisation::default()))),
        body: gaitfarm_protocol::body::BodyVariant {
            paw_friction: 0.9,
            ..gaitfarm_protocol::body::BodyVariant::NOMINAL
        },
    }
}

pub fn frame() -> SensorFrame {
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

pub fn requests() -> Vec<Request> {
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

pub fn replies() -> Vec<Reply> {
    let info = RobotInfo {
        robot: RobotId::new("sim0-1").unwrap(),
        clock: Clock::Realtime,
        holder: Some(ClientId::new("w").unwrap()),
        config: config(),
        time_s: 3.5,
        malformed: 2,
    };
    vec![
        Reply::Done,
        Reply::Info(Box::new(info)),
        Reply::Sensors(Box::new(frame())),
        Reply::Error(RobotError::WrongClock { clock: Clock::Lockstep, hint: "x".into() }),
        Reply::Error(RobotError::InvalidParams("gp_f".into())),
    ]
}

pub fn step() -> Step {
    Step { client: worker(), stream: 0x5eed, number: 41, walk: WALK, head: HEAD }
}

pub fn stepped() -> Stepped {
    Stepped { stream: 0x5eed, number: 41, reply: Reply::Sensors(Box::new(frame())) }
}

fn terms(fitness: f64) -> Terms {
    Terms {
        xdot_mm_s: 140.0,
        dy_mm: 12.5,
        dphi_rad: 0.05,
        zddot: 3.0e6,
        p_blind: 0.01,
        fitness,
        frames: 900,
        seconds: 30.0,
    }
}

pub fn outcome() -> Outcome {
    Outcome {
        forward: terms(95.0),
        backward: Some(terms(70.0)),
        combined: 82.5,
        aborted: Some(Abort { part: PartName::Backward, at_s: 12.0, reason: "fell".into() }),
        frames: 1800,
        simulated_s: 60.0,
        wall_s: 1.3,
    }
}

pub fn arc_job() -> ArcJob {
    ArcJob {
        gait: gait(),
        calibration: Some(Box::new(CalibrationTable::uncalibrated(Normalisation::default()))),
        request: WALK,
        surface: Surface::Carpet,
        seed: 9,
        body: gaitfarm_protocol::body::BodyVariant::NOMINAL,
    }
}

pub fn lease_requests() -> Vec<LeaseRequest> {
    vec![LeaseRequest { worker: worker() }]
}

pub fn lease_replies() -> Vec<SampleLeaseReply> {
    let job = Job {
        forward_gait: gait(),
        backward_gait: gait(),
        seed: 5,
        surface: Surface::HardFloor,
        always_run_backward: true,
        body: gaitfarm_protocol::body::BodyVariant {
            mass: 1.1,
            extra_delay_frames: 2,
            ..gaitfarm_protocol::body::BodyVariant::NOMINAL
        },
    };
    let lease = |task| {
        LeaseReply::Job(Box::new(Lease {
            job_id: "g3-f12-b17".into(),
            lease: 0x1234_5678_9abc_def0,
            deadline_s: 120.0,
            task,
        }))
    };
    vec![
        lease(Task::Evaluate {
            job: Box::new(job),
            scoring: Box::new(Scoring { weights: vec![0.5, 2.0, 1e-5], course: "paper".into() }),
        }),
        lease(Task::MeasureArc(Box::new(arc_job()))),
        LeaseReply::NoJobYet,
        LeaseReply::Finished,
        LeaseReply::Paused { reason: "the run store is full".into() },
        LeaseReply::Refused { reason: "asked on lab4's key as lab3-0".into() },
    ]
}

pub fn job_results() -> Vec<JobResult> {
    let measurement = ArcMeasurement {
        requested: WALK,
        measured: WalkRequest { forward_mm_s: 110.0, ..WALK },
        walked_s: 4.0,
        start: Pose2 { x_mm: -1500.0, y_mm: 0.0, theta_rad: 0.0 },
        end: Pose2 { x_mm: -1000.0, y_mm: 50.0, theta_rad: 0.2 },
    };
    let result = |outcome| JobResult { worker: worker(), job_id: "g3-f12-b17".into(), lease: 77, outcome };
    vec![
        result(TaskOutcome::Evaluated(outcome())),
        result(TaskOutcome::Measured(Some(measurement))),
        result(TaskOutcome::Measured(None)),
    ]
}

pub fn result_replies() -> Vec<ResultReply> {
    vec![
        ResultReply::Committed { seq: 12 },
        ResultReply::AlreadyRecorded,
        ResultReply::Refused { reason: "no".into() },
        ResultReply::NotStored { reason: "the run store is full".into() },
    ]
}
