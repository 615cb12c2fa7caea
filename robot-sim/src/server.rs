//! Serves simulated robots over zenoh: each robot under its own key prefix, driven by one
//! thread that owns it, so that robots run in parallel and a robot's requests are handled in
//! order.
//!
//! Per robot: a queryable on `keys::robot_rpc` for requests, a queryable and a subscriber on
//! `keys::robot_steps` for lockstep steps (see [`OpenStream`]), in `--realtime` mode a publisher on
//! `keys::robot_sensors`, and a liveliness token on `keys::robot_alive`, declared last so that
//! whoever sees it can be sure the queryable is there. A claim is a lease that the holder's
//! own messages renew (`robot_to_client::CLAIM_LEASE`): the robot frees it when its holder has
//! been silent that long, whatever any liveliness token elsewhere on the network does.

use crate::pipeline::PipelinedRobot;
use crate::robot::default_config;
use crate::world::SolverSettings;
use gaitfarm_net::connect::{ROBOT_MESSAGE_LIMIT, stream_publisher};
use gaitfarm_protocol::client_to_robot::{Command, Request, Step};
use gaitfarm_protocol::robot_to_client::{CLAIM_LEASE, Clock, Reply, RobotError, RobotInfo, Stepped};
use gaitfarm_protocol::sensors::Pose2;
use gaitfarm_protocol::walk::CAMERA_FPS;
use gaitfarm_protocol::{ClientId, HeadRequest, RobotId, WalkRequest, codec, keys};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use zenoh::bytes::ZBytes;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Subscriber;
use zenoh::query::{Query, Queryable};
use zenoh::{Session, Wait};

#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// Robots are named `{name}-0` .. `{name}-{robots-1}`.
    pub name: String,
    pub robots: usize,
    pub clock: Clock,
    pub settings: SolverSettings,
}

#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error("{0}")]
    Id(#[from] gaitfarm_protocol::IdError),
    #[error("zenoh refused to declare {key}: {reason}")]
    Declare { key: String, reason: String },
}

enum Input {
    Query(Query),
    Step(Query),
    /// A step sent as a put: one of the stream whose query the robot holds open.
    StepPut(ZBytes),
    Shutdown,
}

/// Robots being served. Dropping it without [`RobotServer::shutdown`] leaves the threads to end
/// with the process.
pub struct RobotServer {
    robots: Vec<ServedRobot>,
}

struct ServedRobot {
    id: RobotId,
    inputs: mpsc::Sender<Input>,
    thread: Option<JoinHandle<()>>,
    _queryable: Queryable<()>,
    _steps: Queryable<()>,
    _step_puts: Subscriber<()>,
    _token: LivelinessToken,
}

