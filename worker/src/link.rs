//! The one interface an evaluation drives a robot through: in this process, a simulated robot
//! over zenoh in lockstep, or a robot that runs in real time (simulated with `--realtime`, or
//! a real ERS-7 behind a bridge that speaks the robot protocol).

use gaitfarm_net::connect::RpcError;
use gaitfarm_protocol::client_to_robot::RobotConfig;
use gaitfarm_protocol::robot_to_client::RobotError;
use gaitfarm_protocol::sensors::SensorFrame;
use gaitfarm_protocol::{GaitParams, HeadRequest, RobotId, WalkRequest, codec, keys};
use gaitfarm_robot::client::{ClientError, RobotClient};
use std::future::Future;
use std::time::Duration;

#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error("invalid gait parameters: {0}")]
    Params(#[from] gaitfarm_protocol::ParamError),
    #[error(transparent)]
    Client(#[from] ClientError),
    #[error("robot {robot} sent no sensor frame for {timeout:?}")]
    Silent { robot: RobotId, timeout: Duration },
    #[error("cannot subscribe to robot {robot}'s sensor frames: {reason}")]
    Subscribe { robot: RobotId, reason: String },
    #[error("the robot has not been configured")]
    NotConfigured,
}

impl LinkError {
    /// Whether the robot went away rather than refused the job: it stopped answering, lost
    /// this worker's claim (a restart, a long freeze) or went silent. Such a job is run again
    /// from its start on a robot claimed anew; a job the robot refuses would only be refused
    /// again.
    pub fn is_robot_lost(&self) -> bool {
        match self {
            LinkError::Silent { .. } | LinkError::Subscribe { .. } => true,
            LinkError::Client(ClientError::Rpc(RpcError::NoReply { .. } | RpcError::Zenoh { .. })) => true,
            LinkError::Client(ClientError::NotFound { .. }) => true,
            LinkError::Client(ClientError::Refused { error, .. }) => matches!(
                error,
                RobotError::NotHolder { .. } | RobotError::HeldByOther { .. } | RobotError::Unavailable(_)
            ),
            _ => false,
        }
    }
}

pub trait RobotLink {
    /// Sets the gait, floor, seed and start pose, and puts the robot at the start.
    fn configure(&mut self, config: RobotConfig) -> impl Future<Output = Result<(), LinkError>> + Send;
    /// Switches the gait without moving the robot.
    fn set_gait(&mut self, gait: GaitParams) -> impl Future<Output = Result<(), LinkError>> + Send;
    /// Sends the targets and returns the next camera frame. That frame was taken while the
    /// targets travelled: they act from the frame after it on.
    fn step(
        &mut self,
        walk: WalkRequest,
        head: HeadRequest,
    ) -> impl Future<Output = Result<SensorFrame, LinkError>> + Send;
    /// Back to the start (a simulated robot is put there; a real one must walk).
    fn reset(&mut self) -> impl Future<Output = Result<(), LinkError>> + Send;
}

/// A robot over zenoh in lockstep: each step is a request and its frame the reply.
pub struct Lockstep {
    pub client: RobotClient,
}

impl RobotLink for Lockstep {
    async fn configure(&mut self, config: RobotConfig) -> Result<(), LinkError> {
        Ok(self.client.configure(config).await?)
    }
    async fn set_gait(&mut self, gait: GaitParams) -> Result<(), LinkError> {
        Ok(self.client.set_gait(gait).await?)
    }
    async fn step(&mut self, walk: WalkRequest, head: HeadRequest) -> Result<SensorFrame, LinkError> {
        Ok(self.client.step(walk, head).await?)
    }
    async fn reset(&mut self) -> Result<(), LinkError> {
        Ok(self.client.reset().await?)
    }
}

/// A robot that runs in real time: targets go out with `Drive`, frames come in at 30 Hz on the
/// robot's sensor key, whether or not the worker keeps up. A step returns the newest frame
/// after the targets were sent.
pub struct Realtime {
    client: RobotClient,
    frames: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    last_frame: u64,
    pub timeout: Duration,
}

impl Realtime {
    pub async fn new(session: &zenoh::Session, client: RobotClient) -> Result<Self, LinkError> {
        let robot = client.robot().clone();
        let frames = session
            .declare_subscriber(keys::robot_sensors(&robot))
            .await
            .map_err(|e| LinkError::Subscribe { robot, reason: e.to_string() })?;
        Ok(Self { client, frames, last_frame: 0, timeout: Duration::from_secs(2) })
    }
}

impl Realtime {
    /// Drops the frames queued so far: after a reset they belong to the robot's past.
    fn forget_queued_frames(&mut self) {
        while let Ok(Some(_)) = self.frames.try_recv() {}
        self.last_frame = 0;
    }
}

impl RobotLink for Realtime {
    async fn configure(&mut self, config: RobotConfig) -> Result<(), LinkError> {
        self.client.configure(config).await?;
        self.forget_queued_frames();
        Ok(())
    }
    async fn set_gait(&mut self, gait: GaitParams) -> Result<(), LinkError> {
        Ok(self.client.set_gait(gait).await?)
    }
    async fn step(&mut self, walk: WalkRequest, head: HeadRequest) -> Result<SensorFrame, LinkError> {
        self.client.drive(walk, head).await?;
        let robot = self.client.robot().clone();
        loop {
            let sample = tokio::time::timeout(self.timeout, self.frames.recv_async())
                .await
                .map_err(|_| LinkError::Silent { robot: robot.clone(), timeout: self.timeout })?
                .map_err(|_| LinkError::Silent { robot: robot.clone(), timeout: self.timeout })?;
            let Ok(frame) = codec::decode::<SensorFrame>(&sample.payload().to_bytes()) else { continue };
            // A frame already used is skipped.
            if frame.frame > self.last_frame {
                // Take the newest queued frame, as a real robot's controller would.
                let mut newest = frame;
                while let Ok(Some(sample)) = self.frames.try_recv() {
                    if let Ok(next) = codec::decode::<SensorFrame>(&sample.payload().to_bytes()) {
                        newest = next;
                    }
                }
                self.last_frame = newest.frame;
                return Ok(newest);
            }
        }
    }
    async fn reset(&mut self) -> Result<(), LinkError> {
        self.client.reset().await?;
        self.forget_queued_frames();
        Ok(())
    }
}
