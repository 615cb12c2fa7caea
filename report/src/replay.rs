//! An evaluation run again in this process: runs are deterministic, so the same job with the
//! same scoring gives exactly the committed evaluation, and on the way the whole trajectory
//! (target, localized and true pose per frame) and, where asked, the camera's images.

use anyhow::Context;
use gaitfarm_protocol::GaitParams;
use gaitfarm_protocol::client_to_robot::RobotConfig;
use gaitfarm_protocol::evaluation::{Job, Outcome};
use gaitfarm_protocol::sensors::SensorFrame;
use gaitfarm_protocol::walk::{HeadRequest, WalkRequest};
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::evaluation::{Settings, TrajectoryRow, evaluate};
use gaitfarm_worker::in_process::InProcess;
use gaitfarm_worker::link::{LinkError, RobotLink};

pub struct Replay {
    pub outcome: Outcome,
    pub trajectory: Vec<TrajectoryRow>,
    /// (time in s, PNG) of every `camera_every`-th frame.
    pub images: Vec<(f64, Vec<u8>)>,
}

/// A simulated robot that keeps a copy of every n-th camera image.
struct Filming {
    robot: InProcess,
    every: u64,
    images: Vec<(f64, Vec<u8>)>,
    failed: Option<anyhow::Error>,
}

impl Filming {
    fn keep(&mut self, frame: &SensorFrame) {
        if self.every == 0 || frame.frame % self.every != 0 || self.failed.is_some() {
            return;
        }
        let mut png = Vec::new();
        match crate::snapshot::encode_png(&frame.image, &mut png) {
            Ok(()) => self.images.push((frame.time_s, png)),
            Err(error) => self.failed = Some(error),
        }
    }
}

impl RobotLink for Filming {
    async fn configure(&mut self, config: RobotConfig) -> Result<(), LinkError> {
        self.robot.configure(config).await
    }
    async fn set_gait(&mut self, gait: GaitParams) -> Result<(), LinkError> {
        self.robot.set_gait(gait).await
    }
    async fn step(&mut self, walk: WalkRequest, head: HeadRequest) -> Result<SensorFrame, LinkError> {
        let frame = self.robot.step(walk, head).await?;
        self.keep(&frame);
        Ok(frame)
    }
    async fn reset(&mut self) -> Result<(), LinkError> {
        self.robot.reset().await
    }
}

/// Runs `job` again; `camera_every` 0 keeps no images.
pub async fn replay(job: &Job, settings: &Settings, camera_every: u64) -> anyhow::Result<Replay> {
    let mut robot = Filming {
        robot: InProcess::new(SolverSettings::PRODUCTION),
        every: camera_every,
        images: Vec::new(),
        failed: None,
    };
    let mut trajectory = Vec::new();
    let outcome = evaluate(&mut robot, job, settings, Some(&mut trajectory)).await.context("the replay failed")?;
    if let Some(error) = robot.failed {
        return Err(error.context("a camera image could not be kept"));
    }
    Ok(Replay { outcome, trajectory, images: robot.images })
}