impl RobotServer {
    pub async fn start(session: &Session, options: &ServeOptions) -> Result<Self, ServeError> {
        let declare_error =
            |key: &str, e: zenoh::Error| ServeError::Declare { key: key.to_owned(), reason: e.to_string() };
        let mut robots = Vec::with_capacity(options.robots);
        for index in 0..options.robots {
            let id = RobotId::new(format!("{}-{index}", options.name))?;
            let (inputs, receiver) = mpsc::channel();
            let sensors = match options.clock {
                Clock::Realtime => {
                    let key = keys::robot_sensors(&id);
                    Some(
                        stream_publisher(session, key.clone())
                            .map_err(|e| ServeError::Declare { key, reason: e.to_string() })?,
                    )
                }
                Clock::Lockstep => None,
            };
            let worker = RobotThread {
                id: id.clone(),
                clock: options.clock,
                settings: options.settings,
                sensors,
                robot: PipelinedRobot::new(default_config(), options.settings)
                    .unwrap_or_else(|_| unreachable!("the known gait is valid")),
                holder: None,
                holder_heard: Instant::now(),
                drive: (WalkRequest::STAND, HeadRequest::default()),
                last_answer: None,
                open_stream: None,
                malformed: 0,
            };
            let thread = std::thread::Builder::new()
                .name(format!("robot {id}"))
                .spawn(move || worker.run(receiver))
                .map_err(|e| ServeError::Declare { key: id.to_string(), reason: e.to_string() })?;
            let rpc_key = keys::robot_rpc(&id);
            let to_robot = inputs.clone();
            let queryable = session
                .declare_queryable(rpc_key.clone())
                .callback(move |query| {
                    let _ = to_robot.send(Input::Query(query));
                })
                .await
                .map_err(|e| declare_error(&rpc_key, e))?;
            let steps_key = keys::robot_steps(&id);
            let to_robot = inputs.clone();
            let steps = session
                .declare_queryable(steps_key.clone())
                .callback(move |query| {
                    let _ = to_robot.send(Input::Step(query));
                })
                .await
                .map_err(|e| declare_error(&steps_key, e))?;
            let to_robot = inputs.clone();
            let step_puts = session
                .declare_subscriber(steps_key.clone())
                .callback(move |sample| {
                    let _ = to_robot.send(Input::StepPut(sample.payload().clone()));
                })
                .await
                .map_err(|e| declare_error(&steps_key, e))?;
            let alive_key = keys::robot_alive(&id);
            let token = session
                .liveliness()
                .declare_token(alive_key.clone())
                .await
                .map_err(|e| declare_error(&alive_key, e))?;
            tracing::info!(robot = %id, clock = ?options.clock, "serving");
            robots.push(ServedRobot {
                id,
                inputs,
                thread: Some(thread),
                _queryable: queryable,
                _steps: steps,
                _step_puts: step_puts,
                _token: token,
            });
        }
        Ok(Self { robots })
    }

    pub fn robot_ids(&self) -> Vec<RobotId> {
        self.robots.iter().map(|r| r.id.clone()).collect()
    }

    /// Withdraws every robot (tokens first, so clients stop sending) and joins the threads.
    pub fn shutdown(mut self) {
        for robot in &mut self.robots {
            let _ = robot.inputs.send(Input::Shutdown);
        }
        for robot in &mut self.robots {
            if let Some(thread) = robot.thread.take() {
                let _ = thread.join();
            }
        }
    }
}

struct RobotThread {
    id: RobotId,
    clock: Clock,
    settings: SolverSettings,
    sensors: Option<zenoh::pubsub::Publisher<'static>>,
    robot: PipelinedRobot,
    holder: Option<ClientId>,
    /// When the holder was last heard from: its claim lasts until `CLAIM_LEASE` after.
    holder_heard: Instant,
    drive: (WalkRequest, HeadRequest),
    /// The holder's last step (stream, number) and its encoded answer, for a repeat.
    last_answer: Option<(u64, u64, ZBytes)>,
    open_stream: Option<OpenStream>,
    malformed: u64,
}

/// The holder's last step query, kept open: the later steps of its stream come as puts and are
/// answered on it, one message each way, where a query per step costs zenoh a third message
/// and a timeout task in each session. The answers still go to the stepping client alone. A
/// put of any other stream, or from anyone else, has nowhere to be answered and is dropped;
/// its sender asks again by query. The query ends (and its client asks the next step by
/// query) when the holder asks by query again, or loses the robot, or the query's own timeout
/// ends it at the client.
struct OpenStream {
    stream: u64,
    query: Query,
}

impl RobotThread {
    fn run(mut self, inputs: mpsc::Receiver<Input>) {
        let frame = Duration::from_secs_f64(1.0 / CAMERA_FPS);
        let mut next_frame = Instant::now() + frame;
        loop {
            // A held robot wakes at least at its claim's end, and in real time at each frame.
            let wake = match (self.clock, &self.holder) {
                (Clock::Realtime, Some(_)) => Some(next_frame.min(self.claim_ends())),
                (Clock::Lockstep, Some(_)) => Some(self.claim_ends()),
                (_, None) => None,
            };
            let input = match wake {
                Some(wake) => match inputs.recv_timeout(wake.saturating_duration_since(Instant::now())) {
                    Ok(input) => Some(input),
                    Err(mpsc::RecvTimeoutError::Timeout) => None,
                    Err(mpsc::RecvTimeoutError::Disconnected) => return,
                },
                None => match inputs.recv() {
                    Ok(input) => Some(input),
                    Err(_) => return,
                },
            };
            // Checked before anything is handled: after a long stall (a frozen process), the
            // holder's queued messages cannot tell how long it was silent.
            self.expire_claim();
            match input {
                None => {
                    if self.clock == Clock::Realtime && self.holder.is_some() && Instant::now() >= next_frame {
                        self.publish_frame();
                        // Keep the 30 Hz grid; if the machine fell behind, do not try to catch up.
                        next_frame = (next_frame + frame).max(Instant::now());
                    }
                }
                Some(Input::Query(query)) => self.answer(query),
                Some(Input::Step(query)) => self.step(query),
                Some(Input::StepPut(payload)) => self.step_put(&payload),
                Some(Input::Shutdown) => return,
            }
            if self.holder.is_none() {
                next_frame = Instant::now() + frame;
            }
        }
    }

