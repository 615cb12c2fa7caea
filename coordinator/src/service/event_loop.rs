//! The loop itself: every run it serves is a [`Slot`] with its board, its streams, its held
//! lease requests and whether its store is paused; a campaign adds one more lease key whose
//! requests any run may answer, in the order [`FairShare`] gives.

use super::fair_share::FairShare;
use super::requests::{
    Refusal, count_impostor, history_from, job_result, lease_request, put, refuse_malformed, reply_bincode,
    reply_error, send_reply,
};
use super::{Board, CampaignRun, Ending, ServedCampaign, ServiceError, ServiceStats, Stream, json};
use gaitfarm_net::connect::stream_publisher;
use gaitfarm_protocol::coordinator_to_worker::{CampaignLeaseReply, Lease, LeaseReply, ResultReply};
use gaitfarm_protocol::run_stream::{CampaignRun as CampaignRunStatus, CampaignStatus, Rejections, RunStatus};
use gaitfarm_protocol::{CampaignId, ClientId, RunId, keys};
use gaitfarm_scoring::settings::Settings;
use std::future::Future;
use std::time::{Duration, Instant};
use tokio::sync::mpsc;
use zenoh::Session;
use zenoh::pubsub::Publisher;
use zenoh::query::Query;
use zenoh::sample::SampleKind;

