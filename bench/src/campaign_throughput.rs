//! `gaitfarm bench campaign FILE`: a whole campaign on one farm against the farm's ideal (twice
//! one core's in-process rate of the known gait, measured first) and, with `--alone`, against
//! the same runs made one after the other, a whole `gaitfarm farm` each, as the comparison of
//! the optimizers was made before there were campaigns (a shell script starting twenty farms). Each run of the campaign must be the run made alone
//! (`gaitfarm compare`). All children are this executable; frames are counted from the stores.
//! Beside the known gait's ideal, the same work's: a sample of the campaign's own evaluations
//! evaluated again in this process on one core (evolved gaits, aborted runs and resets cost
//! otherwise per frame than the known gait).

use super::proc_counters::TreeCpuWatch;
use anyhow::Context;
use gaitfarm_coordinator::campaign::campaign_dir::{RUN_CONFIG_FILE, read_plan};
use gaitfarm_coordinator::campaign::reevaluation::{REEVALUATION_STORE, Reevaluation};
use gaitfarm_coordinator::evolution::run_dir::STORE_FILE;
use gaitfarm_coordinator::evolution::same_run::StoredRun;
use gaitfarm_coordinator::evolution::store::Store;
use gaitfarm_farm::children::{ChildProcess, Log};
use gaitfarm_farm::farm::Simulation;
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::evaluation::{Settings, evaluate};
use gaitfarm_worker::in_process::InProcess;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The campaign file
    pub file: PathBuf,
    /// Where the campaign (and the runs made alone) are kept [default: a temporary directory]
    #[arg(long, value_name = "DIR")]
    pub dir: Option<PathBuf>,
    /// Workers of the campaign's farm and of each run's alone
    #[arg(long, default_value_t = 3)]
    pub workers: u16,
    /// Where the robots are simulated
    #[arg(long, value_enum, default_value_t = Simulation::Worker)]
    pub simulation: Simulation,
    /// Also make every run alone, one farm after the other, and compare
    #[arg(long)]
    pub alone: bool,
    /// In-process evaluations of the known gait that measure one core's rate
    #[arg(long, default_value_t = 4)]
    pub runs: u64,
    /// One in how many of the campaign's evaluations is evaluated again in process, one after
    /// the other, for the same work's rate on one core (its outcome must be the campaign's)
    #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u64).range(1..))]
    pub sample_every: u64,
}

/// Frames stored under the campaign's runs (and its races), and the span from the first job's
/// start to the last commit of the runs (the races apart).
struct Stored {
    frames: u64,
    race_frames: u64,
    evaluations: u64,
    span_s: f64,
}

fn stored(dir: &Path, names: &[String]) -> anyhow::Result<Stored> {
    let (mut frames, mut evaluations, mut first, mut last) = (0, 0, f64::INFINITY, f64::NEG_INFINITY);
    for name in names {
        let store = Store::open(&dir.join(name).join(STORE_FILE))?;
        let stored = store.evaluations_from(0)?;
        frames += stored.iter().map(|e| e.outcome.frames).sum::<u64>();
        evaluations += stored.len() as u64;
        if let Some((from, to)) = store.commit_times_s()? {
            let first_job_s = stored.iter().find(|e| e.seq == 1).map_or(0.0, |e| e.outcome.wall_s);
            first = first.min(from - first_job_s);
            last = last.max(to);
        }
    }
    let races = dir.join(REEVALUATION_STORE);
    let race_frames = match races.exists() {
        true => Reevaluation::results(&races)?.iter().map(|r| r.outcome.frames).sum(),
        false => 0,
    };
    Ok(Stored { frames, race_frames, evaluations, span_s: (last - first).max(0.0) })
}

/// Every `every`-th evaluation of the runs in `dir` (in commit order, run by run) evaluated
/// again in this process, one after the other: frames, seconds, evaluations. Fails if one ends
/// otherwise than on the farm.
async fn replay_sample(dir: &Path, names: &[String], every: u64) -> anyhow::Result<(u64, f64, usize)> {
    let mut jobs = Vec::new();
    for name in names {
        let store = Store::open(&dir.join(name).join(STORE_FILE))?;
        let config: gaitfarm_coordinator::evolution::config::RunConfig = serde_json::from_value(store.config()?)?;
        for evaluation in store.evaluations_from(0)?.into_iter().filter(|e| e.seq % every == 0) {
            let job = evaluation.job.context("an evaluation was stored without its job")?;
            jobs.push((job, evaluation.outcome, config.scoring.clone()));
        }
    }
    let mut robot = InProcess::new(SolverSettings::PRODUCTION);
    let (started, mut frames) = (Instant::now(), 0);
    for (job, on_the_farm, scoring) in &jobs {
        let outcome = evaluate(&mut robot, job, scoring, None).await?;
        anyhow::ensure!(
            outcome.frames == on_the_farm.frames && outcome.combined.to_bits() == on_the_farm.combined.to_bits(),
            "an evaluation again in process ended otherwise than on the farm: a run is not deterministic"
        );
        frames += outcome.frames;
    }
    Ok((frames, started.elapsed().as_secs_f64(), jobs.len()))
}