    fn claim_ends(&self) -> Instant {
        self.holder_heard + CLAIM_LEASE
    }

    /// Frees the robot if its holder has been silent for the claim lease.
    fn expire_claim(&mut self) {
        if let Some(holder) = &self.holder
            && Instant::now() >= self.claim_ends()
        {
            tracing::info!(robot = %self.id, client = %holder, lease = ?CLAIM_LEASE, "holder silent; claim released");
            self.release();
        }
    }

    /// A message from `client`: renews the claim if it is the holder.
    fn heard_from(&mut self, client: &ClientId) {
        if self.holder.as_ref() == Some(client) {
            self.holder_heard = Instant::now();
        }
    }

    fn publish_frame(&mut self) {
        let (walk, head) = self.drive;
        let frame = self.robot.free_running().step(walk, head);
        if let (Some(publisher), Ok(bytes)) = (&self.sensors, codec::encode(&frame)) {
            if let Err(error) = publisher.put(bytes).wait() {
                tracing::warn!(robot = %self.id, %error, "cannot publish a sensor frame");
            }
        }
    }

    fn release(&mut self) {
        self.holder = None;
        self.drive = (WalkRequest::STAND, HeadRequest::default());
        self.last_answer = None;
        self.open_stream = None;
    }

    /// A lockstep step asked as a query, so that only the stepping client ever sees the
    /// answer (no subscriber can draw a robot's traffic, nor hold it back). The holder's query
    /// stays open for the stream's later steps ([`OpenStream`]); any other ends once answered.
    fn step(&mut self, query: Query) {
        let decoded = match query.payload() {
            Some(payload) => {
                codec::decode_within::<Step>(&payload.to_bytes(), ROBOT_MESSAGE_LIMIT).map_err(|e| e.to_string())
            }
            None => Err("the step has no payload".to_owned()),
        };
        let step = match decoded {
            Ok(step) => step,
            Err(reason) => {
                self.count_malformed(query.key_expr().as_str(), &reason);
                let refusal = Stepped { stream: 0, number: 0, reply: Reply::Error(RobotError::Malformed(reason)) };
                if let Ok(bytes) = codec::encode(&refusal) {
                    self.answer_step(&query, ZBytes::from(bytes));
                }
                return;
            }
        };
        let Some((answer, from_holder)) = self.answer_to(&step) else { return };
        self.answer_step(&query, answer);
        if from_holder && self.clock == Clock::Lockstep {
            // Whatever stream was open before ends here (zenoh's final message to it).
            self.open_stream = Some(OpenStream { stream: step.stream, query });
            self.robot.advance();
        }
    }

    /// A lockstep step sent as a put: answered on the holder's open query of its stream, or
    /// dropped if there is none.
    fn step_put(&mut self, payload: &ZBytes) {
        let step = match codec::decode_within::<Step>(&payload.to_bytes(), ROBOT_MESSAGE_LIMIT) {
            Ok(step) => step,
            Err(error) => return self.count_malformed(&keys::robot_steps(&self.id), &error.to_string()),
        };
        let open = self.holder.as_ref() == Some(&step.client)
            && self.open_stream.as_ref().is_some_and(|open| open.stream == step.stream);
        if !open {
            // Its sender hears nothing and asks again by query, which opens a stream.
            self.heard_from(&step.client);
            tracing::debug!(robot = %self.id, client = %step.client, number = step.number, "a step put outside an open stream dropped");
            return;
        }
        let Some((answer, _)) = self.answer_to(&step) else { return };
        if let Some(open) = &self.open_stream {
            self.answer_step(&open.query, answer);
        }
        if self.clock == Clock::Lockstep {
            self.robot.advance();
        }
    }

