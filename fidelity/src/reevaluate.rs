//! `gaitfarm bench reevaluate RUN_DIR...`: the evolution's result without the winner's curse.
//! A run's best individual is the largest of many noisy evaluations, so the evaluation that
//! selected it overstates it. Here the known gait and each run's best forward and backward sets
//! race the course again on fresh sensor seeds (none the run used), and run straight at their
//! top speed; the tables give the mean and spread per run and the median over the runs.

use super::top_speeds::measure_motion;
use anyhow::Context;
use gaitfarm_coordinator::evolution::generation::Origin;
use gaitfarm_protocol::evaluation::{Job, Terms};
use gaitfarm_protocol::walk::MAX_LINEAR_SPEED_MM_S;
use gaitfarm_protocol::{GaitParams, WalkRequest};
use gaitfarm_report::run_data::RunData;
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::in_process::evaluate_here;
use rayon::prelude::*;
use std::collections::HashSet;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Finished runs' directories (each with its run.sqlite)
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Fresh sensor seeds per set
    #[arg(long, default_value_t = 5)]
    pub seeds: usize,
}

/// The first seed tried as fresh; seeds a run used are skipped.
const FIRST_FRESH_SEED: u64 = 1_000_000_001;

/// One set's part raced on the fresh seeds: each term's mean and standard deviation.
struct Raced {
    mean: Terms,
    spread: Terms,
    top_mm_s: f64,
}

/// A run's three sets raced again.
struct RunResult {
    name: String,
    known_forward: Raced,
    known_backward: Raced,
    best_forward: Raced,
    best_backward: Raced,
}

fn fresh_seeds(data: &RunData, count: usize) -> Vec<u64> {
    let used: HashSet<u64> = data.evaluations.iter().filter_map(|e| e.job.as_ref()).map(|job| job.seed).collect();
    (FIRST_FRESH_SEED..).filter(|seed| !used.contains(seed)).take(count).collect()
}

fn gait_of(data: &RunData, population: &str, id: u64) -> anyhow::Result<GaitParams> {
    data.individuals
        .get(&(population.to_owned(), id))
        .map(|(gait, _)| *gait)
        .with_context(|| format!("individual {id} of {population} is not in the store"))
}

fn known_gait_of(data: &RunData, population: &str) -> anyhow::Result<GaitParams> {
    data.individuals
        .iter()
        .find(|((p, _), (_, origin))| p == population && *origin == Origin::Known)
        .map(|(_, (gait, _))| *gait)
        .with_context(|| format!("the run's {population} population has no known individual"))
}

/// Mean and (population) standard deviation of every term over `terms`.
pub(super) fn statistics(terms: &[Terms]) -> (Terms, Terms) {
    let n = terms.len().max(1) as f64;
    let each = |f: fn(&Terms) -> f64| {
        let mean = terms.iter().map(f).sum::<f64>() / n;
        let variance = terms.iter().map(|t| (f(t) - mean).powi(2)).sum::<f64>() / n;
        (mean, variance.sqrt())
    };
    let [x, y, p, z, b, f, s] = [
        each(|t| t.xdot_mm_s),
        each(|t| t.dy_mm),
        each(|t| t.dphi_rad),
        each(|t| t.zddot),
        each(|t| t.p_blind),
        each(|t| t.fitness),
        each(|t| t.seconds),
    ];
    let make = |pick: fn((f64, f64)) -> f64| Terms {
        xdot_mm_s: pick(x),
        dy_mm: pick(y),
        dphi_rad: pick(p),
        zddot: pick(z),
        p_blind: pick(b),
        fitness: pick(f),
        frames: 0,
        seconds: pick(s),
    };
    (make(|v| v.0), make(|v| v.1))
}