/// `gaitfarm ARGS` to its end, its wall seconds and its process tree's CPU seconds.
async fn child(name: &str, args: &[String]) -> anyhow::Result<(f64, f64)> {
    let started = Instant::now();
    let mut process = ChildProcess::spawn(name, args, Log::Discard)?;
    let mut cpu = TreeCpuWatch::default();
    while process.is_running() {
        cpu.read(process.id());
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    if process.exited().is_none_or(|status| !status.success()) {
        anyhow::bail!("{name} failed: {}", args.join(" "));
    }
    Ok((started.elapsed().as_secs_f64(), cpu.by_kind().total_s()))
}

/// `command` (a campaign's or a run's) on a local farm of the benchmark's workers and
/// simulation, on a free port, without a report, in JSON lines.
fn on_a_farm(command: &[&str], args: &Args, simulation: &str) -> anyhow::Result<Vec<String>> {
    let mut all: Vec<String> = command.iter().map(|s| s.to_string()).collect();
    all.extend(["--workers".into(), args.workers.to_string(), "--simulation".into(), simulation.into()]);
    all.extend(["--listen".into(), free_endpoint()?, "--no-report".into(), "--json".into()]);
    Ok(all)
}

fn free_endpoint() -> anyhow::Result<String> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
    Ok(format!("tcp/127.0.0.1:{port}"))
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    let temporary = tempfile::tempdir()?;
    let root = args.dir.clone().unwrap_or_else(|| temporary.path().to_owned());
    let campaign_dir = root.join("campaign");
    anyhow::ensure!(!campaign_dir.exists(), "{} exists already: give another --dir", campaign_dir.display());
    let simulation = match args.simulation {
        Simulation::RobotSim => "robot-sim",
        Simulation::Worker => "worker",
    };
    let settings = Settings::default();
    let mut robot = InProcess::new(SolverSettings::PRODUCTION);
    let started = Instant::now();
    let mut known_frames = 0;
    for seed in 0..args.runs {
        known_frames += evaluate(&mut robot, &super::known_gait_job(seed), &settings, None).await?.frames;
    }
    let ideal = 2.0 * known_frames as f64 / started.elapsed().as_secs_f64();
    println!("ideal for two cores: {ideal:.1} frames/s (twice one core's rate of the known gait, in process)");

    let campaign_args = on_a_farm(
        &["campaign", &args.file.display().to_string(), "--dir", &campaign_dir.display().to_string()],
        &args,
        simulation,
    )?;
    let (campaign_wall, campaign_cpu) = child("campaign", &campaign_args).await?;
    let plan = read_plan(&campaign_dir)?;
    let names: Vec<String> = plan.runs.iter().map(|r| r.name.clone()).collect();
    let campaign = stored(&campaign_dir, &names)?;
    let rate = campaign.frames as f64 / campaign.span_s;
    println!(
        "campaign of {} runs, {} workers: {:.1} s wall ({campaign_cpu:.0} CPU s), {} evaluations, {} frames in {:.1} s from the first job to the runs' last commit: {rate:.1} frames/s, {:.0} % of the ideal; then {} frames of the best sets raced again",
        names.len(),
        args.workers,
        campaign_wall,
        campaign.evaluations,
        campaign.frames,
        campaign.span_s,
        100.0 * rate / ideal,
        campaign.race_frames
    );
    let (sample_frames, sample_s, sampled) = replay_sample(&campaign_dir, &names, args.sample_every).await?;
    let same_work_ideal = 2.0 * sample_frames as f64 / sample_s;
    println!(
        "the same work's ideal: {same_work_ideal:.1} frames/s (twice one core's rate over {sampled} of the campaign's evaluations evaluated again in process, each ending as on the farm); the campaign at {:.0} % of it",
        100.0 * rate / same_work_ideal
    );
    if !args.alone {
        return Ok(());
    }
    let alone_dir = root.join("alone");
    let (mut alone_wall, mut alone_cpu) = (0.0, 0.0);
    for name in &names {
        let config = campaign_dir.join(name).join(RUN_CONFIG_FILE).display().to_string();
        let run_dir = alone_dir.join(name).display().to_string();
        let alone_args = on_a_farm(&["farm", "--config", &config, "--run-dir", &run_dir], &args, simulation)?;
        let (wall, cpu) = child(name, &alone_args).await.with_context(|| format!("run {name} alone"))?;
        eprintln!("{name} alone: {wall:.1} s");
        alone_wall += wall;
        alone_cpu += cpu;
    }
    let alone = stored(&alone_dir, &names)?;
    let alone_rate = alone.frames as f64 / alone_wall;
    println!(
        "the same {} runs alone, one farm after the other: {alone_wall:.1} s wall ({alone_cpu:.0} CPU s), {} frames: {alone_rate:.1} frames/s over their farms' wall, {:.0} % of the ideal",
        names.len(),
        alone.frames,
        100.0 * alone_rate / ideal
    );
    println!(
        "the campaign took {:.2} of the runs' time alone ({:.2} with its races)",
        campaign.span_s / alone_wall,
        campaign_wall / alone_wall
    );
    let mut differing = Vec::new();
    for name in &names {
        let a = StoredRun::read(&campaign_dir.join(name).join(STORE_FILE))?;
        let b = StoredRun::read(&alone_dir.join(name).join(STORE_FILE))?;
        let differences = a.differences(&b);
        if !differences.is_empty() {
            differing.push(format!(
                "{name}: {}",
                differences.iter().map(ToString::to_string).collect::<Vec<_>>().join("; ")
            ));
        }
    }
    anyhow::ensure!(
        differing.is_empty(),
        "runs of the campaign differ from the same runs alone:\n{}",
        differing.join("\n")
    );
    println!("every run of the campaign is the same run as alone ({} runs, gaitfarm compare)", names.len());
    Ok(())
}
