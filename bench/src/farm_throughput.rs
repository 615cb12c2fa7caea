//! The farm's throughput against the ideal, and the wall time of a whole run: the ideal is
//! twice the rate at which one core simulates camera frames in this process, evaluating with
//! nothing else running; the farm is `gaitfarm farm` as a child process (coordinator,
//! robot-sim, workers, all separate processes), timed from its start to its exit. Both count
//! frames, not evaluations: a farm's evaluations include aborted and short runs, the ideal's
//! full runs of the known gait. With `--rounds`, the ideal is measured again before each
//! round's farms, so that a machine whose speed drifts compares each farm with its own time.

use gaitfarm_farm::children::{ChildProcess, Log};
use gaitfarm_farm::farm::Simulation;
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::evaluation::{Settings, evaluate};
use gaitfarm_worker::in_process::InProcess;
use std::time::{Duration, Instant};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// In-process evaluations that measure one core's rate
    #[arg(long, default_value_t = 4)]
    pub runs: u64,
    /// Worker counts to try (comma-separated)
    #[arg(long, value_delimiter = ',', default_value = "2,3,4")]
    pub workers: Vec<u16>,
    /// Where the robots are simulated (comma-separated: robot-sim, worker)
    #[arg(long, value_delimiter = ',', default_value = "robot-sim,worker")]
    pub simulation: Vec<Simulation>,
    /// Generations of each run (10: the paper's scale, 55 evaluations)
    #[arg(long, default_value_t = 10)]
    pub generations: u32,
    /// Rounds of the in-process measurement and every farm, one after the other; the summary
    /// sets each layout's frames per second over all rounds against the ideal over all rounds
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    pub rounds: u32,
}

/// A layout's frames and seconds summed over the rounds.
#[derive(Default)]
struct Totals {
    frames: u64,
    span_s: f64,
    wall_s: f64,
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    let mut ideal_total = Totals::default();
    // Every round runs the same layouts in the same order.
    let mut layouts: Vec<((Simulation, u16), Totals)> = args
        .simulation
        .iter()
        .flat_map(|&simulation| args.workers.iter().map(move |&workers| ((simulation, workers), Totals::default())))
        .collect();
    for round in 1..=args.rounds {
        if args.rounds > 1 {
            println!("round {round} of {}", args.rounds);
        }
        let (frames, seconds) = one_core(args.runs).await?;
        let ideal = 2.0 * frames as f64 / seconds;
        ideal_total.frames += frames;
        ideal_total.span_s += seconds;
        println!(
            "in process, one core: {:.1} frames/s ({:.3} evaluations/s of the known gait); ideal for two cores {ideal:.1} frames/s",
            ideal / 2.0,
            args.runs as f64 / seconds
        );
        println!(
            "{:>10} {:>8} {:>12} {:>9} {:>14} {:>10} {:>10}",
            "robots in", "workers", "evaluations", "frames", "frames/s", "of ideal", "farm wall"
        );
        println!("(frames/s from the first job's start to the last commit; farm wall from start to exit)");
        for &mut ((simulation, workers), ref mut totals) in &mut layouts {
            let run = farm_run(simulation, workers, args.generations).await?;
            let rate = run.frames as f64 / run.span_s;
            println!(
                "{:>10} {workers:>8} {:>12} {:>9} {rate:>14.1} {:>9.0} % {:>8.1} s",
                simulation_name(simulation),
                run.evaluations,
                run.frames,
                100.0 * rate / ideal,
                run.wall_s
            );
            totals.frames += run.frames;
            totals.span_s += run.span_s;
            totals.wall_s += run.wall_s;
        }
    }
    if args.rounds > 1 {
        let ideal = 2.0 * ideal_total.frames as f64 / ideal_total.span_s;
        println!("over the {} rounds: ideal {ideal:.1} frames/s", args.rounds);
        for ((simulation, workers), totals) in &layouts {
            let rate = totals.frames as f64 / totals.span_s;
            println!(
                "{:>10} {workers:>8} {:>12} {:>9} {rate:>14.1} {:>9.0} % {:>8.1} s (mean)",
                simulation_name(*simulation),
                "",
                totals.frames,
                100.0 * rate / ideal,
                totals.wall_s / f64::from(args.rounds)
            );
        }
    }
    Ok(())
}

/// Frames of `runs` in-process evaluations of the known gait in one thread, and their seconds.
async fn one_core(runs: u64) -> anyhow::Result<(u64, f64)> {
    let settings = Settings::default();
    let mut robot = InProcess::new(SolverSettings::PRODUCTION);
    let started = Instant::now();
    let mut frames = 0;
    for seed in 0..runs {
        let job = super::known_gait_job(seed);
        frames += evaluate(&mut robot, &job, &settings, None).await?.frames;
    }
    Ok((frames, started.elapsed().as_secs_f64()))
}

fn simulation_name(simulation: Simulation) -> &'static str {
    match simulation {
        Simulation::RobotSim => "robot-sim",
        Simulation::Worker => "worker",
    }
}

struct FarmRun {
    evaluations: usize,
    frames: u64,
    /// From the first job's start to the last commit.
    span_s: f64,
    /// From the farm's start to its exit.
    wall_s: f64,
}

/// `gaitfarm farm` as a child process, to its end.
async fn farm_run(simulation: Simulation, workers: u16, generations: u32) -> anyhow::Result<FarmRun> {
    let dir = tempfile::tempdir()?;
    let port = std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
    let farm_args: Vec<String> = [
        "farm",
        "--json",
        "--listen",
        &format!("tcp/127.0.0.1:{port}"),
        "--run-dir",
        &dir.path().join("run").display().to_string(),
        "--workers",
        &workers.to_string(),
        "--generations",
        &generations.to_string(),
        "--simulation",
        simulation_name(simulation),
        // The run alone, not its figures: docs/benchmarks.md times the report apart.
        "--no-report",
    ]
    .map(String::from)
    .to_vec();
    let started = Instant::now();
    let mut farm = ChildProcess::spawn("farm", &farm_args, Log::Discard)?;
    while farm.is_running() {
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let wall_s = started.elapsed().as_secs_f64();
    if farm.exited().is_none_or(|status| !status.success()) {
        anyhow::bail!("the farm with {workers} workers failed");
    }
    let store = gaitfarm_coordinator::evolution::store::Store::open(&dir.path().join("run").join("run.sqlite"))?;
    let evaluations = store.evaluations_from(1)?;
    let frames: u64 = evaluations.iter().map(|e| e.outcome.frames).sum();
    // From the first job's start (its commit less its own duration) to the last commit.
    let first = evaluations.first().map_or(0.0, |e| e.outcome.wall_s);
    Ok(FarmRun { evaluations: evaluations.len(), frames, span_s: store.commit_span_s()? + first, wall_s })
}