/// Races `forward` and `backward` (one job per seed, side by side) and returns each part's
/// statistics.
fn race(data: &RunData, forward: GaitParams, backward: GaitParams, seeds: &[u64]) -> anyhow::Result<[Raced; 2]> {
    let outcomes = seeds
        .par_iter()
        .map(|&seed| {
            let job = Job {
                forward_gait: forward,
                backward_gait: backward,
                seed,
                surface: data.config.surface,
                always_run_backward: true,
                body: gaitfarm_protocol::body::BodyVariant::NOMINAL,
            };
            evaluate_here(&job, SolverSettings::PRODUCTION, &data.config.scoring)
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let forward_terms: Vec<Terms> = outcomes.iter().map(|o| o.forward).collect();
    let backward_terms: Vec<Terms> = outcomes.iter().filter_map(|o| o.backward).collect();
    let top = |gait: GaitParams, sign: f64| -> anyhow::Result<f64> {
        let request = WalkRequest { forward_mm_s: sign * MAX_LINEAR_SPEED_MM_S, ..WalkRequest::STAND };
        let motion = measure_motion(gait, SolverSettings::PRODUCTION, request, 2.0, 3.0)?;
        Ok(if motion.fell { 0.0 } else { sign * motion.forward_mm_s })
    };
    let (top_forward, top_backward) = rayon::join(|| top(forward, 1.0), || top(backward, -1.0));
    let (fm, fs) = statistics(&forward_terms);
    let (bm, bs) = statistics(&backward_terms);
    Ok([
        Raced { mean: fm, spread: fs, top_mm_s: top_forward? },
        Raced { mean: bm, spread: bs, top_mm_s: top_backward? },
    ])
}

/// The population the backward part's sets come from: its own, or the single one.
fn backward_population(data: &RunData) -> &'static str {
    if data.populations().contains(&"backward") { "backward" } else { "forward" }
}

/// A finished run's best forward and backward sets.
pub(super) fn best_sets(dir: &std::path::Path, data: &RunData) -> anyhow::Result<(GaitParams, GaitParams)> {
    let best = |population: &str| -> anyhow::Result<GaitParams> {
        let (summary, _) =
            data.best(population).with_context(|| format!("{}: no finished generation", dir.display()))?;
        gait_of(data, population, summary.best_id)
    };
    Ok((best("forward")?, best(backward_population(data))?))
}

/// A run's name in the tables: its directory's.
pub(super) fn run_name(dir: &std::path::Path) -> String {
    dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| dir.display().to_string())
}

fn reevaluate(dir: &std::path::Path, seeds: usize) -> anyhow::Result<(RunResult, Vec<u64>)> {
    let data = RunData::load(&dir.join(gaitfarm_coordinator::evolution::run_dir::STORE_FILE))?;
    let fresh = fresh_seeds(&data, seeds);
    let known_backward = known_gait_of(&data, backward_population(&data))?;
    let known_forward = known_gait_of(&data, "forward")?;
    let (forward, backward) = best_sets(dir, &data)?;
    let (known, best) =
        rayon::join(|| race(&data, known_forward, known_backward, &fresh), || race(&data, forward, backward, &fresh));
    let ([known_forward, known_backward], [best_forward, best_backward]) = (known?, best?);
    Ok((RunResult { name: run_name(dir), known_forward, known_backward, best_forward, best_backward }, fresh))
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    super::median::median(&values)
}

fn row(run: &str, set: &str, raced: &Raced) -> String {
    let (m, s) = (&raced.mean, &raced.spread);
    format!(
        "| {run} | {set} | {:.0} ± {:.0} | {:.1} ± {:.1} | {:.3} ± {:.3} | {:.2e} | {:.3} | {:.1} ± {:.1} | {:.0} |",
        m.xdot_mm_s,
        s.xdot_mm_s,
        m.dy_mm,
        s.dy_mm,
        m.dphi_rad,
        s.dphi_rad,
        m.zddot,
        m.p_blind,
        m.fitness,
        s.fitness,
        raced.top_mm_s
    )
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(args.seeds > 0, "--seeds must be at least 1");
    let mut results = Vec::new();
    for dir in &args.runs {
        let (result, seeds) = reevaluate(dir, args.seeds).with_context(|| format!("{}", dir.display()))?;
        eprintln!("{}: raced again on seeds {seeds:?}", dir.display());
        results.push(result);
    }
    println!(
        "Each set raced again on {} fresh sensor seeds: mean ± standard deviation; top: straight at its top speed (mm/s)\n",
        args.seeds
    );
    println!("| run | set | xdot mm/s | dy mm | dphi rad | zddot | p_blind | F | top |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for r in &results {
        println!("{}", row(&r.name, "known, forward part", &r.known_forward));
        println!("{}", row(&r.name, "best forward", &r.best_forward));
        println!("{}", row(&r.name, "known, backward part", &r.known_backward));
        println!("{}", row(&r.name, "best backward", &r.best_backward));
    }
    let ratio = |f: fn(&RunResult) -> f64| median(results.iter().map(f).collect());
    let xdot = ratio(|r| r.best_forward.mean.xdot_mm_s / r.known_forward.mean.xdot_mm_s);
    let dy = ratio(|r| r.best_forward.mean.dy_mm / r.known_forward.mean.dy_mm);
    let dphi = ratio(|r| r.best_forward.mean.dphi_rad / r.known_forward.mean.dphi_rad);
    let top = median(results.iter().map(|r| r.best_forward.top_mm_s).collect());
    let backward_xdot = ratio(|r| r.best_backward.mean.xdot_mm_s / r.known_backward.mean.xdot_mm_s);
    println!(
        "\nMedian over the runs, best forward against the known gait: xdot {xdot:.2}x, dy {dy:.2}x, dphi {dphi:.2}x; the best forward sets' straight top speed {top:.0} mm/s; best backward xdot {backward_xdot:.2}x"
    );
    Ok(())
}