    /// The encoded answer to a decoded step, and whether it came from the holder: from memory
    /// for a repeat, none for a step older than the last of its stream (a late repeat).
    fn answer_to(&mut self, step: &Step) -> Option<(ZBytes, bool)> {
        self.heard_from(&step.client);
        let from_holder = self.holder.as_ref() == Some(&step.client);
        if from_holder
            && let Some((stream, number, answer)) = &self.last_answer
            && step.stream == *stream
        {
            if step.number == *number {
                return Some((answer.clone(), true));
            }
            if step.number < *number {
                tracing::debug!(robot = %self.id, number = step.number, "late repeat of a step dropped");
                return None;
            }
        }
        let reply = match from_holder {
            true => self.take_step(step),
            false => Reply::Error(self.stranger_refusal(step.client.clone())),
        };
        let answer = match codec::encode(&Stepped { stream: step.stream, number: step.number, reply }) {
            Ok(bytes) => ZBytes::from(bytes),
            Err(error) => {
                tracing::error!(robot = %self.id, %error, "cannot encode a step's answer");
                return None;
            }
        };
        if from_holder {
            self.last_answer = Some((step.stream, step.number, answer.clone()));
        }
        Some((answer, from_holder))
    }

    /// The holder's step, or why its targets cannot be taken.
    fn take_step(&mut self, step: &Step) -> Reply {
        if let Some(refusal) = self.refuse_targets(
            Clock::Lockstep,
            "send Drive and read frames from the sensors key",
            &step.walk,
            &step.head,
        ) {
            return refusal;
        }
        Reply::Sensors(Box::new(self.robot.step(step.walk, step.head)))
    }

    /// Sent at once; under congestion dropped rather than waited for, as the client's query
    /// asks (`CongestionControl::Drop`): a client that hears nothing asks again and is
    /// answered from memory. A query not kept open ends when its owner drops it, at once.
    fn answer_step(&self, query: &Query, answer: ZBytes) {
        let reply = query.reply(query.key_expr().clone(), answer).express(true).wait();
        if let Err(error) = reply {
            tracing::warn!(robot = %self.id, %error, "cannot answer a step");
        }
    }

    /// A request or step that did not decode: counted (`RobotInfo::malformed`) and logged.
    fn count_malformed(&mut self, key: &str, reason: &str) {
        self.malformed += 1;
        if codec::worth_a_warning(self.malformed) {
            tracing::warn!(robot = %self.id, key, reason, malformed = self.malformed, "malformed request refused");
        }
    }

    fn answer(&mut self, query: Query) {
        let decoded = match query.payload() {
            None => Err("the request has no payload".to_owned()),
            Some(p) => codec::decode_within::<Request>(&p.to_bytes(), ROBOT_MESSAGE_LIMIT).map_err(|e| e.to_string()),
        };
        let reply = match decoded {
            Err(reason) => {
                self.count_malformed(query.key_expr().as_str(), &reason);
                Reply::Error(RobotError::Malformed(reason))
            }
            Ok(request) => self.handle(request),
        };
        if let Reply::Error(error) = &reply {
            tracing::debug!(robot = %self.id, %error, "request refused");
        }
        match codec::encode(&reply) {
            Ok(bytes) => {
                if let Err(error) = query.reply(query.key_expr().clone(), bytes).wait() {
                    tracing::warn!(robot = %self.id, %error, "cannot send a reply");
                }
            }
            Err(error) => tracing::error!(robot = %self.id, %error, "cannot encode a reply"),
        }
        // The first frame after a (re)start can be simulated before it is asked for.
        if self.clock == Clock::Lockstep && self.holder.is_some() {
            self.robot.advance();
        }
    }

