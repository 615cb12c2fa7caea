//! A run on the terminal, live: every committed evaluation, each generation's summary, a
//! progress bar and the best fitness so far, or the same as JSON lines (the follower gets them
//! in order, each once).

use gaitfarm_coordinator::evolution::follower::{self as run_follower, RunView};
use gaitfarm_coordinator::evolution::run::RunHistory;
use gaitfarm_protocol::RunId;
use gaitfarm_protocol::run_stream::{CommittedEvaluation, GenerationSummary, RunStatus};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use zenoh::Session;

/// What `--json` prints, one per line.
#[derive(Serialize)]
#[serde(rename_all = "snake_case")]
enum Line<'a> {
    Evaluation(&'a CommittedEvaluation),
    Generation(&'a GenerationSummary),
    Status(&'a RunStatus),
}

/// The terminal's view of a run: a line per evaluation and generation, a progress bar.
struct View {
    json: bool,
    bar: ProgressBar,
}

impl View {
    fn new(json: bool) -> Self {
        let bar = if json { ProgressBar::hidden() } else { ProgressBar::new(0) };
        bar.set_style(
            ProgressStyle::with_template("{bar:30} {pos}/{len} evaluations, {elapsed} {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        Self { json, bar }
    }

    fn line(&self, text: String) {
        if self.bar.is_hidden() { println!("{text}") } else { self.bar.println(text) }
    }
}

impl RunView for View {
    fn evaluation(&mut self, e: &CommittedEvaluation) {
        if self.json {
            print_json(&Line::Evaluation(e));
            return;
        }
        let o = &e.outcome;
        let backward = o.backward.map(|b| format!("{:7.1}", b.fitness)).unwrap_or_else(|| "      -".into());
        let aborted = o.aborted.as_ref().map(|a| format!("  aborted: {}", a.reason)).unwrap_or_default();
        // A robust run's robot differs job by job; the nominal one goes unsaid.
        let body = e.job.as_ref().map(|j| j.body).filter(|b| !b.is_nominal()).map(|b| format!("  robot: {b}"));
        self.line(format!(
            "gen {:>3}  {:<16} forward {:7.1}  backward {backward}  combined {:7.1}  {:5.1} s  {}{aborted}{}",
            e.generation,
            e.job_id,
            o.forward.fitness,
            o.combined,
            o.wall_s,
            e.worker,
            body.unwrap_or_default()
        ));
        self.bar.inc(1);
    }

    fn generation(&mut self, s: &GenerationSummary) {
        if self.json {
            print_json(&Line::Generation(s));
            return;
        }
        self.line(format!(
            "generation {} of the {} population done: best {:.1} (individual {}), mean {:.1}",
            s.generation, s.population, s.best_fitness, s.best_id, s.mean_fitness
        ));
    }

    fn status(&mut self, status: &RunStatus) {
        self.bar.set_length(status.expected_evaluations);
        let best: Vec<String> = status.best.iter().map(|(name, f)| format!("{name} {f:.1}")).collect();
        let paused = status.paused.as_ref().map(|reason| format!("; PAUSED: {reason}")).unwrap_or_default();
        // What a learning optimizer is at: "; cmaes forward sigma 0.028, backward sigma 0.031".
        let optimizer = status
            .optimizer
            .as_ref()
            .filter(|o| !o.state.is_empty())
            .map(|o| {
                let values: Vec<String> =
                    o.state.iter().map(|v| format!("{} {} {:.3}", v.population, v.name, v.value)).collect();
                format!("; {} {}", o.method, values.join(", "))
            })
            .unwrap_or_default();
        self.bar.set_message(format!(
            "generation {}/{}, best: {}{optimizer}{paused}",
            status.generation + 1,
            status.generations,
            if best.is_empty() { "-".into() } else { best.join(", ") }
        ));
    }

    /// A remark that is not part of the run's data: never on standard output in JSON mode.
    fn waiting(&mut self, run: &RunId) {
        let text = format!("waiting for the coordinator of run {run}");
        if self.json { eprintln!("{text}") } else { self.line(text) }
    }
}

fn print_json(line: &Line) {
    if let Ok(text) = serde_json::to_string(line) {
        println!("{text}");
    }
}

/// Follows `run` on the terminal until it is finished and everything is shown; returns the
/// final status. `ended` is as for [`run_follower::follow`].
pub async fn follow(
    session: &Session,
    run: &RunId,
    json: bool,
    ended: impl std::future::Future<Output = RunHistory>,
) -> anyhow::Result<RunStatus> {
    let (view, status) = run_follower::follow(session, run, View::new(json), ended).await?;
    view.bar.finish_and_clear();
    if json {
        print_json(&Line::Status(&status));
    }
    Ok(status)
}

/// Says that a farm was interrupted and how to continue it (`resume`, a command line), on
/// standard output, or in JSON mode as a JSON line under `kind` with the text on standard
/// error: standard output carries only JSON lines then.
pub fn say_interrupted(kind: &str, json: bool, dir: &std::path::Path, resume: &str) {
    let line = format!("interrupted: stopping the {kind}; continue with {resume}");
    if json {
        println!("{}", serde_json::json!({ kind: { "interrupted": true, "resume": dir.display().to_string() } }));
        eprintln!("{line}");
    } else {
        println!("{line}");
    }
}

/// Keeps serving `dashboard` after the farm's work, until it stops or `stop` completes.
pub async fn keep_serving(
    dashboard: Option<gaitfarm_dashboard::Dashboard>,
    stop: impl std::future::Future<Output = ()>,
) {
    if let Some(dashboard) = dashboard {
        println!("the dashboard stays at http://{}/ until interrupted (Ctrl-C)", dashboard.address);
        tokio::select! {
            _ = dashboard.served => {}
            () = stop => {}
        }
    }
}

/// Says where the dashboard is: on standard error in JSON mode, which keeps standard output
/// for the JSON lines.
pub fn say_dashboard(json: bool, dashboard: &gaitfarm_dashboard::Dashboard) {
    let line = format!("dashboard at http://{}/", dashboard.address);
    if json { eprintln!("{line}") } else { println!("{line}") }
}
