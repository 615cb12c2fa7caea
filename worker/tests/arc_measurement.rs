//! A calibration measurement through the pattern localization agrees with the ground truth.

use gaitfarm_protocol::body::BodyVariant;
use gaitfarm_protocol::client_to_robot::{RobotConfig, Surface};
use gaitfarm_protocol::eye::EyeVariant;
use gaitfarm_protocol::known_gait::known_gait;
use gaitfarm_protocol::sensors::{Pose2, SensorFrame, wrap_angle};
use gaitfarm_protocol::{GaitParams, HeadRequest, WalkRequest};
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::arc_measurement::{ArcJob, MeasureSettings, measure_arc, speeds};
use gaitfarm_worker::in_process::InProcess;
use gaitfarm_worker::link::{LinkError, RobotLink};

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

fn measure(gait: GaitParams, request: WalkRequest, eye: EyeVariant) -> (WalkRequest, WalkRequest) {
    let settings = MeasureSettings::default();
    let mut robot = Recording { inner: InProcess::new(SolverSettings::PRODUCTION), truth: Vec::new() };
    let body = BodyVariant { eye, ..BodyVariant::NOMINAL };
    let job = ArcJob { gait, calibration: None, request, surface: Surface::Carpet, seed: 3, body };
    let runtime = tokio::runtime::Builder::new_current_thread().build().unwrap();
    let measured = runtime.block_on(measure_arc(&mut robot, &job, &settings)).unwrap();
    // The truth at the end of each stand (the robot is still then).
    let stand = (settings.stand_s * 30.0).round() as usize;
    let (start, end) = (robot.truth[stand - 1], *robot.truth.last().unwrap());
    // The true turn: the winding the request implies, corrected by what the robot really turned.
    let requested = request.turn_rad_s * measured.walked_s;
    let turn = requested + wrap_angle(end.theta_rad - start.theta_rad - requested);
    let truth = speeds(start, end, measured.walked_s, turn);
    (measured.measured, truth)
}

#[test]
fn measured_speeds_match_the_truth() {
    // A quick spinner for the whole turn: longer swings and the feet nearer the centre turn
    // the body at about 1.7 rad/s, where the known gait manages 1.1.
    let spinner = GaitParams { gp_f: 0.38, gp_h: 0.38, step_frames: 64.0, x_f: 30.0, x_h: -30.0, ..known_gait() };
    for (gait, request) in [
        (known_gait(), WalkRequest { forward_mm_s: 140.0, left_mm_s: 0.0, turn_rad_s: 0.0 }),
        (known_gait(), WalkRequest { forward_mm_s: 0.0, left_mm_s: 120.0, turn_rad_s: 0.0 }),
        (known_gait(), WalkRequest { forward_mm_s: 0.0, left_mm_s: 0.0, turn_rad_s: 1.0 }),
        (known_gait(), WalkRequest { forward_mm_s: 150.0, left_mm_s: -60.0, turn_rad_s: 0.4 }),
        (known_gait(), WalkRequest { forward_mm_s: -150.0, left_mm_s: 0.0, turn_rad_s: 0.0 }),
        // A fast spin: one whole turn.
        (spinner, WalkRequest { forward_mm_s: 0.0, left_mm_s: 0.0, turn_rad_s: 1.8 }),
    ] {
        // With the eye the localization assumes, the ends of the arc are localized from still
        // frames of the ERS-7's camera a few millimetres off each: over a walk, several mm/s.
        let (measured, truth) = measure(gait, request, EyeVariant::CALIBRATED);
        eprintln!("request {request:?}\n  measured {measured:?}\n  truth    {truth:?}");
        assert!((measured.forward_mm_s - truth.forward_mm_s).abs() < 12.0, "{request:?}");
        assert!((measured.left_mm_s - truth.left_mm_s).abs() < 12.0, "{request:?}");
        assert!((measured.turn_rad_s - truth.turn_rad_s).abs() < 0.02, "{request:?}");
        // The farm's typical eye errs as the paper's robot did (16 and 38 mm from one image;
        // docs/benchmarks.md), more where the head looks aside at the ends of a turn.
        let (measured, truth) = measure(gait, request, EyeVariant::TYPICAL);
        eprintln!("  typical eye {measured:?}");
        assert!((measured.forward_mm_s - truth.forward_mm_s).abs() < 30.0, "{request:?}");
        assert!((measured.left_mm_s - truth.left_mm_s).abs() < 30.0, "{request:?}");
        assert!((measured.turn_rad_s - truth.turn_rad_s).abs() < 0.05, "{request:?}");
    }
}
