//! A typed client of one robot over zenoh: what a worker uses to claim and drive a robot,
//! simulated or real, through the robot protocol.

use gaitfarm_protocol::client_to_robot::{Command, Request, RobotConfig, Step};
use gaitfarm_protocol::connect::{LOW_LATENCY_MESSAGE_LIMIT, RpcError, call_within, express_publisher};
use gaitfarm_protocol::robot_to_client::{Reply, RobotError, RobotInfo, Stepped};
use gaitfarm_protocol::sensors::SensorFrame;
use gaitfarm_protocol::{ClientId, HeadRequest, RobotId, WalkRequest, codec, keys};
use std::time::Duration;
use tokio::time::Instant;
use zenoh::Session;
use zenoh::handlers::FifoChannelHandler;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::sample::Sample;

/// How long a request may take; a step of a simulated robot takes about a millisecond.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(10);
/// A step unanswered for this long is put again (the robot answers a repeat from memory).
const STEP_RESEND_AFTER: Duration = Duration::from_millis(250);

#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    #[error(transparent)]
    Rpc(#[from] RpcError),
    #[error("robot {robot} refused: {error}")]
    Refused { robot: RobotId, error: RobotError },
    #[error("robot {robot} gave an unexpected answer to {command}")]
    Unexpected { robot: RobotId, command: &'static str },
    #[error("robot {robot} did not appear within {timeout:?}: is its robot-sim running and connected?")]
    NotFound { robot: RobotId, timeout: Duration },
    #[error("cannot declare the liveliness token of client {client}: {reason}")]
    Token { client: ClientId, reason: String },
}

/// A client's presence on the network. Claims made under this id last as long as it does.
pub struct Presence {
    pub client: ClientId,
    _token: LivelinessToken,
}

impl Presence {
    pub async fn declare(session: &Session, client: ClientId) -> Result<Self, ClientError> {
        let token = session
            .liveliness()
            .declare_token(keys::client_alive(&client))
            .await
            .map_err(|e| ClientError::Token { client: client.clone(), reason: e.to_string() })?;
        Ok(Self { client, _token: token })
    }
}

pub struct RobotClient {
    session: Session,
    client: ClientId,
    robot: RobotId,
    key: String,
    pub timeout: Duration,
    /// The lockstep stream, opened by the first step.
    steps: Option<StepStream>,
}

/// One client's lockstep steps to one robot and the robot's answers.
struct StepStream {
    key: String,
    steps: Publisher<'static>,
    answers: Subscriber<FifoChannelHandler<Sample>>,
    stream: u64,
    last_number: u64,
}

impl RobotClient {
    /// A client of `robot`, once this session sees the robot's liveliness token: a session that
    /// sends before it has learned of the robot's queryable gets no reply.
    pub async fn connect(
        session: &Session,
        presence: &Presence,
        robot: RobotId,
        timeout: Duration,
    ) -> Result<Self, ClientError> {
        if !wait_for_robot(session, &robot, timeout).await {
            return Err(ClientError::NotFound { robot, timeout });
        }
        Ok(Self::new(session, presence, robot))
    }

    /// A client of `robot` without waiting for it; see [`RobotClient::connect`].
    pub fn new(session: &Session, presence: &Presence, robot: RobotId) -> Self {
        Self {
            session: session.clone(),
            client: presence.client.clone(),
            key: keys::robot_rpc(&robot),
            robot,
            timeout: DEFAULT_TIMEOUT,
            steps: None,
        }
    }

    pub fn robot(&self) -> &RobotId {
        &self.robot
    }

    /// Sends one command and returns the raw reply, errors included. A command too large for
    /// the robot link (a configuration no robot would take) is refused before it is sent.
    pub async fn send(&self, command: Command) -> Result<Reply, RpcError> {
        let request = Request { client: self.client.clone(), command };
        call_within(&self.session, &self.key, &request, self.timeout, LOW_LATENCY_MESSAGE_LIMIT).await
    }

    async fn expect_done(&self, command: Command, name: &'static str) -> Result<(), ClientError> {
        match self.send(command).await? {
            Reply::Done => Ok(()),
            Reply::Error(error) => Err(ClientError::Refused { robot: self.robot.clone(), error }),
            _ => Err(ClientError::Unexpected { robot: self.robot.clone(), command: name }),
        }
    }

    /// Takes the robot. A token declared moments ago may not have reached the robot yet, so
    /// a refusal for a missing token is retried for a few seconds.
    pub async fn claim(&self) -> Result<(), ClientError> {
        let deadline = tokio::time::Instant::now() + Duration::from_secs(3);
        loop {
            match self.expect_done(Command::Claim, "Claim").await {
                Err(ClientError::Refused { error: RobotError::ClientNotAlive { .. }, .. })
                    if tokio::time::Instant::now() < deadline =>
                {
                    tokio::time::sleep(Duration::from_millis(20)).await;
                }
                result => return result,
            }
        }
    }
    pub async fn release(&self) -> Result<(), ClientError> {
        self.expect_done(Command::Release, "Release").await
    }
    pub async fn configure(&self, config: RobotConfig) -> Result<(), ClientError> {
        self.expect_done(Command::Configure(config), "Configure").await
    }
    pub async fn set_gait(&self, gait: gaitfarm_protocol::GaitParams) -> Result<(), ClientError> {
        self.expect_done(Command::SetGait(gait), "SetGait").await
    }
    pub async fn reset(&self) -> Result<(), ClientError> {
        self.expect_done(Command::Reset, "Reset").await
    }
    pub async fn drive(&self, walk: WalkRequest, head: HeadRequest) -> Result<(), ClientError> {
        self.expect_done(Command::Drive { walk, head }, "Drive").await
    }

    /// One lockstep step: the sensor data of the frame in progress, taken with the previous
    /// step's targets; these act from the next frame on.
    pub async fn step(&mut self, walk: WalkRequest, head: HeadRequest) -> Result<SensorFrame, ClientError> {
        let stream = match &mut self.steps {
            Some(stream) => stream,
            None => self.steps.insert(StepStream::open(&self.session, &self.robot, &self.client, self.timeout).await?),
        };
        stream.last_number += 1;
        let step = Step { client: self.client.clone(), stream: stream.stream, number: stream.last_number, walk, head };
        match stream.exchange(&step, self.timeout).await? {
            Reply::Sensors(frame) => Ok(*frame),
            Reply::Error(error) => Err(ClientError::Refused { robot: self.robot.clone(), error }),
            _ => Err(ClientError::Unexpected { robot: self.robot.clone(), command: "Step" }),
        }
    }

    pub async fn describe(&self) -> Result<RobotInfo, ClientError> {
        match self.send(Command::Describe).await? {
            Reply::Info(info) => Ok(*info),
            Reply::Error(error) => Err(ClientError::Refused { robot: self.robot.clone(), error }),
            _ => Err(ClientError::Unexpected { robot: self.robot.clone(), command: "Describe" }),
        }
    }
}

impl StepStream {
    /// Subscribes to this client's answers and waits until the robot's step subscriber is
    /// known here, so that the first step is not put into the void.
    async fn open(session: &Session, robot: &RobotId, client: &ClientId, timeout: Duration) -> Result<Self, RpcError> {
        let key = keys::robot_steps(robot);
        let zenoh_error = |e: zenoh::Error| RpcError::Zenoh { key: key.clone(), reason: e.to_string() };
        let answers = session.declare_subscriber(keys::robot_stepped(robot, client)).await.map_err(zenoh_error)?;
        let steps = express_publisher(session, key.clone())?;
        let deadline = Instant::now() + timeout;
        while !steps.matching_status().await.map_err(zenoh_error)?.matching() {
            if Instant::now() >= deadline {
                return Err(RpcError::NoReply { key, timeout });
            }
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        // A fresh random number from the standard library's per-process random keys.
        let stream = std::hash::BuildHasher::hash_one(&std::hash::RandomState::new(), Instant::now());
        Ok(Self { key, steps, answers, stream, last_number: 0 })
    }

    /// Puts the step (again, while unanswered) and returns the robot's answer to it; answers
    /// to earlier steps (repeats) and to other streams of this client are skipped.
    async fn exchange(&mut self, step: &Step, timeout: Duration) -> Result<Reply, RpcError> {
        let key = &self.key;
        let codec_error = |source| RpcError::Codec { key: key.clone(), source };
        let zenoh_error = |e: zenoh::Error| RpcError::Zenoh { key: key.clone(), reason: e.to_string() };
        let bytes = codec::encode(step).map_err(codec_error)?;
        let deadline = Instant::now() + timeout;
        loop {
            self.steps.put(bytes.clone()).await.map_err(zenoh_error)?;
            let resend_at = (Instant::now() + STEP_RESEND_AFTER).min(deadline);
            while let Ok(received) = tokio::time::timeout_at(resend_at, self.answers.recv_async()).await {
                let sample = received.map_err(zenoh_error)?;
                let stepped: Stepped = codec::decode(&sample.payload().to_bytes()).map_err(codec_error)?;
                if stepped.stream == step.stream && stepped.number == step.number {
                    return Ok(stepped.reply);
                }
            }
            if Instant::now() >= deadline {
                return Err(RpcError::NoReply { key: key.clone(), timeout });
            }
            tracing::debug!(key = %key, number = step.number, "step unanswered; putting it again");
        }
    }
}

/// Waits until the robot's liveliness token is visible, which the server declares only once its
/// queryable is ready: after this, requests are not lost to the declaration race.
pub async fn wait_for_robot(session: &Session, robot: &RobotId, timeout: Duration) -> bool {
    let deadline = tokio::time::Instant::now() + timeout;
    let key = keys::robot_alive(robot);
    while tokio::time::Instant::now() < deadline {
        if let Ok(replies) = session.liveliness().get(&key).timeout(Duration::from_millis(500)).await {
            if let Ok(reply) = replies.recv_async().await {
                if reply.result().is_ok() {
                    return true;
                }
            }
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    false
}
