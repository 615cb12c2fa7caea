//! `gaitfarm bench chaos`: an hour of random faults, and the hosts it strikes them on.
//!
//! A farm over three hosts (network namespaces: the router and the coordinator on one, a
//! robot-sim and a worker on each of the others) evolves a run while a seeded schedule kills
//! and freezes any of its processes, cuts the worker hosts' links, and slows them and makes
//! them lose packets. The same run is first
//! evolved over the same hosts undisturbed; the two must end with the same populations and
//! the same outcome of every evaluation, each stored once. With `--campaign FILE` the farm
//! works on a whole campaign instead, and every run of it (and the race of its best sets) must
//! end as undisturbed. Needs root.

pub mod farm;
pub mod hosts;
pub mod relay;
pub mod schedule;

use anyhow::{Context, bail};
use farm::{HostsFarm, Struck, Undo, Work};
use gaitfarm_coordinator::campaign::campaign_dir::create;
use gaitfarm_coordinator::campaign::plan::{CampaignFile, CampaignPlan};
use gaitfarm_coordinator::campaign::reevaluation::{REEVALUATION_STORE, Reevaluation};
use gaitfarm_coordinator::evolution::store::Store;
use schedule::{Fault, Kind};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Minutes of faults; a run that is still going then ends undisturbed
    #[arg(long, default_value_t = 60.0)]
    pub minutes: f64,
    /// Generations of the run, the first included (the paper's run has 10)
    #[arg(long, default_value_t = 40)]
    pub generations: u32,
    /// Seed of the run
    #[arg(long, default_value_t = 23)]
    pub seed: u64,
    /// Seed of the fault schedule
    #[arg(long, default_value_t = 1)]
    pub schedule_seed: u64,
    /// Mean seconds from one fault to the next (each gap is 0.5 to 1.5 times it)
    #[arg(long, default_value_t = 10.0)]
    pub mean_gap_s: f64,
    /// Directory of both runs (`undisturbed/`, `chaos/`: store, logs), the faults done
    /// (`chaos/faults.jsonl`) and the summary (`chaos.json`) [default: a new one in /tmp]
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// Strike a whole campaign instead of one run (--seed and --generations then are the
    /// campaign's own)
    #[arg(long, value_name = "FILE")]
    pub campaign: Option<PathBuf>,
    /// Print the summary as one JSON line
    #[arg(long)]
    pub json: bool,
}

/// How long a run may go on after its faults before it is taken to be stuck.
const STUCK_AFTER: Duration = Duration::from_secs(30 * 60);
const TICK: Duration = Duration::from_millis(100);

#[derive(Debug, Default, Serialize)]
struct KindSummary {
    /// Faults done.
    done: u32,
    /// Faults drawn whose process was not there to strike (restarting, or done).
    missed: u32,
    /// Seconds the faults lasted, all together.
    seconds: f64,
}

#[derive(Debug, Default, Serialize)]
pub struct Summary {
    seed: u64,
    schedule_seed: u64,
    generations: u32,
    minutes_of_faults: f64,
    faults: BTreeMap<Kind, KindSummary>,
    restarts: BTreeMap<String, u32>,
    undisturbed_wall_s: f64,
    chaos_wall_s: f64,
    /// Evaluations the undisturbed run stored (each job once).
    evaluations: usize,
    /// Jobs of the undisturbed run the chaos run did not store.
    lost: usize,
    /// Jobs stored more than once (rows less distinct jobs).
    doubled: usize,
    /// Jobs whose outcome differs from the undisturbed run's, and jobs it did not have.
    differing: usize,
    populations_identical: bool,
    /// A campaign's races of its best sets, and whether they are the undisturbed campaign's.
    races: usize,
    races_identical: bool,
    /// Leases beyond each job's first, as the coordinator that committed it counted them
    /// (a restarted coordinator counts from its restart).
    leased_again: u64,
    identical: bool,
}

const MAX_MINUTES: f64 = 7.0 * 24.0 * 60.0;

