//! The coordinator on the network: one event loop that owns a [`Board`] (an evolution [`Run`],
//! or a calibration) and answers workers'
//! lease and result requests, notices workers vanish, expires leases, serves the run's history
//! and publishes every committed evaluation, each generation's summary and the run's status.
//!
//! Workers pull: a lease request finding no open job is held (up to `hold`) and answered as
//! soon as a job is free, so idle workers learn of new work at once and load balances itself.
//!
//! A store that cannot write (a full disk) pauses the run rather than ending it: nothing is
//! leased ([`LeaseReply::Paused`]), a result that cannot be committed is answered
//! [`ResultReply::NotStored`] and its worker keeps it, and every few seconds the board tries
//! again; once the store takes writes, the run goes on by itself.

use gaitfarm_net::connect::stream_publisher;
use gaitfarm_protocol::codec::worth_a_warning;
use gaitfarm_protocol::coordinator_to_worker::LeaseReply;
use gaitfarm_protocol::coordinator_to_worker::ResultReply;
use gaitfarm_protocol::run_stream::Rejections;
use gaitfarm_protocol::worker_to_coordinator::{JobResult, LeaseRequest};
use gaitfarm_protocol::{ClientId, RunId, codec, keys};
use gaitfarm_scoring::settings::Settings;
use std::future::Future;
use std::time::{Duration, Instant};
use tokio::sync::mpsc;
use zenoh::Session;
use zenoh::pubsub::Publisher;
use zenoh::query::Query;
use zenoh::sample::SampleKind;

#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    #[error("cannot declare {key} on zenoh: {reason}")]
    Declare { key: String, reason: String },
    #[error(
        "run {run} is already served: another coordinator declares {key} on this network. Stop it, or give this \
         one another --run"
    )]
    AlreadyServed { run: RunId, key: String },
}

#[derive(Debug, Clone)]
pub struct ServiceOptions {
    pub run: RunId,
    /// How long a lease request may be held when no job is open.
    pub hold: Duration,
    /// How long to keep answering (with "finished") once the run has ended, so that every
    /// worker and watcher learns of it.
    pub linger: Duration,
}

impl ServiceOptions {
    pub fn new(run: RunId) -> Self {
        Self { run, hold: Duration::from_secs(5), linger: Duration::from_secs(1) }
    }
}

/// Why the loop returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    Finished,
    Stopped,
}

/// What the loop did, for the benchmarks: time spent handling lease requests and results
/// (decoding, deciding, committing, replying, publishing), not waiting.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ServiceStats {
    pub leases: u64,
    pub results: u64,
    pub busy: Duration,
}

/// What the event loop serves: jobs to lease, results to take, and what to publish.
pub trait Board {
    /// What fails: the store, for both kinds of run.
    type Error: std::error::Error + Send + Sync + 'static;
    /// The next job for `worker`, its lease kept in the store; an error (the store failed)
    /// hands out nothing.
    fn lease(&mut self, worker: &ClientId, now: Instant) -> Result<LeaseReply<Settings>, Self::Error>;
    /// Takes a result; returns the reply for the worker (sent after the commit) and what to
    /// publish about it, the status aside (the loop publishes it after every commit).
    fn submit(&mut self, run: &str, result: &JobResult) -> Result<Published, Self::Error>;
    /// A worker's liveliness ended: its jobs go back to the queue; returns them.
    fn worker_gone(&mut self, worker: &ClientId) -> Vec<String>;
    /// Leases past their deadline go back to the queue; returns them.
    fn expire(&mut self, now: Instant) -> Vec<String>;
    fn is_finished(&self) -> bool;
    /// What was turned away, counted by the loop and shown in the status.
    fn rejections(&mut self) -> &mut Rejections;
    /// The status, as published on `keys::run_status` (JSON), with why the run is paused
    /// while it is.
    fn status_json(&self, run: &str, paused: Option<&str>) -> Vec<u8>;
    /// Everything committed from sequence number `from` on (JSON).
    fn history_json(&self, run: &str, from: u64) -> Result<Vec<u8>, Self::Error>;
    /// After the store failed: does what the failure left undone and checks that the store
    /// can write again; returns what to publish about it.
    fn recover(&mut self) -> Result<Vec<(Stream, Vec<u8>)>, Self::Error>;
}