    fn handle(&mut self, Request { client, command }: Request) -> Reply {
        self.heard_from(&client);
        match command {
            Command::Describe => return Reply::Info(Box::new(self.info())),
            Command::Claim => return self.claim(client),
            _ => {}
        }
        if self.holder.as_ref() != Some(&client) {
            return Reply::Error(self.stranger_refusal(client));
        }
        match command {
            Command::Describe | Command::Claim => unreachable!("answered above"),
            Command::Renew => Reply::Done,
            Command::Release => {
                self.release();
                Reply::Done
            }
            Command::Configure(config) => match config.gait.validate() {
                Err(error) => Reply::Error(RobotError::InvalidParams(error.to_string())),
                Ok(()) if !pose_is_sane(&config.start) => Reply::Error(RobotError::InvalidRequest(format!(
                    "start pose {:?} must be finite, in front of the pattern (x < -300 mm) and within 5 m of it",
                    config.start
                ))),
                Ok(()) if let Some(Err(error)) = config.calibration.as_ref().map(|t| t.validate(&config.gait)) => {
                    Reply::Error(RobotError::InvalidRequest(format!("bad calibration table: {error}")))
                }
                Ok(()) => match PipelinedRobot::new(config, self.settings) {
                    Ok(robot) => {
                        self.robot = robot;
                        Reply::Done
                    }
                    Err(error) => Reply::Error(RobotError::InvalidParams(error.to_string())),
                },
            },
            Command::SetGait(gait) => match self.robot.set_gait(gait) {
                Ok(()) => Reply::Done,
                Err(error) => Reply::Error(RobotError::InvalidParams(error.to_string())),
            },
            Command::Reset => {
                self.robot.reset();
                Reply::Done
            }
            Command::Drive { walk, head } => {
                if let Some(refusal) = self.refuse_targets(
                    Clock::Realtime,
                    "put steps on the steps key to advance frame by frame",
                    &walk,
                    &head,
                ) {
                    return refusal;
                }
                self.drive = (walk, head);
                Reply::Done
            }
        }
    }

    /// Why a client that does not hold the robot is refused.
    fn stranger_refusal(&self, client: ClientId) -> RobotError {
        match &self.holder {
            Some(holder) => RobotError::HeldByOther { holder: holder.clone() },
            None => RobotError::NotHolder { client },
        }
    }

    /// The refusal of a step or a `Drive` this robot cannot take: the wrong clock (with a hint
    /// at what to send instead) or targets out of range.
    fn refuse_targets(&self, wanted: Clock, hint: &str, walk: &WalkRequest, head: &HeadRequest) -> Option<Reply> {
        if self.clock != wanted {
            return Some(Reply::Error(RobotError::WrongClock { clock: self.clock, hint: hint.into() }));
        }
        let invalid = walk.validate().and_then(|()| head.validate()).err()?;
        Some(Reply::Error(RobotError::InvalidRequest(invalid.to_string())))
    }

    fn claim(&mut self, client: ClientId) -> Reply {
        match &self.holder {
            Some(holder) if *holder == client => return Reply::Done,
            Some(holder) => return Reply::Error(RobotError::HeldByOther { holder: holder.clone() }),
            None => {}
        }
        self.last_answer = None;
        self.open_stream = None;
        tracing::info!(robot = %self.id, %client, "claimed");
        self.holder = Some(client);
        self.holder_heard = Instant::now();
        Reply::Done
    }

    fn info(&self) -> RobotInfo {
        RobotInfo {
            robot: self.id.clone(),
            clock: self.clock,
            holder: self.holder.clone(),
            config: self.robot.config().clone(),
            time_s: self.robot.time_s(),
            malformed: self.malformed,
        }
    }
}

fn pose_is_sane(pose: &Pose2) -> bool {
    let finite = pose.x_mm.is_finite() && pose.y_mm.is_finite() && pose.theta_rad.is_finite();
    finite && pose.x_mm < -300.0 && pose.x_mm.hypot(pose.y_mm) < 5000.0
}