pub async fn run(args: Args) -> anyhow::Result<()> {
    // A week of faults at most: beyond it a duration overflows, and no run needs it.
    if !(args.minutes > 0.0 && args.minutes <= MAX_MINUTES && args.mean_gap_s > 0.0 && args.mean_gap_s.is_finite()) {
        bail!(
            "--minutes must be a number of minutes from 0 to {MAX_MINUTES} (a week), and --mean-gap-s a positive number of seconds"
        );
    }
    let plan = match &args.campaign {
        Some(file) => {
            let campaign: CampaignFile = gaitfarm_cli::input_file::read_json(file, "a campaign", "")?;
            Some(gaitfarm_cli::input_file::check(file, campaign.plan(file))?)
        }
        None => None,
    };
    if let Some(why) = hosts::cannot_build() {
        bail!("the chaos run builds its hosts as network namespaces, and {why}; run it as root on Linux");
    }
    let dir = match &args.dir {
        Some(dir) => dir.clone(),
        None => tempfile::Builder::new().prefix("gaitfarm-chaos-").tempdir()?.keep(),
    };
    for part in ["undisturbed", "chaos"] {
        let part = dir.join(part);
        if part.exists() {
            bail!("{} exists: give the chaos run a new --dir", part.display());
        }
    }
    let length = Duration::from_secs_f64(args.minutes * 60.0);
    let faults = schedule::draw(args.schedule_seed, length, Duration::from_secs_f64(args.mean_gap_s));
    eprintln!("chaos: {} faults over {} min; runs in {}", faults.len(), args.minutes, dir.display());

    let (undisturbed_wall, _, _) = {
        eprintln!("chaos: the undisturbed run");
        evolve(&dir.join("undisturbed"), &args, plan.as_ref(), &[]).await?
    };
    eprintln!("chaos: undisturbed in {:.1} s; now the run with faults", undisturbed_wall.as_secs_f64());
    let (chaos_wall, done, restarts) = evolve(&dir.join("chaos"), &args, plan.as_ref(), &faults).await?;

    let expected = stored(&dir.join("undisturbed"), plan.as_ref())?;
    let got = stored(&dir.join("chaos"), plan.as_ref())?;
    let mut summary = compare(&expected, &got);
    summary.seed = args.seed;
    summary.schedule_seed = args.schedule_seed;
    summary.generations = args.generations;
    summary.minutes_of_faults = args.minutes;
    summary.restarts = restarts;
    summary.undisturbed_wall_s = undisturbed_wall.as_secs_f64();
    summary.chaos_wall_s = chaos_wall.as_secs_f64();
    for fault in &faults {
        let kind = summary.faults.entry(fault.kind).or_default();
        match done.get(&fault.at) {
            Some(lasted) => {
                kind.done += 1;
                kind.seconds += lasted.as_secs_f64();
            }
            None if fault.at < chaos_wall => kind.missed += 1,
            // Drawn for after the run had ended.
            None => {}
        }
    }
    let text = serde_json::to_string(&summary)?;
    std::fs::write(dir.join("chaos.json"), format!("{text}\n"))?;
    if args.json {
        println!("{text}");
    } else {
        print_summary(&summary);
    }
    if !summary.identical {
        bail!("the run with faults ended unlike the undisturbed one (see {})", dir.join("chaos.json").display());
    }
    Ok(())
}