enum Event {
    Lease(usize, Query),
    Result(usize, Query),
    History(usize, Query),
    CampaignLease(Query),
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
/// How often the loop expires leases, answers long-held requests and republishes statuses.
const TICK: Duration = Duration::from_millis(200);

/// The run paused because its store cannot write.
struct Paused {
    reason: String,
    since: Instant,
    tried: Instant,
    said: Instant,
}

impl Paused {
    fn begin(run: &RunId, reason: String) -> Self {
        tracing::error!(
            %run,
            reason,
            "the run store cannot write: leasing paused; every committed result is kept, and the run goes on by \
             itself once the store can write again (free space on its disk)"
        );
        let now = Instant::now();
        Self { reason, since: now, tried: now, said: now }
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

/// One run the loop serves.
struct Slot<B> {
    id: RunId,
    board: B,
    streams: Streams,
    held: Vec<Held>,
    paused: Option<Paused>,
    finished_at: Option<Instant>,
    /// The last status published: the tick republishes it when anything in it changed since
    /// (rejections, leases), at most at the tick's pace however fast they change.
    published_status: Vec<u8>,
    /// Jobs handed out through the campaign's lease key.
    campaign_leases: u64,
    weight: f64,
}

impl<B: Board> Slot<B> {
    fn status(&self) -> Vec<u8> {
        self.board.status_json(self.id.as_str(), self.paused.as_ref().map(|p| p.reason.as_str()))
    }

    async fn publish_status(&mut self) {
        self.published_status = self.status();
        put(&self.streams.status, self.published_status.clone()).await;
    }

    fn note_if_finished(&mut self, now: Instant) {
        if self.board.is_finished() && self.finished_at.is_none() {
            self.finished_at = Some(now);
        }
    }

    /// Pauses the run (once: a run already paused stays as it is), and answers every held
    /// lease request that nothing is handed out for now.
    async fn pause(&mut self, reason: String) {
        let paused = self.paused.get_or_insert_with(|| Paused::begin(&self.id, reason));
        for h in self.held.drain(..) {
            reply_bincode(&h.query, &paused.reply()).await;
        }
    }

    /// Hands newly opened jobs (or "finished") to the held lease requests, oldest first; a
    /// lease the store cannot keep pauses the run.
    async fn answer_held(&mut self) {
        if self.paused.is_some() {
            return;
        }
        let mut still = Vec::new();
        let mut pending = std::mem::take(&mut self.held).into_iter();
        for h in pending.by_ref() {
            match self.board.lease(&h.worker, Instant::now()) {
                Ok(LeaseReply::NoJobYet) => still.push(h),
                Ok(reply) => reply_bincode(&h.query, &reply).await,
                Err(error) => {
                    still.push(h);
                    still.extend(pending);
                    self.held = still;
                    self.pause(error.to_string()).await;
                    return;
                }
            }
        }
        self.held = still;
    }

    async fn lease(&mut self, query: Query, stats: &mut ServiceStats) {
        let started = Instant::now();
        match (lease_request(&query), &self.paused) {
            (Err(Refusal::Impostor(reason)), _) => {
                count_impostor(self.board.rejections(), &query, &reason);
                reply_bincode(&query, &LeaseReply::<Settings>::Refused { reason }).await;
            }
            (Ok(_), Some(stalled)) => reply_bincode(&query, &stalled.reply()).await,
            (Ok(request), None) => match self.board.lease(&request.worker, started) {
                Ok(LeaseReply::NoJobYet) => self.held.push(Held { query, worker: request.worker, since: started }),
                Ok(reply) => reply_bincode(&query, &reply).await,
                Err(error) => {
                    self.held.push(Held { query, worker: request.worker, since: started });
                    self.pause(error.to_string()).await;
                }
            },
            (Err(Refusal::Malformed(reason)), _) => refuse_malformed(self.board.rejections(), &query, &reason).await,
        }
        stats.leases += 1;
        stats.busy += started.elapsed();
    }

    /// Takes a result; returns whether it committed one (so that jobs may have opened).
    async fn result(&mut self, query: Query, stats: &mut ServiceStats) -> bool {
        let started = Instant::now();
        let committed = self.take_result(&query).await;
        stats.results += 1;
        stats.busy += started.elapsed();
        committed
    }

    async fn take_result(&mut self, query: &Query) -> bool {
        let result = match job_result(query) {
            Ok(result) => result,
            Err(Refusal::Impostor(reason)) => {
                count_impostor(self.board.rejections(), query, &reason);
                reply_bincode(query, &ResultReply::Refused { reason }).await;
                return false;
            }
            Err(Refusal::Malformed(reason)) => {
                refuse_malformed(self.board.rejections(), query, &reason).await;
                return false;
            }
        };
        let published = match self.board.submit(self.id.as_str(), &result) {
            Ok(published) => published,
            Err(error) => {
                let reason = error.to_string();
                reply_bincode(query, &ResultReply::NotStored { reason: reason.clone() }).await;
                self.pause(reason).await;
                return false;
            }
        };
        reply_bincode(query, &published.reply).await;
        let committed = matches!(published.reply, ResultReply::Committed { .. });
        match &published.reply {
            ResultReply::Committed { .. } => {
                for (stream, message) in published.messages {
                    put(self.streams.of(stream), message).await;
                }
                self.publish_status().await;
            }
            ResultReply::Refused { reason } => {
                let refused = &mut self.board.rejections().refused_results;
                *refused += 1;
                if gaitfarm_protocol::codec::worth_a_warning(*refused) {
                    tracing::warn!(run = %self.id, worker = %result.worker, job = %result.job_id, reason, refused = *refused, "result refused");
                }
            }
            ResultReply::AlreadyRecorded | ResultReply::NotStored { .. } => {}
        }
        if let Some(reason) = published.store_failed {
            self.pause(reason).await;
        }
        self.note_if_finished(Instant::now());
        self.answer_held().await;
        committed
    }

    async fn history(&mut self, query: Query) {
        match history_from(&query) {
            Ok(from) => match self.board.history_json(self.id.as_str(), from) {
                Ok(history) => send_reply(&query, Ok(history)).await,
                Err(error) => reply_error(&query, &error.to_string()).await,
            },
            Err(reason) => refuse_malformed(self.board.rejections(), &query, &reason).await,
        }
    }

    /// A worker's liveliness ended; returns whether any of its jobs went back to the queue.
    async fn worker_gone(&mut self, worker: &ClientId) -> bool {
        self.held.retain(|h| h.worker != *worker);
        let jobs = self.board.worker_gone(worker);
        if jobs.is_empty() {
            return false;
        }
        tracing::warn!(run = %self.id, %worker, ?jobs, "worker vanished; its jobs go back to the queue");
        self.answer_held().await;
        true
    }

    /// The tick's work for this run: the store tried again while paused, leases expired,
    /// long-held requests answered, the status republished if it changed. Returns whether jobs
    /// may have opened.
    async fn tick(&mut self, now: Instant, hold: Duration) -> bool {
        let mut reopened = false;
        if let Some(stalled) = &mut self.paused
            && now.duration_since(stalled.tried) >= STORE_RETRY
        {
            stalled.tried = now;
            match self.board.recover() {
                Ok(messages) => {
                    tracing::info!(run = %self.id, paused_s = stalled.since.elapsed().as_secs(), "the run store can write again; leasing goes on");
                    self.paused = None;
                    reopened = true;
                    for (stream, message) in messages {
                        put(self.streams.of(stream), message).await;
                    }
                    self.note_if_finished(now);
                }
                Err(error) => {
                    stalled.reason = error.to_string();
                    if now.duration_since(stalled.said) >= STILL_PAUSED_EVERY {
                        stalled.said = now;
                        tracing::warn!(run = %self.id, reason = stalled.reason, paused_s = stalled.since.elapsed().as_secs(), "the run store still cannot write; leasing stays paused");
                    }
                }
            }
        }
        let expired = self.board.expire(now);
        if !expired.is_empty() {
            tracing::warn!(run = %self.id, jobs = ?expired, "leases expired; the jobs go back to the queue");
        }
        if reopened || !expired.is_empty() {
            self.answer_held().await;
        }
        answer_stale(&mut self.held, now, hold, &LeaseReply::<Settings>::NoJobYet).await;
        if self.status() != self.published_status {
            self.publish_status().await;
        }
        reopened || !expired.is_empty()
    }
}

/// Answers the requests held for `hold` or longer with `reply`, so that the workers' queries do
/// not time out.
async fn answer_stale<T: serde::Serialize>(held: &mut Vec<Held>, now: Instant, hold: Duration, reply: &T) {
    let (stale, fresh): (Vec<Held>, Vec<Held>) = held.drain(..).partition(|h| now.duration_since(h.since) >= hold);
    *held = fresh;
    for h in stale {
        reply_bincode(&h.query, reply).await;
    }
}

/// A campaign's own lease key: its held requests, its share of the workers, its status.
struct Campaign {
    id: CampaignId,
    held: Vec<Held>,
    share: FairShare,
    status: Publisher<'static>,
    published_status: Vec<u8>,
    rejected: Rejections,
    /// More runs follow once every run has ended: until then, "finished" is not the answer.
    more_to_come: bool,
}

/// What a campaign lease request gets.
enum Pick {
    Job(RunId, Box<Lease<Settings>>),
    NoJobYet,
    Finished,
    Paused(String),
}

impl Campaign {
    /// A job of the run whose turn it is among those with one open.
    async fn pick<B: Board>(&mut self, slots: &mut [Slot<B>], worker: &ClientId, now: Instant) -> Pick {
        for index in self.share.order() {
            let slot = &mut slots[index];
            if slot.paused.is_some() || slot.board.is_finished() {
                continue;
            }
            match slot.board.lease(worker, now) {
                Ok(LeaseReply::Job(lease)) => {
                    self.share.granted(index);
                    slot.campaign_leases += 1;
                    return Pick::Job(slot.id.clone(), lease);
                }
                Ok(_) => {}
                Err(error) => slot.pause(error.to_string()).await,
            }
        }
        let unfinished: Vec<&Slot<B>> = slots.iter().filter(|s| !s.board.is_finished()).collect();
        match unfinished.iter().all(|s| s.paused.is_some()) {
            true if unfinished.is_empty() && self.more_to_come => Pick::NoJobYet,
            true if unfinished.is_empty() => Pick::Finished,
            true => {
                let reason = unfinished[0].paused.as_ref().map(|p| p.reason.clone()).unwrap_or_default();
                Pick::Paused(format!("every unfinished run's store cannot write now, {}'s: {reason}", unfinished[0].id))
            }
            false => Pick::NoJobYet,
        }
    }

    async fn lease<B: Board>(&mut self, slots: &mut [Slot<B>], query: Query, stats: &mut ServiceStats) {
        let started = Instant::now();
        match lease_request(&query) {
            Err(Refusal::Impostor(reason)) => {
                count_impostor(&mut self.rejected, &query, &reason);
                reply_bincode(&query, &CampaignLeaseReply::<Settings>::Refused { reason }).await;
            }
            Err(Refusal::Malformed(reason)) => refuse_malformed(&mut self.rejected, &query, &reason).await,
            Ok(request) => {
                // A worker asks only when it holds no job, so any job still leased to it, in
                // any run, was lost on the way: it goes back to its run's queue first.
                for slot in slots.iter_mut() {
                    slot.board.worker_gone(&request.worker);
                }
                match self.pick(slots, &request.worker, started).await {
                    Pick::NoJobYet => self.held.push(Held { query, worker: request.worker, since: started }),
                    pick => reply_bincode(&query, &pick.reply()).await,
                }
            }
        }
        stats.leases += 1;
        stats.busy += started.elapsed();
    }

    /// Hands open jobs to the held campaign requests, oldest first.
    async fn answer_held<B: Board>(&mut self, slots: &mut [Slot<B>]) {
        let mut still = Vec::new();
        for h in std::mem::take(&mut self.held) {
            match self.pick(slots, &h.worker, Instant::now()).await {
                Pick::NoJobYet => still.push(h),
                pick => reply_bincode(&h.query, &pick.reply()).await,
            }
        }
        self.held = still;
    }

    fn status_json<B: Board>(&self, slots: &[Slot<B>]) -> Vec<u8> {
        let runs = slots
            .iter()
            .filter_map(|slot| {
                let status: RunStatus = serde_json::from_slice(&slot.status()).ok()?;
                Some(CampaignRunStatus { weight: slot.weight, campaign_leases: slot.campaign_leases, status })
            })
            .collect();
        json(&CampaignStatus { campaign: self.id.to_string(), runs, rejected: self.rejected })
    }

    async fn publish_status_if_changed<B: Board>(&mut self, slots: &[Slot<B>]) {
        let status = self.status_json(slots);
        if status != self.published_status {
            self.published_status = status;
            put(&self.status, self.published_status.clone()).await;
        }
    }
}

impl Pick {
    fn reply(self) -> CampaignLeaseReply<Settings> {
        match self {
            Pick::Job(run, lease) => CampaignLeaseReply::Job { run, lease },
            Pick::NoJobYet => CampaignLeaseReply::NoJobYet,
            Pick::Finished => CampaignLeaseReply::Finished,
            Pick::Paused(reason) => CampaignLeaseReply::Paused { reason },
        }
    }
}

fn declare_error(key: &str, e: impl std::fmt::Display) -> ServiceError {
    ServiceError::Declare { key: key.to_owned(), reason: e.to_string() }
}

/// What a campaign serves once every run it serves has ended: more runs, made from the ended
/// ones' boards.
pub type Followup<'a, B> = Box<dyn FnOnce(Vec<&B>) -> Result<Vec<CampaignRun<B>>, String> + Send + 'a>;

/// Declares one run's queryables and publishers; its requests arrive as events of `index`.
async fn open_slot<B: Board>(
    session: &Session,
    index: usize,
    run: CampaignRun<B>,
    events: &mpsc::UnboundedSender<Event>,
) -> Result<(Slot<B>, Vec<zenoh::query::Queryable<()>>), ServiceError> {
    let id = &run.run;
    let mut queryables = Vec::new();
    for (key, make) in [
        (keys::run_leases(id), Event::Lease as fn(usize, Query) -> Event),
        (keys::run_results(id), Event::Result),
        (keys::run_history(id), Event::History),
    ] {
        let events = events.clone();
        let queryable = session
            .declare_queryable(key.clone())
            .callback(move |query| {
                let _ = events.send(make(index, query));
            })
            .await
            .map_err(|e| declare_error(&key, e))?;
        queryables.push(queryable);
    }
    let publisher = |key: String| stream_publisher(session, key.clone()).map_err(|e| declare_error(&key, e));
    let streams = Streams {
        evaluations: publisher(keys::run_evaluations(id))?,
        generations: publisher(keys::run_generations(id))?,
        measurements: publisher(keys::run_measurements(id))?,
        status: publisher(keys::run_status(id))?,
    };
    let finished_at = run.board.is_finished().then(Instant::now);
    let slot = Slot {
        id: run.run,
        board: run.board,
        streams,
        held: Vec::new(),
        paused: None,
        finished_at,
        published_status: Vec::new(),
        campaign_leases: 0,
        weight: run.weight,
    };
    Ok((slot, queryables))
}

pub(super) async fn serve_runs<B: Board>(
    session: &Session,
    runs: Vec<CampaignRun<B>>,
    campaign_id: Option<&CampaignId>,
    mut followup: Option<Followup<'_, B>>,
    hold: Duration,
    linger: Duration,
    shutdown: impl Future<Output = ()>,
) -> Result<ServedCampaign<B>, ServiceError> {
    let run_keys: Vec<String> = runs.iter().map(|r| keys::run_alive(&r.run)).collect();
    let mut patterns = match run_keys.as_slice() {
        [one] => vec![one.clone()],
        _ => vec![keys::run_alive_any()],
    };
    patterns.extend(campaign_id.map(keys::campaign_alive));
    if let Some(key) = already_served(session, &patterns, &run_keys).await {
        return Err(match (campaign_id, runs.iter().find(|r| keys::run_alive(&r.run) == key)) {
            (_, Some(run)) => ServiceError::AlreadyServed { run: run.run.clone(), key },
            (Some(campaign), None) => ServiceError::CampaignServed { campaign: campaign.clone(), key },
            (None, None) => unreachable!("a single run's key is its own"),
        });
    }
    let (events, mut inbox) = mpsc::unbounded_channel();
    let mut queryables = Vec::new();
    let mut slots = Vec::with_capacity(runs.len());
    for (index, run) in runs.into_iter().enumerate() {
        let (slot, declared) = open_slot(session, index, run, &events).await?;
        slots.push(slot);
        queryables.extend(declared);
    }
    let publisher = |key: String| stream_publisher(session, key.clone()).map_err(|e| declare_error(&key, e));
    let mut campaign = match campaign_id {
        Some(id) => {
            let key = keys::campaign_leases(id);
            let events = events.clone();
            let queryable = session
                .declare_queryable(key.clone())
                .callback(move |query| {
                    let _ = events.send(Event::CampaignLease(query));
                })
                .await
                .map_err(|e| declare_error(&key, e))?;
            queryables.push(queryable);
            let weights: Vec<f64> = slots.iter().map(|s| s.weight).collect();
            Some(Campaign {
                id: id.clone(),
                held: Vec::new(),
                share: FairShare::new(&weights),
                status: publisher(keys::campaign_status(id))?,
                published_status: Vec::new(),
                rejected: Rejections::default(),
                more_to_come: followup.is_some(),
            })
        }
        None => None,
    };
    let clients_key = keys::all_clients_alive();
    let worker_events = events.clone();
    let _workers = session
        .liveliness()
        .declare_subscriber(clients_key.clone())
        .callback(move |sample| {
            if sample.kind() == SampleKind::Delete
                && let Some(client) = keys::client_from_alive_key(sample.key_expr().as_str())
            {
                let _ = worker_events.send(Event::WorkerGone(client));
            }
        })
        .await
        .map_err(|e| declare_error(&clients_key, e))?;
    // Declared last: whoever sees a token can be sure every queryable above is in place.
    let mut tokens = Vec::new();
    let alive_keys: Vec<String> =
        slots.iter().map(|s| keys::run_alive(&s.id)).chain(campaign_id.map(keys::campaign_alive)).collect();
    for key in alive_keys {
        tokens.push(session.liveliness().declare_token(key.clone()).await.map_err(|e| declare_error(&key, e))?);
    }
    for slot in &mut slots {
        tracing::info!(run = %slot.id, "coordinator serving");
        slot.publish_status().await;
    }
    if let Some(campaign) = &mut campaign {
        tracing::info!(campaign = %campaign.id, runs = slots.len(), "coordinator serving the campaign");
        campaign.publish_status_if_changed(&slots).await;
    }

    let mut stats = ServiceStats::default();
    let mut all_finished_at = None;
    let mut tick = tokio::time::interval(TICK);
    tokio::pin!(shutdown);
    let ending = loop {
        tokio::select! {
            () = &mut shutdown => {
                tracing::info!("coordinator stopping; the runs can be resumed");
                break Ending::Stopped;
            }
            Some(event) = inbox.recv() => {
                let opened = match event {
                    Event::Lease(index, query) => {
                        slots[index].lease(query, &mut stats).await;
                        false
                    }
                    Event::Result(index, query) => slots[index].result(query, &mut stats).await,
                    Event::History(index, query) => {
                        slots[index].history(query).await;
                        false
                    }
                    Event::CampaignLease(query) => {
                        if let Some(campaign) = &mut campaign {
                            campaign.lease(&mut slots, query, &mut stats).await;
                        }
                        false
                    }
                    Event::WorkerGone(worker) => {
                        if let Some(campaign) = &mut campaign {
                            campaign.held.retain(|h| h.worker != worker);
                        }
                        let mut opened = false;
                        for slot in &mut slots {
                            opened |= slot.worker_gone(&worker).await;
                        }
                        opened
                    }
                };
                if opened && let Some(campaign) = &mut campaign {
                    let started = Instant::now();
                    campaign.answer_held(&mut slots).await;
                    stats.busy += started.elapsed();
                }
            }
            _ = tick.tick() => {
                let now = Instant::now();
                let mut opened = false;
                for slot in &mut slots {
                    opened |= slot.tick(now, hold).await;
                }
                if let Some(campaign) = &mut campaign {
                    if opened {
                        campaign.answer_held(&mut slots).await;
                    }
                    answer_stale(&mut campaign.held, now, hold, &CampaignLeaseReply::<Settings>::NoJobYet).await;
                    campaign.publish_status_if_changed(&slots).await;
                }
                if all_finished_at.is_none() && slots.iter().all(|s| s.finished_at.is_some()) {
                    if let Some(more) = followup.take() {
                        let runs = more(slots.iter().map(|s| &s.board).collect()).map_err(ServiceError::Followup)?;
                        for run in runs {
                            let index = slots.len();
                            let weight = run.weight;
                            let (mut slot, declared) = open_slot(session, index, run, &events).await?;
                            queryables.extend(declared);
                            let key = keys::run_alive(&slot.id);
                            tokens.push(session.liveliness().declare_token(key.clone()).await.map_err(|e| declare_error(&key, e))?);
                            tracing::info!(run = %slot.id, "coordinator serving");
                            slot.publish_status().await;
                            slots.push(slot);
                            if let Some(campaign) = &mut campaign {
                                campaign.share.push(weight);
                            }
                        }
                        if let Some(campaign) = &mut campaign {
                            campaign.more_to_come = false;
                            campaign.answer_held(&mut slots).await;
                        }
                        continue;
                    }
                    all_finished_at = Some(now);
                    if let Some(campaign) = &mut campaign {
                        campaign.answer_held(&mut slots).await;
                    }
                }
                if all_finished_at.is_some_and(|at| now.duration_since(at) >= linger) {
                    tracing::info!(runs = slots.len(), "every run finished");
                    break Ending::Finished;
                }
            }
        }
    };
    drop(tokens);
    Ok(ServedCampaign { boards: slots.into_iter().map(|s| s.board).collect(), ending, stats })
}

/// How long to look for another coordinator of a run before serving it.
const ANOTHER_COORDINATOR_PATIENCE: Duration = Duration::from_secs(1);
/// How long a new session may take to link to the farm before that look.
const LINK_PATIENCE: Duration = Duration::from_secs(3);

/// The first of `ours` (or the campaign's key) whose liveliness token another session
/// declares, looked for under `patterns`: two coordinators of one run would lease the same
/// jobs. A coordinator that died takes its tokens with its session, so a restarted one is
/// refused only while the router still holds a frozen one's.
async fn already_served(session: &Session, patterns: &[String], ours: &[String]) -> Option<String> {
    // A session that is still connecting would see no token at all; one that reaches nobody
    // has no other coordinator to meet.
    if !gaitfarm_net::link_watch::wait_for_link(session, LINK_PATIENCE).await {
        return None;
    }
    // A peer's first queries may go out before the router has told it of the tokens it holds;
    // asking a few times over a second sees them.
    let deadline = tokio::time::Instant::now() + ANOTHER_COORDINATOR_PATIENCE;
    while tokio::time::Instant::now() < deadline {
        for pattern in patterns {
            let Ok(replies) = session.liveliness().get(pattern).timeout(Duration::from_millis(250)).await else {
                continue;
            };
            while let Ok(reply) = replies.recv_async().await {
                let Ok(sample) = reply.result() else { continue };
                let key = sample.key_expr().as_str();
                if key.starts_with("gaitfarm/campaign/") || ours.iter().any(|k| k == key) {
                    return Some(key.to_owned());
                }
            }
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    None
}
