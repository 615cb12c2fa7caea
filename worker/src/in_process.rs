//! A robot simulated in this process: the physics engine, behind the `in-process` feature, so
//! that a worker that drives robots over zenoh (or a real ERS-7) carries none of it.

use crate::evaluation::{Settings, evaluate};
use crate::link::{LinkError, RobotLink};
use gaitfarm_protocol::client_to_robot::RobotConfig;
use gaitfarm_protocol::evaluation::{Job, Outcome};
use gaitfarm_protocol::sensors::SensorFrame;
use gaitfarm_protocol::{GaitParams, HeadRequest, WalkRequest};
use gaitfarm_robot_sim::lens::CameraModel;
use gaitfarm_robot_sim::pipeline::PipelinedRobot;
use gaitfarm_robot_sim::world::SolverSettings;

/// A simulated robot in this process.
pub struct InProcess {
    settings: SolverSettings,
    camera: CameraModel,
    robot: Option<PipelinedRobot>,
}

impl InProcess {
    pub fn new(settings: SolverSettings) -> Self {
        Self::with_camera(settings, CameraModel::ERS7)
    }

    /// A robot whose camera forms its images as `camera` says (for comparing camera models).
    pub fn with_camera(settings: SolverSettings, camera: CameraModel) -> Self {
        Self { settings, camera, robot: None }
    }
}

/// One evaluation run of `job` on a robot simulated in this thread, blocking it until the run
/// ends: for the benchmarks, which race many at once, one per core. The evaluation is async
/// only to drive a robot over a link; a robot in this process never makes it wait.
pub fn evaluate_here(job: &Job, settings: SolverSettings, scoring: &Settings) -> anyhow::Result<Outcome> {
    let runtime = tokio::runtime::Builder::new_current_thread().build()?;
    let mut robot = InProcess::new(settings);
    Ok(runtime.block_on(evaluate(&mut robot, job, scoring, None))?)
}

impl RobotLink for InProcess {
    async fn configure(&mut self, config: RobotConfig) -> Result<(), LinkError> {
        self.robot = Some(PipelinedRobot::with_camera(config, self.settings, self.camera)?);
        Ok(())
    }
    async fn set_gait(&mut self, gait: GaitParams) -> Result<(), LinkError> {
        Ok(self.robot.as_mut().ok_or(LinkError::NotConfigured)?.set_gait(gait)?)
    }
    async fn step(&mut self, walk: WalkRequest, head: HeadRequest) -> Result<SensorFrame, LinkError> {
        Ok(self.robot.as_mut().ok_or(LinkError::NotConfigured)?.step(walk, head))
    }
    async fn reset(&mut self) -> Result<(), LinkError> {
        self.robot.as_mut().ok_or(LinkError::NotConfigured)?.reset();
        Ok(())
    }
}