/// The publications of one result, with the reply to send first.
pub struct Published {
    pub reply: ResultReply,
    pub messages: Vec<(Stream, Vec<u8>)>,
    /// The result was committed, but what it started could not be stored.
    pub store_failed: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    Evaluations,
    Generations,
    Measurements,
}

pub(crate) fn json(value: &impl serde::Serialize) -> Vec<u8> {
    serde_json::to_vec(value).unwrap_or_default()
}

pub struct Served<B> {
    pub board: B,
    pub ending: Ending,
    pub stats: ServiceStats,
}

enum Event {
    Lease(Query),
    Result(Query),
    History(Query),
    WorkerGone(ClientId),
}

struct Streams {
    evaluations: Publisher<'static>,
    generations: Publisher<'static>,
    measurements: Publisher<'static>,
    status: Publisher<'static>,
}

impl Streams {
    fn of(&self, stream: Stream) -> &Publisher<'static> {
        match stream {
            Stream::Evaluations => &self.evaluations,
            Stream::Generations => &self.generations,
            Stream::Measurements => &self.measurements,
        }
    }
}

/// How often a paused run tries its store again.
const STORE_RETRY: Duration = Duration::from_secs(2);
/// How often a paused run says it still is.
const STILL_PAUSED_EVERY: Duration = Duration::from_secs(30);

/// The run paused because its store cannot write.
struct Paused {
    reason: String,
    since: Instant,
    tried: Instant,
    said: Instant,
}

impl Paused {
    fn begin(reason: String) -> Self {
        tracing::error!(
            reason,
            "the run store cannot write: leasing paused; every committed result is kept, and the run goes on by \
             itself once the store can write again (free space on its disk)"
        );
        let now = Instant::now();
        Self { reason, since: now, tried: now, said: now }
    }

    /// Why the run is paused, while it is: what its status says.
    fn reason_of(paused: &Option<Self>) -> Option<&str> {
        paused.as_ref().map(|p| p.reason.as_str())
    }

    fn reply(&self) -> LeaseReply<Settings> {
        LeaseReply::Paused { reason: format!("the coordinator cannot store leases now: {}", self.reason) }
    }
}

/// A lease request with no job for it yet.
struct Held {
    query: Query,
    worker: ClientId,
    since: Instant,
}