/// Evolves the run in `dir` over new hosts with `faults` done to it; returns its wall time,
/// how long each fault done lasted (by its start) and the restarts of each process.
async fn evolve(
    dir: &Path,
    args: &Args,
    plan: Option<&CampaignPlan>,
    faults: &[Fault],
) -> anyhow::Result<(Duration, BTreeMap<Duration, Duration>, BTreeMap<String, u32>)> {
    std::fs::create_dir_all(dir)?;
    let work = match plan {
        Some(plan) => {
            create(&dir.join("campaign"), plan)?;
            Work::Campaign { dir: dir.join("campaign"), campaign: plan.campaign.clone() }
        }
        None => Work::Run { seed: args.seed, generations: args.generations },
    };
    let mut farm = HostsFarm::start(dir, &work)?;
    let mut log = std::fs::File::create(dir.join("faults.jsonl"))?;
    let started = Instant::now();
    let mut next = faults.iter().peekable();
    let mut undos: Vec<(Instant, Duration, Undo)> = Vec::new();
    let mut done = BTreeMap::new();
    let last_fault = faults.last().map_or(Duration::ZERO, |f| f.at + f.lasts);
    let mut next_progress = Duration::from_secs(60);
    let outcome = loop {
        let now = started.elapsed();
        if let Err(error) = farm.check() {
            break Err(error);
        }
        if farm.is_finished() {
            break Ok(now);
        }
        if now > last_fault + STUCK_AFTER {
            break Err(anyhow::anyhow!("the run did not finish within {STUCK_AFTER:?} of its last fault"));
        }
        let mut failed = None;
        while let Some(fault) = next.next_if(|f| f.at <= now) {
            match farm.strike(fault) {
                Ok(struck) => {
                    use std::io::Write;
                    let done_now = matches!(struck, Struck::Done(_));
                    writeln!(log, "{}", serde_json::json!({ "fault": fault, "done": done_now }))?;
                    eprintln!("chaos: {:7.1} s  {fault}{}", now.as_secs_f64(), if done_now { "" } else { ": missed" });
                    match struck {
                        Struck::Done(Some(undo)) => undos.push((Instant::now() + fault.lasts, fault.at, undo)),
                        Struck::Done(None) => {
                            done.insert(fault.at, Duration::ZERO);
                        }
                        Struck::Missed => {}
                    }
                }
                Err(error) => {
                    failed = Some(error.context(format!("cannot do the fault {fault:?}")));
                    break;
                }
            }
        }
        let due: Vec<usize> = (0..undos.len()).filter(|&i| undos[i].0 <= Instant::now()).collect();
        for i in due.into_iter().rev() {
            let (_, at, undo) = undos.remove(i);
            if let Err(error) = farm.undo(&undo) {
                failed = Some(error.context(format!("cannot undo {undo:?}")));
            }
            done.insert(at, started.elapsed() - at);
        }
        if let Some(error) = failed {
            break Err(error);
        }
        if now >= next_progress {
            next_progress += Duration::from_secs(60);
            let evaluations: u64 = run_stores(dir, plan)
                .iter()
                .map(|(_, store)| Store::open(store).and_then(|s| s.evaluation_count()).unwrap_or(0))
                .sum();
            eprintln!("chaos: {:.0} min, {evaluations} evaluations stored", now.as_secs_f64() / 60.0);
        }
        tokio::time::sleep(TICK).await;
    };
    for (_, at, undo) in undos.drain(..) {
        let _ = farm.undo(&undo);
        done.insert(at, started.elapsed() - at);
    }
    let wall = outcome.with_context(|| format!("the run in {}", dir.display()))?;
    // The workers hear the run is over and exit; what is left is stopped with the farm.
    let deadline = Instant::now() + Duration::from_secs(20);
    while !farm.workers_done() && Instant::now() < deadline {
        let _ = farm.check();
        tokio::time::sleep(TICK).await;
    }
    Ok((wall, done, farm.restarts()))
}

/// The stores the farm keeps in `dir`: its run's, or every run's of the campaign, by name.
fn run_stores(dir: &Path, plan: Option<&CampaignPlan>) -> Vec<(String, PathBuf)> {
    match plan {
        None => vec![(String::new(), dir.join("run").join("run.sqlite"))],
        Some(plan) => plan
            .runs
            .iter()
            .map(|run| (run.name.clone(), dir.join("campaign").join(&run.name).join("run.sqlite")))
            .collect(),
    }
}

/// What the runs stored: their final populations, and every evaluation's outcome by run and
/// job; and a campaign's races of its best sets.
struct Stored {
    populations: BTreeMap<String, serde_json::Value>,
    /// Without the wall time, which differs between runs of the same seed.
    outcomes: BTreeMap<(String, String), serde_json::Value>,
    rows: usize,
    leased_again: u64,
    races: Vec<String>,
}

