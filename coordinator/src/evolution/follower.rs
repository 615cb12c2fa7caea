//! Following a run from its zenoh streams: the history first, then live, every committed
//! evaluation exactly once and in order, whatever is missed or repeated on the way, and each
//! generation's summary after the evaluation that completed it. `watch` prints what it is
//! handed; the dashboard pushes it to browsers.

use super::config::RunConfig;
use super::run::RunHistory;
use gaitfarm_protocol::run_stream::{CommittedEvaluation, GenerationSummary, RunState, RunStatus};
use gaitfarm_protocol::{RunId, keys};
use std::collections::HashSet;
use std::time::Duration;
use zenoh::Session;

/// The follower could not subscribe to one of the run's streams.
#[derive(Debug, thiserror::Error)]
#[error("cannot subscribe to {key}: {reason}")]
pub struct FollowError {
    pub key: String,
    pub reason: String,
}

/// What a follower hands on, in order.
pub trait RunView {
    fn evaluation(&mut self, evaluation: &CommittedEvaluation);
    fn generation(&mut self, summary: &GenerationSummary);
    fn status(&mut self, status: &RunStatus);
    /// The run's configuration, from the first history that carries it.
    fn config(&mut self, _config: &RunConfig) {}
    /// The coordinator did not answer the first time it was asked.
    fn waiting(&mut self, _run: &RunId) {}
}

/// How often the history is asked for anyway, in case the last messages were missed.
const POLL: Duration = Duration::from_secs(1);

/// The ordering: what has been handed on, and what waits for an earlier evaluation.
struct InOrder<V> {
    view: V,
    next_seq: u64,
    generations_seen: HashSet<(u32, String)>,
    /// Summaries whose completing evaluation has not been handed on yet.
    pending: Vec<GenerationSummary>,
    config_seen: bool,
}

impl<V: RunView> InOrder<V> {
    fn evaluation(&mut self, e: &CommittedEvaluation) {
        if e.seq != self.next_seq {
            return;
        }
        self.next_seq += 1;
        self.view.evaluation(e);
        let next = self.next_seq;
        let (due, later): (Vec<_>, Vec<_>) = self.pending.drain(..).partition(|s| s.completed_at_seq < next);
        self.pending = later;
        for summary in &due {
            self.generation(summary);
        }
    }

    fn generation(&mut self, s: &GenerationSummary) {
        if s.completed_at_seq >= self.next_seq {
            if !self.pending.contains(s) {
                self.pending.push(s.clone());
            }
            return;
        }
        if self.generations_seen.insert((s.generation, s.population.clone())) {
            self.view.generation(s);
        }
    }

    fn history(&mut self, history: &RunHistory) {
        if let (Some(config), false) = (&history.config, self.config_seen) {
            self.config_seen = true;
            self.view.config(config);
        }
        for e in &history.evaluations {
            self.evaluation(e);
        }
        for s in &history.generations {
            self.generation(s);
        }
        self.view.status(&history.status);
    }

    /// Whether everything of a finished run has been handed on.
    fn complete(&self, status: &RunStatus) -> bool {
        status.state == RunState::Finished
            && self.next_seq > status.evaluations
            && self.pending.is_empty()
            && self.generations_seen.len() as u64 >= status.summaries
    }
}

async fn fetch_history(session: &Session, run: &RunId, from: u64) -> Option<RunHistory> {
    let replies = session.get(keys::run_history_from(run, from)).timeout(Duration::from_secs(5)).await.ok()?;
    let reply = replies.recv_async().await.ok()?;
    let sample = reply.result().ok()?;
    serde_json::from_slice(&sample.payload().to_bytes()).ok()
}

/// Follows `run` until it is finished and everything is handed to `view`; returns the view
/// and the final status. `ended` may give the run's whole history another way once the run is
/// over (a farm reads its own store when its coordinator has exited), for a follower that was
/// cut off from the coordinator when the run ended.
pub async fn follow<V: RunView>(
    session: &Session,
    run: &RunId,
    view: V,
    ended: impl std::future::Future<Output = RunHistory>,
) -> Result<(V, RunStatus), FollowError> {
    let subscribe = |key: String| async move {
        session.declare_subscriber(key.clone()).await.map_err(|e| FollowError { key, reason: e.to_string() })
    };
    let evaluations = subscribe(keys::run_evaluations(run)).await?;
    let generations = subscribe(keys::run_generations(run)).await?;
    let statuses = subscribe(keys::run_status(run)).await?;
    let mut order =
        InOrder { view, next_seq: 1, generations_seen: HashSet::new(), pending: Vec::new(), config_seen: false };
    let mut poll = tokio::time::interval(POLL);
    let mut last_status: Option<RunStatus> = None;
    let mut waiting_said = false;
    tokio::pin!(ended);
    let mut ended_seen = false;
    loop {
        tokio::select! {
            history = &mut ended, if !ended_seen => {
                ended_seen = true;
                order.history(&history);
                last_status = Some(history.status);
            }
            Ok(sample) = evaluations.recv_async() => {
                let Ok(e) = serde_json::from_slice::<CommittedEvaluation>(&sample.payload().to_bytes()) else { continue };
                if e.seq > order.next_seq {
                    // Something was missed: the store has it.
                    if let Some(history) = fetch_history(session, run, order.next_seq).await {
                        order.history(&history);
                    }
                }
                order.evaluation(&e);
            }
            Ok(sample) = generations.recv_async() => {
                if let Ok(s) = serde_json::from_slice::<GenerationSummary>(&sample.payload().to_bytes()) {
                    order.generation(&s);
                }
            }
            Ok(sample) = statuses.recv_async() => {
                if let Ok(status) = serde_json::from_slice::<RunStatus>(&sample.payload().to_bytes()) {
                    order.view.status(&status);
                    last_status = Some(status);
                }
            }
            _ = poll.tick() => {
                match fetch_history(session, run, order.next_seq).await {
                    Some(history) => {
                        order.history(&history);
                        last_status = Some(history.status);
                    }
                    None if !waiting_said => {
                        order.view.waiting(run);
                        waiting_said = true;
                    }
                    None => {}
                }
            }
        }
        if let Some(status) = last_status.as_ref().filter(|s| order.complete(s)) {
            return Ok((order.view, status.clone()));
        }
    }
}
