//! What the dashboard knows of its run, and the events that tell browsers about it. A browser
//! that connects gets everything so far, then every change, with nothing between the two lost
//! or doubled: the snapshot and the subscription are taken under the same lock that changes
//! are made under.

use gaitfarm_coordinator::evolution::config::RunConfig;
use gaitfarm_protocol::run_stream::{CommittedEvaluation, GenerationSummary, RunStatus};
use serde::Serialize;
use std::collections::BTreeSet;
use std::sync::{Arc, Mutex};
use tokio::sync::broadcast;

/// Who is on the farm, from the zenoh liveliness tokens.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Presence {
    pub coordinator: bool,
    pub clients: BTreeSet<String>,
    pub robots: BTreeSet<String>,
}

/// One message to the browsers, as its SSE event name and JSON data.
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Event {
    Evaluation(Box<CommittedEvaluation>),
    Generation(GenerationSummary),
    Status(RunStatus),
    Presence(Presence),
    Config(Box<RunConfig>),
}

impl Event {
    pub fn name(&self) -> &'static str {
        match self {
            Event::Evaluation(_) => "evaluation",
            Event::Generation(_) => "generation",
            Event::Status(_) => "status",
            Event::Presence(_) => "presence",
            Event::Config(_) => "config",
        }
    }
}

#[derive(Default)]
struct State {
    config: Option<Box<RunConfig>>,
    evaluations: Vec<CommittedEvaluation>,
    generations: Vec<GenerationSummary>,
    status: Option<RunStatus>,
    presence: Presence,
}

/// Events a slow browser may fall behind by before it is cut off (it reconnects and starts
/// again from a snapshot).
const BACKLOG: usize = 4096;

#[derive(Clone)]
pub struct Board {
    state: Arc<Mutex<State>>,
    events: broadcast::Sender<Event>,
}

impl Default for Board {
    fn default() -> Self {
        Self { state: Arc::default(), events: broadcast::channel(BACKLOG).0 }
    }
}

impl Board {
    fn change(&self, apply: impl FnOnce(&mut State) -> Option<Event>) {
        let Ok(mut state) = self.state.lock() else { return };
        if let Some(event) = apply(&mut state) {
            // No browser listening is fine.
            let _ = self.events.send(event);
        }
    }

    /// An evaluation, handed on in order and once by the run follower.
    pub fn evaluation(&self, e: &CommittedEvaluation) {
        self.change(|state| {
            state.evaluations.push(e.clone());
            Some(Event::Evaluation(Box::new(e.clone())))
        });
    }

    pub fn generation(&self, s: &GenerationSummary) {
        self.change(|state| {
            state.generations.push(s.clone());
            Some(Event::Generation(s.clone()))
        });
    }

    pub fn status(&self, status: &RunStatus) {
        self.change(|state| {
            if state.status.as_ref() == Some(status) {
                return None;
            }
            state.status = Some(status.clone());
            Some(Event::Status(status.clone()))
        });
    }

    pub fn config(&self, config: &RunConfig) {
        self.change(|state| {
            state.config = Some(Box::new(config.clone()));
            Some(Event::Config(Box::new(config.clone())))
        });
    }

    pub fn presence(&self, update: impl FnOnce(&mut Presence)) {
        self.change(|state| {
            let before = state.presence.clone();
            update(&mut state.presence);
            (state.presence != before).then(|| Event::Presence(state.presence.clone()))
        });
    }

    /// Everything so far as events, and the changes from then on.
    pub fn subscribe(&self) -> (Vec<Event>, broadcast::Receiver<Event>) {
        let Ok(state) = self.state.lock() else { return (Vec::new(), self.events.subscribe()) };
        let mut snapshot: Vec<Event> = state.config.iter().cloned().map(Event::Config).collect();
        snapshot.extend(state.evaluations.iter().map(|e| Event::Evaluation(Box::new(e.clone()))));
        snapshot.extend(state.generations.iter().cloned().map(Event::Generation));
        snapshot.extend(state.status.iter().cloned().map(Event::Status));
        snapshot.push(Event::Presence(state.presence.clone()));
        (snapshot, self.events.subscribe())
    }

    /// A committed evaluation and the run's configuration, for a replay.
    pub fn evaluation_and_config(&self, seq: u64) -> (Option<CommittedEvaluation>, Option<Box<RunConfig>>) {
        let Ok(state) = self.state.lock() else { return (None, None) };
        let evaluation = seq.checked_sub(1).and_then(|i| state.evaluations.get(i as usize)).cloned();
        (evaluation, state.config.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gaitfarm_protocol::evaluation::{Outcome, Terms};

    fn evaluation(seq: u64) -> CommittedEvaluation {
        let terms = Terms {
            xdot_mm_s: 1.0,
            dy_mm: 0.0,
            dphi_rad: 0.0,
            zddot: 0.0,
            p_blind: 0.0,
            fitness: 1.0,
            frames: 1,
            seconds: 1.0,
        };
        CommittedEvaluation {
            seq,
            job_id: format!("g0-i{seq}"),
            generation: 0,
            forward_id: seq,
            backward_id: seq,
            worker: "w".into(),
            attempts: 1,
            outcome: Outcome {
                forward: terms,
                backward: None,
                combined: 1.0,
                aborted: None,
                frames: 1,
                simulated_s: 1.0,
                wall_s: 1.0,
            },
            job: None,
        }
    }

    fn seqs(events: impl IntoIterator<Item = Event>) -> Vec<u64> {
        events
            .into_iter()
            .filter_map(|e| match e {
                Event::Evaluation(e) => Some(e.seq),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn a_late_browser_gets_everything_once_between_snapshot_and_live() {
        let board = Board::default();
        board.evaluation(&evaluation(1));
        board.evaluation(&evaluation(2));
        let (snapshot, mut live) = board.subscribe();
        board.evaluation(&evaluation(3));
        let mut received = seqs(snapshot);
        while let Ok(event) = live.try_recv() {
            received.extend(seqs([event]));
        }
        assert_eq!(received, vec![1, 2, 3]);
        assert_eq!(board.evaluation_and_config(2).0.map(|e| e.job_id), Some("g0-i2".into()));
        assert!(board.evaluation_and_config(4).0.is_none());
        assert!(board.evaluation_and_config(0).0.is_none());
    }

    #[test]
    fn only_changes_of_presence_and_status_are_sent() {
        let board = Board::default();
        let (_, mut live) = board.subscribe();
        board.presence(|p| p.coordinator = true);
        board.presence(|p| p.coordinator = true);
        assert!(matches!(live.try_recv(), Ok(Event::Presence(p)) if p.coordinator));
        assert!(live.try_recv().is_err(), "the same presence twice is one event");
    }
}