fn stored(dir: &Path, plan: Option<&CampaignPlan>) -> anyhow::Result<Stored> {
    let mut all =
        Stored { populations: BTreeMap::new(), outcomes: BTreeMap::new(), rows: 0, leased_again: 0, races: Vec::new() };
    for (name, path) in run_stores(dir, plan) {
        let store = Store::open(&path).with_context(|| format!("cannot open {}", path.display()))?;
        let state = store.database().meta("state")?.context("the store has no run state")?;
        let state: serde_json::Value = serde_json::from_str(&state)?;
        let evaluations = store.evaluations_from(0)?;
        all.rows += evaluations.len();
        all.leased_again += evaluations.iter().map(|e| u64::from(e.attempts.saturating_sub(1))).sum::<u64>();
        for mut evaluation in evaluations {
            evaluation.outcome.wall_s = 0.0;
            all.outcomes.insert((name.clone(), evaluation.job_id), serde_json::to_value(&evaluation.outcome)?);
        }
        all.populations.insert(name, state["populations"].clone());
    }
    let races = dir.join("campaign").join(REEVALUATION_STORE);
    if plan.is_some() {
        let mut results: Vec<String> = Reevaluation::results(&races)
            .with_context(|| format!("cannot read {}", races.display()))?
            .into_iter()
            .map(|mut r| {
                r.outcome.wall_s = 0.0;
                serde_json::to_string(&r).unwrap_or_default()
            })
            .collect();
        results.sort();
        all.races = results;
    }
    Ok(all)
}

fn compare(expected: &Stored, got: &Stored) -> Summary {
    let lost = expected.outcomes.keys().filter(|job| !got.outcomes.contains_key(*job)).count();
    let differing = got.outcomes.iter().filter(|(job, outcome)| expected.outcomes.get(*job) != Some(outcome)).count();
    let doubled = got.rows - got.outcomes.len();
    let populations_identical = expected.populations == got.populations;
    let races_identical = expected.races == got.races;
    Summary {
        evaluations: expected.outcomes.len(),
        lost,
        doubled,
        differing,
        populations_identical,
        races: got.races.len(),
        races_identical,
        leased_again: got.leased_again,
        identical: lost == 0
            && doubled == 0
            && differing == 0
            && populations_identical
            && races_identical
            && expected.rows == got.rows,
        ..Summary::default()
    }
}

fn print_summary(summary: &Summary) {
    println!(
        "chaos run {} (schedule {}), {} generations, {} min of faults",
        summary.seed, summary.schedule_seed, summary.generations, summary.minutes_of_faults
    );
    println!("{:>8} {:>6} {:>7} {:>10}", "fault", "done", "missed", "seconds");
    for (kind, k) in &summary.faults {
        let kind = serde_json::to_value(kind).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default();
        println!("{kind:>8} {:>6} {:>7} {:>10.1}", k.done, k.missed, k.seconds);
    }
    let restarts: Vec<String> = summary.restarts.iter().map(|(name, n)| format!("{name} {n}")).collect();
    println!("restarts: {}", if restarts.is_empty() { "none".into() } else { restarts.join(", ") });
    println!(
        "wall: undisturbed {:.1} s, with faults {:.1} s (+{:.0} %); leased again: {}",
        summary.undisturbed_wall_s,
        summary.chaos_wall_s,
        100.0 * (summary.chaos_wall_s / summary.undisturbed_wall_s - 1.0),
        summary.leased_again
    );
    println!(
        "evaluations: {} expected, {} lost, {} doubled, {} differing; populations identical: {}",
        summary.evaluations, summary.lost, summary.doubled, summary.differing, summary.populations_identical
    );
    if summary.races > 0 {
        println!("races of the campaign's best sets: {}, identical: {}", summary.races, summary.races_identical);
    }
    println!(
        "{}",
        if summary.identical { "identical to the undisturbed run" } else { "NOT identical to the undisturbed run" }
    );
}