pub async fn serve<B: Board>(
    session: &Session,
    mut run: B,
    options: &ServiceOptions,
    shutdown: impl Future<Output = ()>,
) -> Result<Served<B>, ServiceError> {
    let id = &options.run;
    refuse_if_served(session, id).await?;
    let (events, mut inbox) = mpsc::unbounded_channel();
    let declare_error =
        |key: &str, e: zenoh::Error| ServiceError::Declare { key: key.to_owned(), reason: e.to_string() };
    let mut queryables = Vec::new();
    for (key, make) in [
        (keys::run_leases(id), Event::Lease as fn(Query) -> Event),
        (keys::run_results(id), Event::Result),
        (keys::run_history(id), Event::History),
    ] {
        let events = events.clone();
        let queryable = session
            .declare_queryable(key.clone())
            .callback(move |query| {
                let _ = events.send(make(query));
            })
            .await
            .map_err(|e| declare_error(&key, e))?;
        queryables.push(queryable);
    }
    let clients_key = keys::all_clients_alive();
    let worker_events = events.clone();
    let _workers = session
        .liveliness()
        .declare_subscriber(clients_key.clone())
        .callback(move |sample| {
            if sample.kind() == SampleKind::Delete {
                if let Some(client) = keys::client_from_alive_key(sample.key_expr().as_str()) {
                    let _ = worker_events.send(Event::WorkerGone(client));
                }
            }
        })
        .await
        .map_err(|e| declare_error(&clients_key, e))?;
    let publisher = |key: String| {
        stream_publisher(session, key.clone()).map_err(|e| ServiceError::Declare { key, reason: e.to_string() })
    };
    let streams = Streams {
        evaluations: publisher(keys::run_evaluations(id))?,
        generations: publisher(keys::run_generations(id))?,
        measurements: publisher(keys::run_measurements(id))?,
        status: publisher(keys::run_status(id))?,
    };
    // Declared last: whoever sees the token can be sure every queryable above is in place.
    let alive_key = keys::run_alive(id);
    let _token =
        session.liveliness().declare_token(alive_key.clone()).await.map_err(|e| declare_error(&alive_key, e))?;
    tracing::info!(run = %id, "coordinator serving");
    put(&streams.status, run.status_json(id.as_str(), None)).await;

    let mut stats = ServiceStats::default();
    // The last status published: the tick republishes it when anything in it changed since
    // (rejections, leases), at most at the tick's pace however fast they change.
    let mut published_status = run.status_json(id.as_str(), None);
    let mut held: Vec<Held> = Vec::new();
    let mut paused: Option<Paused> = None;
    let mut finished_at = run.is_finished().then(Instant::now);
    let mut tick = tokio::time::interval(Duration::from_millis(200));
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            () = &mut shutdown => {
                tracing::info!("coordinator stopping; the run can be resumed");
                return Ok(Served { board: run, ending: Ending::Stopped, stats });
            }
            Some(event) = inbox.recv() => match event {
                Event::Lease(query) => {
                    let started = Instant::now();
                    match (lease_request(&query), &paused) {
                        (Err(Refusal::Impostor(reason)), _) => {
                            refuse_impostor(&mut run, &query, &reason);
                            reply_bincode(&query, &LeaseReply::<Settings>::Refused { reason }).await;
                        }
                        (Ok(_), Some(stalled)) => reply_bincode(&query, &stalled.reply()).await,
                        (Ok(request), None) => match run.lease(&request.worker, started) {
                            Ok(LeaseReply::NoJobYet) => held.push(Held { query, worker: request.worker, since: started }),
                            Ok(reply) => reply_bincode(&query, &reply).await,
                            Err(error) => {
                                held.push(Held { query, worker: request.worker, since: started });
                                pause(&mut held, error.to_string(), &mut paused).await;
                            }
                        },
                        (Err(Refusal::Malformed(reason)), _) => refuse_malformed(&mut run, &query, &reason).await,
                    }
                    stats.leases += 1;
                    stats.busy += started.elapsed();
                }
                Event::Result(query) => {
                    let started = Instant::now();
                    match job_result(&query) {
                        Err(Refusal::Impostor(reason)) => {
                            refuse_impostor(&mut run, &query, &reason);
                            reply_bincode(&query, &ResultReply::Refused { reason }).await;
                        }
                        Ok(result) => {
                            let published = match run.submit(id.as_str(), &result) {
                                Ok(published) => published,
                                Err(error) => {
                                    let reason = error.to_string();
                                    reply_bincode(&query, &ResultReply::NotStored { reason: reason.clone() }).await;
                                    pause(&mut held, reason, &mut paused).await;
                                    stats.results += 1;
                                    stats.busy += started.elapsed();
                                    continue;
                                }
                            };
                            reply_bincode(&query, &published.reply).await;
                            match &published.reply {
                                ResultReply::Committed { .. } => {
                                    for (stream, message) in published.messages {
                                        put(streams.of(stream), message).await;
                                    }
                                    published_status = run.status_json(id.as_str(), Paused::reason_of(&paused));
                                    put(&streams.status, published_status.clone()).await;
                                }
                                ResultReply::Refused { reason } => {
                                    let refused = &mut run.rejections().refused_results;
                                    *refused += 1;
                                    if worth_a_warning(*refused) {
                                        tracing::warn!(worker = %result.worker, job = %result.job_id, reason, refused = *refused, "result refused");
                                    }
                                }
                                ResultReply::AlreadyRecorded | ResultReply::NotStored { .. } => {}
                            }
                            if let Some(reason) = published.store_failed {
                                pause(&mut held, reason, &mut paused).await;
                            }
                            if run.is_finished() && finished_at.is_none() {
                                finished_at = Some(Instant::now());
                            }
                            answer_held(&mut run, &mut held, &mut paused).await;
                        }
                        Err(Refusal::Malformed(reason)) => refuse_malformed(&mut run, &query, &reason).await,
                    }
                    stats.results += 1;
                    stats.busy += started.elapsed();
                }
                Event::History(query) => match history_from(&query) {
                    Ok(from) => match run.history_json(id.as_str(), from) {
                        Ok(history) => send_reply(&query, Ok(history)).await,
                        Err(error) => reply_error(&query, &error.to_string()).await,
                    },
                    Err(reason) => refuse_malformed(&mut run, &query, &reason).await,
                },
                Event::WorkerGone(worker) => {
                    held.retain(|h| h.worker != worker);
                    let jobs = run.worker_gone(&worker);
                    if !jobs.is_empty() {
                        tracing::warn!(%worker, ?jobs, "worker vanished; its jobs go back to the queue");
                        answer_held(&mut run, &mut held, &mut paused).await;
                    }
                }
            },
            _ = tick.tick() => {
                let now = Instant::now();
                let mut reopened = false;
                if let Some(stalled) = &mut paused
                    && now.duration_since(stalled.tried) >= STORE_RETRY
                {
                    stalled.tried = now;
                    match run.recover() {
                        Ok(messages) => {
                            tracing::info!(paused_s = stalled.since.elapsed().as_secs(), "the run store can write again; leasing goes on");
                            paused = None;
                            reopened = true;
                            for (stream, message) in messages {
                                put(streams.of(stream), message).await;
                            }
                            if run.is_finished() && finished_at.is_none() {
                                finished_at = Some(now);
                            }
                        }
                        Err(error) => {
                            stalled.reason = error.to_string();
                            if now.duration_since(stalled.said) >= STILL_PAUSED_EVERY {
                                stalled.said = now;
                                tracing::warn!(reason = stalled.reason, paused_s = stalled.since.elapsed().as_secs(), "the run store still cannot write; leasing stays paused");
                            }
                        }
                    }
                }
                let expired = run.expire(now);
                if !expired.is_empty() {
                    tracing::warn!(jobs = ?expired, "leases expired; the jobs go back to the queue");
                }
                if reopened || !expired.is_empty() {
                    answer_held(&mut run, &mut held, &mut paused).await;
                }
                // Answer long-held requests so that the workers' queries do not time out.
                let (stale, fresh): (Vec<Held>, Vec<Held>) =
                    held.drain(..).partition(|h| now.duration_since(h.since) >= options.hold);
                held = fresh;
                for h in stale {
                    reply_bincode(&h.query, &LeaseReply::<Settings>::NoJobYet).await;
                }
                let status = run.status_json(id.as_str(), Paused::reason_of(&paused));
                if status != published_status {
                    published_status = status;
                    put(&streams.status, published_status.clone()).await;
                }
                if finished_at.is_some_and(|at| now.duration_since(at) >= options.linger) {
                    tracing::info!("run finished");
                    return Ok(Served { board: run, ending: Ending::Finished, stats });
                }
            }
        }
    }
}

