//! `gaitfarm watch`: follows a run live: every committed evaluation, each generation's
//! summary, a progress bar and the best fitness so far. A watcher that joins late first gets
//! the history from the coordinator's store; sequence numbers make sure that every committed
//! evaluation is shown exactly once, whatever is missed or repeated on the way.

use anyhow::Context;
use gaitfarm_protocol::connect::ConnectArgs;
use gaitfarm_protocol::run_stream::{CommittedEvaluation, GenerationSummary, History, RunState, RunStatus};
use gaitfarm_protocol::{RunId, keys};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::collections::HashSet;
use std::time::Duration;
use zenoh::Session;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub connect: ConnectArgs,
    /// The run to follow
    #[arg(long, default_value = "main")]
    pub run: RunId,
    /// Print one JSON object per line ({"evaluation": ...}, {"generation": ...}, {"status": ...})
    /// instead of the table and progress bar
    #[arg(long)]
    pub json: bool,
}

/// What `--json` prints, one per line.
#[derive(Serialize)]
#[serde(rename_all = "snake_case")]
enum Line<'a> {
    Evaluation(&'a CommittedEvaluation),
    Generation(&'a GenerationSummary),
    Status(&'a RunStatus),
}

/// How often the history is asked for anyway, in case the last messages were missed.
const POLL: Duration = Duration::from_secs(1);

struct View {
    json: bool,
    bar: ProgressBar,
    next_seq: u64,
    generations_seen: HashSet<(u32, String)>,
    /// Summaries whose completing evaluation has not been shown yet.
    pending: Vec<GenerationSummary>,
}

impl View {
    fn new(json: bool) -> Self {
        let bar = if json { ProgressBar::hidden() } else { ProgressBar::new(0) };
        bar.set_style(
            ProgressStyle::with_template("{bar:30} {pos}/{len} evaluations, {elapsed} {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        Self { json, bar, next_seq: 1, generations_seen: HashSet::new(), pending: Vec::new() }
    }

    fn line(&self, text: String) {
        if self.bar.is_hidden() { println!("{text}") } else { self.bar.println(text) }
    }

    /// A remark that is not part of the run's data: never on standard output in JSON mode.
    fn note(&self, text: String) {
        if self.json { eprintln!("{text}") } else { self.line(text) }
    }

    fn evaluation(&mut self, e: &CommittedEvaluation) {
        if e.seq != self.next_seq {
            return;
        }
        self.next_seq += 1;
        if self.json {
            print_json(&Line::Evaluation(e));
        } else {
            self.evaluation_line(e);
        }
        let next = self.next_seq;
        let (due, later): (Vec<_>, Vec<_>) = self.pending.drain(..).partition(|s| s.completed_at_seq < next);
        self.pending = later;
        for summary in &due {
            self.generation(summary);
        }
    }

    fn evaluation_line(&self, e: &CommittedEvaluation) {
        let o = &e.outcome;
        let backward = o.backward.map(|b| format!("{:7.1}", b.fitness)).unwrap_or_else(|| "      -".into());
        let aborted = o.aborted.as_ref().map(|a| format!("  aborted: {}", a.reason)).unwrap_or_default();
        self.line(format!(
            "gen {:>3}  {:<16} forward {:7.1}  backward {backward}  combined {:7.1}  {:5.1} s  {}{aborted}",
            e.generation, e.job_id, o.forward.fitness, o.combined, o.wall_s, e.worker
        ));
        self.bar.inc(1);
    }

    fn generation(&mut self, s: &GenerationSummary) {
        if s.completed_at_seq >= self.next_seq {
            if !self.pending.contains(s) {
                self.pending.push(s.clone());
            }
            return;
        }
        if !self.generations_seen.insert((s.generation, s.population.clone())) {
            return;
        }
        if self.json {
            print_json(&Line::Generation(s));
            return;
        }
        self.line(format!(
            "generation {} of the {} population done: best {:.1} (individual {}), mean {:.1}",
            s.generation, s.population, s.best_fitness, s.best_id, s.mean_fitness
        ));
    }

    fn status(&self, status: &RunStatus) {
        self.bar.set_length(status.expected_evaluations);
        let best: Vec<String> = status.best.iter().map(|(name, f)| format!("{name} {f:.1}")).collect();
        self.bar.set_message(format!(
            "generation {}/{}, best: {}",
            status.generation + 1,
            status.generations,
            if best.is_empty() { "-".into() } else { best.join(", ") }
        ));
    }

    fn history(&mut self, history: &History) {
        for e in &history.evaluations {
            self.evaluation(e);
        }
        for s in &history.generations {
            self.generation(s);
        }
        self.status(&history.status);
    }

    /// Whether everything of a finished run has been shown.
    fn complete(&self, status: &RunStatus) -> bool {
        status.state == RunState::Finished
            && self.next_seq > status.evaluations
            && self.pending.is_empty()
            && self.generations_seen.len() as u64 >= status.summaries
    }
}

fn print_json(line: &Line) {
    if let Ok(text) = serde_json::to_string(line) {
        println!("{text}");
    }
}

async fn fetch_history(session: &Session, run: &RunId, from: u64) -> Option<History> {
    let replies = session.get(keys::run_history_from(run, from)).timeout(Duration::from_secs(5)).await.ok()?;
    let reply = replies.recv_async().await.ok()?;
    let sample = reply.result().ok()?;
    serde_json::from_slice(&sample.payload().to_bytes()).ok()
}

/// Follows `run` until it is finished and everything is shown; returns the final status.
/// `ended` may give the run's whole history another way once the run is over (a farm reads
/// its own store when its coordinator has exited), for a watcher that was cut off from the
/// coordinator when the run ended.
pub async fn follow(
    session: &Session,
    run: &RunId,
    json: bool,
    ended: impl std::future::Future<Output = History>,
) -> anyhow::Result<RunStatus> {
    let subscribe = |key: String| async move {
        session.declare_subscriber(key.clone()).await.map_err(|e| anyhow::anyhow!("cannot subscribe to {key}: {e}"))
    };
    let evaluations = subscribe(keys::run_evaluations(run)).await?;
    let generations = subscribe(keys::run_generations(run)).await?;
    let statuses = subscribe(keys::run_status(run)).await?;
    let mut view = View::new(json);
    let mut poll = tokio::time::interval(POLL);
    let mut last_status: Option<RunStatus> = None;
    let mut waiting_said = false;
    tokio::pin!(ended);
    let mut ended_seen = false;
    loop {
        tokio::select! {
            history = &mut ended, if !ended_seen => {
                ended_seen = true;
                view.history(&history);
                last_status = Some(history.status);
            }
            Ok(sample) = evaluations.recv_async() => {
                let Ok(e) = serde_json::from_slice::<CommittedEvaluation>(&sample.payload().to_bytes()) else { continue };
                if e.seq > view.next_seq {
                    // Something was missed: the store has it.
                    if let Some(history) = fetch_history(session, run, view.next_seq).await {
                        view.history(&history);
                    }
                }
                view.evaluation(&e);
            }
            Ok(sample) = generations.recv_async() => {
                if let Ok(s) = serde_json::from_slice::<GenerationSummary>(&sample.payload().to_bytes()) {
                    view.generation(&s);
                }
            }
            Ok(sample) = statuses.recv_async() => {
                if let Ok(status) = serde_json::from_slice::<RunStatus>(&sample.payload().to_bytes()) {
                    view.status(&status);
                    last_status = Some(status);
                }
            }
            _ = poll.tick() => {
                match fetch_history(session, run, view.next_seq).await {
                    Some(history) => {
                        view.history(&history);
                        last_status = Some(history.status);
                    }
                    None if !waiting_said => {
                        view.note(format!("waiting for the coordinator of run {run}"));
                        waiting_said = true;
                    }
                    None => {}
                }
            }
        }
        if let Some(status) = last_status.as_ref().filter(|s| view.complete(s)) {
            view.bar.finish_and_clear();
            if json {
                print_json(&Line::Status(status));
            }
            return Ok(status.clone());
        }
    }
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    let session = args.connect.open().await.context("cannot reach the farm")?;
    let status = tokio::select! {
        status = follow(&session, &args.run, args.json, std::future::pending()) => Some(status?),
        () = crate::robot_sim::wait_for_stop_signal() => None,
    };
    if let (Some(status), false) = (status, args.json) {
        let best: Vec<String> = status.best.iter().map(|(name, f)| format!("{name} {f:.1}")).collect();
        println!("run {} finished: {} evaluations; best {}", status.run, status.evaluations, best.join(", "));
    }
    let _ = tokio::time::timeout(Duration::from_secs(3), session.close()).await;
    Ok(())
}
