//! What a coordinator publishes about its run, as JSON so that any zenoh client in any language
//! can read it. The keys are in [`crate::keys`]; `docs/streams.md` documents the schema.

use crate::evaluation::{Job, Outcome};
use serde::{Deserialize, Serialize};

/// One evaluation, as committed to the run store, on `keys::run_evaluations`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommittedEvaluation {
    /// 1, 2, 3, ... in commit order: a subscriber that sees a gap fetches the history.
    pub seq: u64,
    pub job_id: String,
    pub generation: u32,
    /// With a single population both ids name the same individual.
    pub forward_id: u64,
    pub backward_id: u64,
    pub worker: String,
    /// How many times the job was leased before this result came in.
    pub attempts: u32,
    pub outcome: Outcome,
    /// The job as it was run: runs are deterministic, so anyone can run it again and see
    /// exactly this evaluation (the dashboard's replay). `None` in stores older than schema 4.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub job: Option<Job>,
}

/// One population's state once a generation is fully evaluated, on `keys::run_generations`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GenerationSummary {
    pub generation: u32,
    /// `forward`, `backward` or `single`.
    pub population: String,
    pub best_id: u64,
    pub best_fitness: f64,
    pub mean_fitness: f64,
    /// (id, fitness) of every member, best first.
    pub ranked: Vec<(u64, f64)>,
    /// The sequence number of the evaluation that completed the generation: a watcher shows
    /// the summary after that evaluation.
    pub completed_at_seq: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunState {
    Running,
    Finished,
}

/// The run as a whole, on `keys::run_status` whenever it changes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunStatus {
    pub run: String,
    pub state: RunState,
    /// The generation being evaluated (the last one once finished).
    pub generation: u32,
    pub generations: u32,
    /// Jobs of the current generation committed so far, and how many it has.
    pub generation_done: u32,
    pub generation_jobs: u32,
    /// Evaluations committed in the whole run, and how many the run will make.
    pub evaluations: u64,
    pub expected_evaluations: u64,
    /// Generation summaries published so far (one per population and completed generation).
    pub summaries: u64,
    /// The best fitness so far per population name.
    pub best: Vec<(String, f64)>,
    /// What this coordinator turned away since it started.
    #[serde(default)]
    pub rejected: Rejections,
    /// The jobs leased right now and to whom, in job order: what each worker is doing.
    #[serde(default)]
    pub leased: Vec<Leased>,
    /// Why the run is paused (its store cannot write), while it is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub paused: Option<String>,
    /// The optimizer that evolves the run and what it is at; absent from coordinators that
    /// knew only the GA.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub optimizer: Option<OptimizerStatus>,
}

/// A run's optimizer, as people watch it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OptimizerStatus {
    /// `ga`, `cmaes`, `policy-gradient` or `hill-climber`.
    pub method: String,
    /// What changes as it learns, per population: CMA-ES's and the hill climber's `sigma`,
    /// the policy gradient's `eta` and `last_step` (shares of the genes' ranges).
    pub state: Vec<OptimizerValue>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OptimizerValue {
    pub population: String,
    pub name: String,
    pub value: f64,
}

/// One open job in a worker's hands.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Leased {
    pub job_id: String,
    pub worker: String,
}

/// Requests a coordinator turned away since it started (not kept across restarts): each one
/// is also a warning in its log.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rejections {
    /// Lease and result requests that did not decode: garbage, cut short, too large, or of
    /// another protocol version.
    pub malformed: u64,
    /// Results that decoded but were refused: from a worker that holds no lease on the job,
    /// for a job not of this generation, or holding a NaN.
    pub refused_results: u64,
    /// Lease and result requests whose worker is not the one their key names (a session
    /// acting under another worker's name).
    #[serde(default)]
    pub impostors: u64,
}

/// A campaign as a whole, on `keys::campaign_status` whenever any of its runs changes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignStatus {
    pub campaign: String,
    /// Every run of the campaign, in the campaign's order.
    pub runs: Vec<CampaignRun>,
    /// Campaign lease requests turned away since the coordinator started.
    pub rejected: Rejections,
}

/// One run of a campaign: its share of the workers and its own status.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignRun {
    /// Its share of the campaign's workers against the others' (1 unless the campaign says).
    pub weight: f64,
    /// Jobs handed to workers that asked the campaign, since the coordinator started.
    pub campaign_leases: u64,
    pub status: RunStatus,
}

/// The answer of `keys::run_history`: everything committed from a sequence number on. `Config`
/// is the run's configuration as the coordinator defines it (its `RunConfig`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct History<Config> {
    pub status: RunStatus,
    pub evaluations: Vec<CommittedEvaluation>,
    pub generations: Vec<GenerationSummary>,
    /// The run's configuration: what a replay scores with.
    #[serde(default = "Option::default", skip_serializing_if = "Option::is_none")]
    pub config: Option<Config>,
}
