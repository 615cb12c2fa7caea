//! A typed client of one robot over zenoh: what a worker uses to claim and drive a robot,
//! simulated or real, through the robot protocol.

use gaitfarm_net::connect::{ROBOT_MESSAGE_LIMIT, RpcError, call_within};
use gaitfarm_protocol::client_to_robot::{Command, Request, RobotConfig, Step};
use gaitfarm_protocol::robot_to_client::{Reply, RobotError, RobotInfo, Stepped};
use gaitfarm_protocol::sensors::SensorFrame;
use gaitfarm_protocol::{ClientId, HeadRequest, RobotId, WalkRequest, codec, keys};
use std::time::Duration;
use tokio::time::Instant;
use zenoh::Session;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;
use zenoh::query::{ConsolidationMode, Querier};
use zenoh::sample::Sample;

/// How long a request may take; a step of a simulated robot takes about a millisecond.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(10);
/// A step unanswered for this long is asked again (the robot answers a repeat from memory).
const STEP_RESEND_AFTER: Duration = Duration::from_millis(500);
/// How long a step query the robot keeps open may carry the stream's answers: zenoh ends it
/// then, and the next step is asked by query, which opens the stream again.
const STEP_STREAM_LIFETIME: Duration = Duration::from_secs(60);
/// How often an idle holder renews its claim: well inside `CLAIM_LEASE`.
const RENEW_EVERY: Duration = Duration::from_secs(1);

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

/// A client's presence on the network: the coordinator hands a vanished worker's jobs to others.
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

/// Renews a claim in the background while it lives (see [`RobotClient::keep_claimed`]).
pub struct ClaimKeeper {
    task: tokio::task::JoinHandle<()>,
}

