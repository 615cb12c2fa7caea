//! The coordinator on the network: one event loop that owns a [`Board`] (an evolution `Run`,
//! or a calibration) and answers workers' lease and result requests, notices workers vanish,
//! expires leases, serves the run's history and publishes every committed evaluation, each
//! generation's summary and the run's status.
//!
//! The same loop serves a campaign: many runs, each with its own board, store, keys and
//! streams, and one more lease key on which a worker gets a job of whichever run's turn it is
//! ([`fair_share`]), so that no run starves while another has jobs and workers idle at no
//! run's generation barrier.
//!
//! Workers pull: a lease request finding no open job is held (up to `hold`) and answered as
//! soon as a job is free, so idle workers learn of new work at once and load balances itself.
//!
//! A store that cannot write (a full disk) pauses the run rather than ending it: nothing is
//! leased ([`LeaseReply::Paused`]), a result that cannot be committed is answered
//! [`ResultReply::NotStored`] and its worker keeps it, and every few seconds the board tries
//! again; once the store takes writes, the run goes on by itself.

use gaitfarm_protocol::coordinator_to_worker::{LeaseReply, ResultReply};
use gaitfarm_protocol::run_stream::Rejections;
use gaitfarm_protocol::worker_to_coordinator::JobResult;
use gaitfarm_protocol::{CampaignId, ClientId, RunId};
use gaitfarm_scoring::settings::Settings;
use std::future::Future;
use std::time::{Duration, Instant};
use zenoh::Session;

mod event_loop;
pub mod fair_share;
mod requests;

#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    #[error("cannot declare {key} on zenoh: {reason}")]
    Declare { key: String, reason: String },
    #[error(
        "run {run} is already served: another coordinator declares {key} on this network. Stop it, or give this \
         one another --run"
    )]
    AlreadyServed { run: RunId, key: String },
    #[error(
        "campaign {campaign} is already served: another coordinator declares {key} on this network. Stop it, or \
         give this campaign another name"
    )]
    CampaignServed { campaign: CampaignId, key: String },
    #[error("the runs that follow the campaign's could not be made: {0}")]
    Followup(String),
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

/// A campaign's runs served together.
#[derive(Debug, Clone)]
pub struct CampaignOptions {
    pub campaign: CampaignId,
    /// How long a lease request may be held when no run has a job open.
    pub hold: Duration,
    /// How long to keep answering once every run has ended.
    pub linger: Duration,
}

impl CampaignOptions {
    pub fn new(campaign: CampaignId) -> Self {
        Self { campaign, hold: Duration::from_secs(5), linger: Duration::from_secs(1) }
    }
}

/// One run of a campaign: its board, its name, its share of the workers.
pub struct CampaignRun<B> {
    pub run: RunId,
    /// Its share of the workers against the other runs' (positive).
    pub weight: f64,
    pub board: B,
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

/// What a campaign's loop hands back: every run's board, in the campaign's order.
pub struct ServedCampaign<B> {
    pub boards: Vec<B>,
    pub ending: Ending,
    pub stats: ServiceStats,
}

/// Serves one run until it is finished (and has lingered) or `shutdown` completes.
pub async fn serve<B: Board>(
    session: &Session,
    board: B,
    options: &ServiceOptions,
    shutdown: impl Future<Output = ()>,
) -> Result<Served<B>, ServiceError> {
    let runs = vec![CampaignRun { run: options.run.clone(), weight: 1.0, board }];
    let served = event_loop::serve_runs(session, runs, None, None, options.hold, options.linger, shutdown).await?;
    let Some(board) = served.boards.into_iter().next() else { unreachable!("the loop hands back every board") };
    Ok(Served { board, ending: served.ending, stats: served.stats })
}

pub use event_loop::Followup;

/// Serves a campaign's runs until every one is finished (and they have lingered) or `shutdown`
/// completes. Each run is served on its own keys as [`serve`] serves it, and workers may also
/// ask the campaign for a job of any of them. Once all have ended, `followup` (if any) may add
/// more runs, made from their boards, which are served the same way.
pub async fn serve_campaign<B: Board>(
    session: &Session,
    runs: Vec<CampaignRun<B>>,
    followup: Option<Followup<'_, B>>,
    options: &CampaignOptions,
    shutdown: impl Future<Output = ()>,
) -> Result<ServedCampaign<B>, ServiceError> {
    let campaign = Some(&options.campaign);
    event_loop::serve_runs(session, runs, campaign, followup, options.hold, options.linger, shutdown).await
}