/// How long to look for another coordinator of the run before serving it.
const ANOTHER_COORDINATOR_PATIENCE: Duration = Duration::from_secs(1);
/// How long a new session may take to link to the farm before that look.
const LINK_PATIENCE: Duration = Duration::from_secs(3);

/// Refuses to serve a run whose liveliness token another session declares: two coordinators
/// of one run would lease the same jobs. A coordinator that died takes its token with its
/// session, so a restarted one is refused only while the router still holds a frozen one's.
async fn refuse_if_served(session: &Session, run: &RunId) -> Result<(), ServiceError> {
    // A session that is still connecting would see no token at all; one that reaches nobody
    // has no other coordinator to meet.
    if !gaitfarm_net::link_watch::wait_for_link(session, LINK_PATIENCE).await {
        return Ok(());
    }
    let key = keys::run_alive(run);
    // A peer's first queries may go out before the router has told it of the tokens it holds;
    // asking a few times over a second sees them.
    let deadline = tokio::time::Instant::now() + ANOTHER_COORDINATOR_PATIENCE;
    while tokio::time::Instant::now() < deadline {
        if let Ok(replies) = session.liveliness().get(&key).timeout(Duration::from_millis(250)).await {
            while let Ok(reply) = replies.recv_async().await {
                if reply.result().is_ok() {
                    return Err(ServiceError::AlreadyServed { run: run.clone(), key });
                }
            }
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    Ok(())
}

/// Hands newly opened jobs (or "finished") to the held lease requests, oldest first; a lease
/// the store cannot keep pauses the run.
async fn answer_held(run: &mut impl Board, held: &mut Vec<Held>, paused: &mut Option<Paused>) {
    if paused.is_some() {
        return;
    }
    let mut still = Vec::new();
    let mut pending = std::mem::take(held).into_iter();
    for h in pending.by_ref() {
        match run.lease(&h.worker, Instant::now()) {
            Ok(LeaseReply::NoJobYet) => still.push(h),
            Ok(reply) => reply_bincode(&h.query, &reply).await,
            Err(error) => {
                still.push(h);
                still.extend(pending);
                *held = still;
                pause(held, error.to_string(), paused).await;
                return;
            }
        }
    }
    *held = still;
}

/// Pauses the run (once: a run already paused stays as it is), and answers every held lease
/// request that nothing is handed out for now.
async fn pause(held: &mut Vec<Held>, reason: String, paused: &mut Option<Paused>) {
    let paused = paused.get_or_insert_with(|| Paused::begin(reason));
    for h in held.drain(..) {
        reply_bincode(&h.query, &paused.reply()).await;
    }
}

/// Why a lease or result request was not taken.
enum Refusal {
    Malformed(String),
    Impostor(String),
}

impl From<String> for Refusal {
    fn from(reason: String) -> Self {
        Refusal::Malformed(reason)
    }
}

fn lease_request(query: &Query) -> Result<LeaseRequest, Refusal> {
    let request: LeaseRequest = decode(query)?;
    own_name(query, &request.worker)?;
    Ok(request)
}

fn job_result(query: &Query) -> Result<JobResult, Refusal> {
    let result: JobResult = decode(query)?;
    own_name(query, &result.worker)?;
    Ok(result)
}

/// A request's worker must be the one its key names: the router's access control lets a
/// host's credentials ask on that host's names' keys only, so the key is who asked.
fn own_name(query: &Query, worker: &ClientId) -> Result<(), Refusal> {
    let key = query.key_expr().as_str();
    match keys::worker_of_run_key(key) {
        Some(named) if named == *worker => Ok(()),
        _ => Err(Refusal::Impostor(format!(
            "the request names worker {worker} but came on {key}: a worker asks under its own name"
        ))),
    }
}

fn refuse_impostor(run: &mut impl Board, query: &Query, reason: &str) {
    let impostors = &mut run.rejections().impostors;
    *impostors += 1;
    if worth_a_warning(*impostors) {
        tracing::warn!(key = %query.key_expr(), reason, impostors = *impostors, "request under another worker's name refused");
    }
}

/// A request that did not decode: counted, logged, and answered with the reason.
async fn refuse_malformed(run: &mut impl Board, query: &Query, reason: &str) {
    let malformed = &mut run.rejections().malformed;
    *malformed += 1;
    if worth_a_warning(*malformed) {
        tracing::warn!(key = %query.key_expr(), reason, malformed = *malformed, "malformed request refused");
    }
    reply_error(query, reason).await;
}

/// The `from` of a history query, which carries nothing else.
fn history_from(query: &Query) -> Result<u64, String> {
    if query.payload().is_some_and(|p| !p.is_empty()) {
        return Err("a history query carries no payload; ask with ?from=SEQ".into());
    }
    match query.parameters().get("from") {
        None => Ok(0),
        Some(from) => from.parse::<u64>().map_err(|_| format!("from={from:?} is not a sequence number")),
    }
}

fn decode<T: serde::de::DeserializeOwned>(query: &Query) -> Result<T, String> {
    let payload = query.payload().ok_or("the request has no payload")?;
    codec::decode(&payload.to_bytes()).map_err(|e| format!("malformed request: {e}"))
}

async fn reply_bincode<T: serde::Serialize>(query: &Query, value: &T) {
    send_reply(query, codec::encode(value).map_err(|e| e.to_string())).await;
}

async fn send_reply(query: &Query, bytes: Result<Vec<u8>, String>) {
    match bytes {
        Ok(bytes) => {
            if let Err(error) = query.reply(query.key_expr().clone(), bytes).await {
                tracing::warn!(%error, key = %query.key_expr(), "cannot send a reply");
            }
        }
        Err(error) => tracing::error!(%error, "cannot encode a reply"),
    }
}

async fn reply_error(query: &Query, reason: &str) {
    tracing::debug!(key = %query.key_expr(), reason, "request refused");
    if let Err(error) = query.reply_err(reason.to_owned()).await {
        tracing::warn!(%error, "cannot send an error reply");
    }
}

async fn put(publisher: &Publisher<'static>, message: Vec<u8>) {
    if let Err(error) = publisher.put(message).await {
        tracing::warn!(%error, key = %publisher.key_expr(), "cannot publish");
    }
}
