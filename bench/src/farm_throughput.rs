//! The farm's throughput against the ideal, and the wall time of a whole run: the ideal is
//! twice the rate at which one core simulates camera frames in this process, evaluating with
//! nothing else running; the farm is `gaitfarm farm` as a child process (coordinator,
//! robot-sim, workers, all separate processes), timed from its start to its exit. Both count
//! frames, not evaluations: a farm's evaluations include aborted and short runs, the ideal's
//! full runs of the known gait.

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
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    let settings = Settings::default();
    let mut robot = InProcess::new(SolverSettings::PRODUCTION);
    let started = Instant::now();
    let mut frames = 0;
    for seed in 0..args.runs {
        let job = super::known_gait_job(seed);
        frames += evaluate(&mut robot, &job, &settings, None).await?.frames;
    }
    let one_core = frames as f64 / started.elapsed().as_secs_f64();
    let ideal = 2.0 * one_core;
    println!(
        "in process, one core: {one_core:.1} frames/s ({:.3} evaluations/s of the known gait); ideal for two cores {ideal:.1} frames/s",
        args.runs as f64 / started.elapsed().as_secs_f64()
    );
    println!(
        "{:>10} {:>8} {:>12} {:>9} {:>14} {:>10} {:>10}",
        "robots in", "workers", "evaluations", "frames", "frames/s", "of ideal", "farm wall"
    );
    println!("(frames/s from the first job's start to the last commit; farm wall from start to exit)");
    for &simulation in &args.simulation {
        for &workers in &args.workers {
            let dir = tempfile::tempdir()?;
            let port = std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
            let simulation_name = match simulation {
                Simulation::RobotSim => "robot-sim",
                Simulation::Worker => "worker",
            };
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
                &args.generations.to_string(),
                "--simulation",
                simulation_name,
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
            let wall = started.elapsed().as_secs_f64();
            if farm.exited().is_none_or(|status| !status.success()) {
                anyhow::bail!("the farm with {workers} workers failed");
            }
            let store =
                gaitfarm_coordinator::evolution::store::Store::open(&dir.path().join("run").join("run.sqlite"))?;
            let evaluations = store.evaluations_from(1)?;
            let frames: u64 = evaluations.iter().map(|e| e.outcome.frames).sum();
            // From the first job's start (its commit less its own duration) to the last commit.
            let first = evaluations.first().map_or(0.0, |e| e.outcome.wall_s);
            let span = store.commit_span_s()? + first;
            let rate = frames as f64 / span;
            println!(
                "{simulation_name:>10} {workers:>8} {:>12} {frames:>9} {rate:>14.1} {:>9.0} % {wall:>8.1} s",
                evaluations.len(),
                100.0 * rate / ideal
            );
        }
    }
    Ok(())
}
