//! A calibration measurement through the pattern localization agrees with the ground truth.

use gaitfarm_protocol::client_to_robot::{RobotConfig, Surface};
use gaitfarm_protocol::sensors::{Pose2, SensorFrame};
use gaitfarm_protocol::{GaitParams, HeadRequest, WalkRequest};
use gaitfarm_robot_sim::known_gait::known_gait;
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::arc_measurement::{ArcJob, MeasureSettings, measure_arc, speeds};
use gaitfarm_worker::link::{InProcess, LinkError, RobotLink};

/// Remembers the true pose of every frame, for the test only.
struct Recording {
    inner: InProcess,
    truth: Vec<Pose2>,
}

impl RobotLink for Recording {
    async fn configure(&mut self, config: RobotConfig) -> Result<(), LinkError> {
        self.truth.clear();
        self.inner.configure(config).await
    }
    async fn set_gait(&mut self, gait: GaitParams) -> Result<(), LinkError> {
        self.inner.set_gait(gait).await
    }
    async fn step(&mut self, walk: WalkRequest, head: HeadRequest) -> Result<SensorFrame, LinkError> {
        let frame = self.inner.step(walk, head).await?;
        self.truth.push(frame.ground_truth.planar);
        Ok(frame)
    }
    async fn reset(&mut self) -> Result<(), LinkError> {
        self.inner.reset().await
    }
}

fn measure(request: WalkRequest) -> (WalkRequest, WalkRequest) {
    let settings = MeasureSettings::default();
    let mut robot = Recording { inner: InProcess::new(SolverSettings::PRODUCTION), truth: Vec::new() };
    let job = ArcJob { gait: known_gait(), calibration: None, request, surface: Surface::Carpet, seed: 3 };
    let runtime = tokio::runtime::Builder::new_current_thread().build().unwrap();
    let measured = runtime.block_on(measure_arc(&mut robot, &job, &settings)).unwrap();
    // The truth at the end of each stand (the robot is still then).
    let stand = (settings.stand_s * 30.0).round() as usize;
    let turn = request.turn_rad_s * measured.walked_s;
    let end = *robot.truth.last().unwrap();
    let truth = speeds(robot.truth[stand - 1], end, measured.walked_s, turn);
    (measured.measured, truth)
}

#[test]
fn measured_speeds_match_the_truth() {
    for request in [
        WalkRequest { forward_mm_s: 220.0, left_mm_s: 0.0, turn_rad_s: 0.0 },
        WalkRequest { forward_mm_s: 0.0, left_mm_s: 120.0, turn_rad_s: 0.0 },
        WalkRequest { forward_mm_s: 0.0, left_mm_s: 0.0, turn_rad_s: 1.0 },
        WalkRequest { forward_mm_s: 150.0, left_mm_s: -60.0, turn_rad_s: 0.4 },
        WalkRequest { forward_mm_s: -150.0, left_mm_s: 0.0, turn_rad_s: 0.0 },
        // A fast spin: one whole turn.
        WalkRequest { forward_mm_s: 0.0, left_mm_s: 0.0, turn_rad_s: 2.5 },
    ] {
        let (measured, truth) = measure(request);
        eprintln!("request {request:?}\n  measured {measured:?}\n  truth    {truth:?}");
        assert!((measured.forward_mm_s - truth.forward_mm_s).abs() < 6.0, "{request:?}");
        assert!((measured.left_mm_s - truth.left_mm_s).abs() < 6.0, "{request:?}");
        assert!((measured.turn_rad_s - truth.turn_rad_s).abs() < 0.02, "{request:?}");
    }
}