impl Drop for ClaimKeeper {
    fn drop(&mut self) {
        self.task.abort();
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

/// One client's lockstep steps to one robot. A step is asked as a query, whose answers go to
/// this client alone; the robot keeps its holder's query open, and while it is open the next
/// steps go as puts and are answered on it (robot-sim's `OpenStream`): one message each way.
struct StepStream {
    key: String,
    steps: Querier<'static>,
    puts: Publisher<'static>,
    /// The answers of the last query, while it is open.
    open: Option<Answers>,
    stream: u64,
    last_number: u64,
}

type Answers = tokio::sync::mpsc::UnboundedReceiver<Sample>;

/// How waiting for a step's answer ended.
enum Heard {
    Answer(Reply),
    /// The query ended without it.
    Ended,
    TimedOut,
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
    /// the robot protocol (a configuration no robot would take) is refused before it is sent.
    pub async fn send(&self, command: Command) -> Result<Reply, RpcError> {
        let request = Request { client: self.client.clone(), command };
        call_within(&self.session, &self.key, &request, self.timeout, ROBOT_MESSAGE_LIMIT).await
    }

    async fn expect_done(&self, command: Command, name: &'static str) -> Result<(), ClientError> {
        match self.send(command).await? {
            Reply::Done => Ok(()),
            Reply::Error(error) => Err(ClientError::Refused { robot: self.robot.clone(), error }),
            _ => Err(ClientError::Unexpected { robot: self.robot.clone(), command: name }),
        }
    }

    /// Takes the robot, or keeps it if this client holds it already. The claim lasts while
    /// this client keeps talking to the robot: see [`RobotClient::keep_claimed`].
    pub async fn claim(&self) -> Result<(), ClientError> {
        self.expect_done(Command::Claim, "Claim").await
    }
    /// Renews this client's claim; refused with `NotHolder` if it was lost.
    pub async fn renew(&self) -> Result<(), ClientError> {
        self.expect_done(Command::Renew, "Renew").await
    }
    /// Renews the claim every second from a task of its own until the keeper is dropped, so
    /// that the robot stays this client's while it waits for work. A renewal refused says
    /// the claim was lost; the next command or step then fails the same way, which is where
    /// the client learns of it.
    pub fn keep_claimed(&self) -> ClaimKeeper {
        let renewer = self.clone_for_requests();
        let task = tokio::spawn(async move {
            let mut tick = tokio::time::interval(RENEW_EVERY);
            tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
            loop {
                tick.tick().await;
                if let Err(error) = renewer.renew().await {
                    tracing::debug!(robot = %renewer.robot, %error, "claim not renewed");
                }
            }
        });
        ClaimKeeper { task }
    }

    /// A second client of the same robot under the same id, for requests only.
    fn clone_for_requests(&self) -> Self {
        Self {
            session: self.session.clone(),
            client: self.client.clone(),
            robot: self.robot.clone(),
            key: self.key.clone(),
            timeout: self.timeout,
            steps: None,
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
            None => self.steps.insert(StepStream::open(&self.session, &self.robot, self.timeout).await?),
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
    /// Waits until the robot's step queryable is known here, so that the first step is not
    /// asked of nobody.
    async fn open(session: &Session, robot: &RobotId, timeout: Duration) -> Result<Self, RpcError> {
        let key = keys::robot_steps(robot);
        let zenoh_error = |e: zenoh::Error| RpcError::Zenoh { key: key.clone(), reason: e.to_string() };
        // Dropped rather than waited for under congestion, and asked again: a frozen robot
        // then costs a resend, never a blocked thread.
        let steps = session
            .declare_querier(key.clone())
            .consolidation(ConsolidationMode::None)
            .congestion_control(CongestionControl::Drop)
            .express(true)
            .timeout(STEP_STREAM_LIFETIME)
            .await
            .map_err(zenoh_error)?;
        let puts = session
            .declare_publisher(key.clone())
            .congestion_control(CongestionControl::Drop)
            .express(true)
            .await
            .map_err(zenoh_error)?;
        let deadline = Instant::now() + timeout;
        while !steps.matching_status().await.map_err(zenoh_error)?.matching() {
            if Instant::now() >= deadline {
                return Err(RpcError::NoReply { key, timeout });
            }
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        // A fresh random number from the standard library's per-process random keys.
        let stream = std::hash::BuildHasher::hash_one(&std::hash::RandomState::new(), Instant::now());
        Ok(Self { key, steps, puts, open: None, stream, last_number: 0 })
    }

    /// Sends the step (again, while unanswered) and returns the robot's answer to it; answers
    /// to other steps or streams are skipped.
    async fn exchange(&mut self, step: &Step, timeout: Duration) -> Result<Reply, RpcError> {
        let bytes = codec::encode(step).map_err(|source| self.codec_error(source))?;
        let deadline = Instant::now() + timeout;
        loop {
            let asked_at = Instant::now();
            let give_up = (asked_at + STEP_RESEND_AFTER).min(deadline);
            let heard = match self.open.take().filter(|answers| !answers.is_closed()) {
                Some(answers) => {
                    self.puts.put(bytes.clone()).await.map_err(|e| self.zenoh_error(e))?;
                    match self.answer(answers, step, give_up).await? {
                        // The stream ended (its lifetime, or the robot lost it): ask at once.
                        Heard::Ended => self.ask(&bytes, step, give_up).await?,
                        heard => heard,
                    }
                }
                None => self.ask(&bytes, step, give_up).await?,
            };
            match heard {
                Heard::Answer(reply) => return Ok(reply),
                // A query that ended early without the answer is not asked again at once.
                Heard::Ended => tokio::time::sleep_until(give_up).await,
                Heard::TimedOut => {}
            }
            if Instant::now() >= deadline {
                return Err(RpcError::NoReply { key: self.key.clone(), timeout });
            }
            tracing::debug!(key = %self.key, number = step.number, "step unanswered; asking again");
        }
    }

    fn zenoh_error(&self, error: zenoh::Error) -> RpcError {
        RpcError::Zenoh { key: self.key.clone(), reason: error.to_string() }
    }

    fn codec_error(&self, source: gaitfarm_protocol::codec::CodecError) -> RpcError {
        RpcError::Codec { key: self.key.clone(), source }
    }

    /// Asks the step as a query, which the robot may keep open for the stream.
    async fn ask(&mut self, bytes: &[u8], step: &Step, give_up: Instant) -> Result<Heard, RpcError> {
        // Through a callback rather than zenoh's channel: an answer that comes after this
        // client has moved on is dropped quietly.
        let (answers_in, answers) = tokio::sync::mpsc::unbounded_channel();
        let query = self.steps.get().payload(bytes.to_vec()).callback(move |reply| {
            if let Ok(sample) = reply.into_result() {
                let _ = answers_in.send(sample);
            }
        });
        query.await.map_err(|e| self.zenoh_error(e))?;
        self.answer(answers, step, give_up).await
    }

    /// Waits until `give_up` for the answer to `step` among `answers`; keeps them for the
    /// next step if they brought it.
    async fn answer(&mut self, mut answers: Answers, step: &Step, give_up: Instant) -> Result<Heard, RpcError> {
        loop {
            let sample = match tokio::time::timeout_at(give_up, answers.recv()).await {
                Err(_) => return Ok(Heard::TimedOut),
                Ok(None) => return Ok(Heard::Ended),
                Ok(Some(sample)) => sample,
            };
            let stepped: Stepped =
                codec::decode(&sample.payload().to_bytes()).map_err(|source| self.codec_error(source))?;
            if stepped.stream == step.stream && stepped.number == step.number {
                self.open = Some(answers);
                return Ok(Heard::Answer(stepped.reply));
            }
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
