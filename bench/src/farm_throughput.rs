//! The farm's throughput against the ideal, and the wall time of a whole run: the farm is
//! `gaitfarm farm` as a child process (coordinator, robot-sim, workers, all separate
//! processes), timed from its start to its exit. Two ideals, both twice the rate at which one
//! core simulates camera frames in this process with nothing else running:
//!
//! - the known gait's: full runs of the known gait, measured before each round's farms;
//! - the same work's: every job the round's first farm evaluated, evaluated again here one
//!   after the other. A farm's evaluations are of other gaits than the known one, with
//!   aborted and short runs, resets and other costs per frame; the jobs themselves are the same
//!   work. Runs are deterministic, so each replay must end as the farm's evaluation did, and
//!   every farm of a round, whatever its layout, must evaluate the same jobs.
//!
//! Beside them, what two threads give for that work: the same jobs again on two threads of
//! this process at once, generation by generation as the GA must run them. Twice one thread's
//! rate assumes that two threads do twice the work of one on this machine, and that no
//! generation's end leaves a core idle; this one measures both for two threads. A farm of
//! three workers packs a generation's jobs onto the two cores better than two threads do (the
//! GA's five jobs a generation leave one thread idle through the fifth), so it can beat them:
//! the same work's ideal is the one to hold a farm to.
//!
//! All count frames, not evaluations. With `--rounds`, all three are measured again in each
//! round, so that a machine whose speed drifts compares each farm with its own time.

use super::cpu_time::thread_cpu_time;
use super::proc_counters::{TreeCpu, TreeCpuWatch};
use anyhow::Context;
use gaitfarm_coordinator::evolution::config::RunConfig;
use gaitfarm_coordinator::evolution::store::Store;
use gaitfarm_farm::children::{ChildProcess, Log};
use gaitfarm_farm::farm::Simulation;
use gaitfarm_fidelity::median::median;
use gaitfarm_protocol::evaluation::{Job, Outcome};
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::evaluation::{Settings, evaluate};
use gaitfarm_worker::in_process::InProcess;
use std::sync::Barrier;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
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

/// Ratios as "median % (lowest to highest %)"; `None` for none.
fn spread(ratios: &[f64]) -> Option<String> {
    let mut sorted = ratios.to_vec();
    sorted.sort_by(f64::total_cmp);
    let (lowest, highest) = (sorted.first()?, sorted.last()?);
    Some(format!("{:.0} % ({:.0} to {:.0} %)", 100.0 * median(&sorted), 100.0 * lowest, 100.0 * highest))
}

/// A layout's frames and seconds summed over the rounds.
#[derive(Default)]
struct Totals {
    frames: u64,
    span_s: f64,
    wall_s: f64,
    /// Each round's rate against that round's same work's ideal, and its two threads' rate.
    of_same_work: Vec<f64>,
    of_two_threads: Vec<f64>,
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    let mut ideal_total = Totals::default();
    let mut same_work_total = Totals::default();
    let mut two_threads_total = Totals::default();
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
        let mut round_runs: Vec<(Simulation, u16, FarmRun)> = Vec::new();
        for &mut ((simulation, workers), ref mut totals) in &mut layouts {
            let run = farm_run(simulation, workers, args.generations).await?;
            if let Some((_, _, first)) = round_runs.first() {
                same_jobs(&first.jobs, &run.jobs).with_context(|| {
                    format!("the farm with robots in {} and {workers} workers", simulation_name(simulation))
                })?;
            }
            totals.frames += run.frames;
            totals.span_s += run.span_s;
            totals.wall_s += run.wall_s;
            round_runs.push((simulation, workers, run));
        }
        let Some((_, _, first)) = round_runs.first() else {
            anyhow::bail!("no farm ran: give --workers and --simulation at least one value each");
        };
        let jobs = &first.jobs;
        let (frames, seconds, same_work_cpu_s) = replay(jobs, &first.generation_sizes, &first.scoring, 1)?;
        let same_work_ideal = 2.0 * frames as f64 / seconds;
        same_work_total.frames += frames;
        same_work_total.span_s += seconds;
        println!(
            "the farm's own {} jobs again in process, one core: {:.1} frames/s ({same_work_cpu_s:.1} CPU s), every outcome as the farm's; ideal for two cores {same_work_ideal:.1} frames/s",
            jobs.len(),
            same_work_ideal / 2.0
        );
        let (two_frames, two_seconds, two_threads_cpu_s) = replay(jobs, &first.generation_sizes, &first.scoring, 2)?;
        anyhow::ensure!(two_frames == frames, "the replay on two threads evaluated other frames than on one");
        let two_threads = two_frames as f64 / two_seconds;
        two_threads_total.frames += two_frames;
        two_threads_total.span_s += two_seconds;
        println!(
            "the same jobs again on two threads of one process at once, generation by generation: {two_threads:.1} frames/s, {two_seconds:.1} s ({two_threads_cpu_s:.1} CPU s, {:+.1} % against one thread), {:.0} % of twice one thread's rate",
            100.0 * (two_threads_cpu_s / same_work_cpu_s - 1.0),
            100.0 * two_threads / same_work_ideal
        );
        println!(
            "{:>10} {:>8} {:>12} {:>9} {:>14} {:>14} {:>16} {:>16} {:>10}",
            "robots in",
            "workers",
            "evaluations",
            "frames",
            "frames/s",
            "of the ideal",
            "of the same work",
            "of two threads'",
            "farm wall"
        );
        println!("(frames/s from the first job's start to the last commit; farm wall from start to exit)");
        for ((_, totals), (_, _, run)) in layouts.iter_mut().zip(&round_runs) {
            totals.of_same_work.push(run.frames as f64 / run.span_s / same_work_ideal);
            totals.of_two_threads.push(run.frames as f64 / run.span_s / two_threads);
        }
        for (simulation, workers, run) in &round_runs {
            let rate = run.frames as f64 / run.span_s;
            println!(
                "{:>10} {workers:>8} {:>12} {:>9} {rate:>14.1} {:>12.0} % {:>14.0} % {:>14.0} % {:>8.1} s",
                simulation_name(*simulation),
                run.jobs.len(),
                run.frames,
                100.0 * rate / ideal,
                100.0 * rate / same_work_ideal,
                100.0 * rate / two_threads,
                run.wall_s
            );
        }
        println!(
            "CPU of the farm's processes against the same jobs in process ({same_work_cpu_s:.1} CPU s on one thread, {two_threads_cpu_s:.1} on two):"
        );
        for (simulation, workers, run) in &round_runs {
            let cpu = run.cpu;
            println!(
                "{:>10} {workers:>8}   {:.1} CPU s, {:+.1} % ({:+.1} % against two threads): robots and workers {:.1}, zenoh's threads {:.1} ({:+.1} %), the rest {:.1}",
                simulation_name(*simulation),
                cpu.total_s(),
                100.0 * (cpu.total_s() / same_work_cpu_s - 1.0),
                100.0 * (cpu.total_s() / two_threads_cpu_s - 1.0),
                cpu.robots_and_workers_s,
                cpu.zenoh_s,
                100.0 * cpu.zenoh_s / same_work_cpu_s,
                cpu.rest_s
            );
        }
    }
    if args.rounds > 1 {
        let ideal = 2.0 * ideal_total.frames as f64 / ideal_total.span_s;
        let same_work_ideal = 2.0 * same_work_total.frames as f64 / same_work_total.span_s;
        let two_threads = two_threads_total.frames as f64 / two_threads_total.span_s;
        println!(
            "over the {} rounds: ideal {ideal:.1} frames/s (the known gait), {same_work_ideal:.1} frames/s (the same work), {two_threads:.1} frames/s (the same work on two threads)",
            args.rounds
        );
        for ((simulation, workers), totals) in &layouts {
            let rate = totals.frames as f64 / totals.span_s;
            println!(
                "{:>10} {workers:>8} {:>12} {:>9} {rate:>14.1} {:>12.0} % {:>14.0} % {:>14.0} % {:>8.1} s (mean)",
                simulation_name(*simulation),
                "",
                totals.frames,
                100.0 * rate / ideal,
                100.0 * rate / same_work_ideal,
                100.0 * rate / two_threads,
                totals.wall_s / f64::from(args.rounds)
            );
        }
        println!(
            "each round against its own same work's ideal, and against its own two threads (median of the rounds, lowest, highest):"
        );
        for ((simulation, workers), totals) in &layouts {
            let (Some(of_same_work), Some(of_two_threads)) =
                (spread(&totals.of_same_work), spread(&totals.of_two_threads))
            else {
                continue;
            };
            println!("{:>10} {workers:>8}   {of_same_work}   {of_two_threads}", simulation_name(*simulation));
        }
    }
    Ok(())
}

/// What tells one evaluation's end from another's: its frames and its fitness, to the bit.
fn ending(outcome: &Outcome) -> (u64, u64) {
    (outcome.frames, outcome.combined.to_bits())
}

/// Whether two farms evaluated the same jobs (by seed) to the same ends, in any order.
fn same_jobs(first: &[(Job, Outcome)], other: &[(Job, Outcome)]) -> anyhow::Result<()> {
    let key = |(job, outcome): &(Job, Outcome)| (job.seed, ending(outcome));
    let mut a: Vec<_> = first.iter().map(key).collect();
    let mut b: Vec<_> = other.iter().map(key).collect();
    a.sort_unstable();
    b.sort_unstable();
    anyhow::ensure!(
        a == b,
        "evaluated other jobs, or ended them otherwise, than the round's first farm: a run is not deterministic"
    );
    Ok(())
}

/// The farm's own jobs evaluated again on `threads` threads of this process at once,
/// generation by generation: each thread takes the next job of the generation left, and none
/// starts the next generation before all are done, as the GA breeds a generation only from the
/// one before. No processes, no zenoh: what this machine's cores give for the run's own work.
/// Frames, wall seconds to the last job's end and the threads' CPU seconds; fails if any job
/// ends otherwise than it did on the farm.
fn replay(
    jobs: &[(Job, Outcome)],
    generation_sizes: &[usize],
    scoring: &Settings,
    threads: usize,
) -> anyhow::Result<(u64, f64, f64)> {
    let generations: Vec<&[(Job, Outcome)]> = generation_sizes
        .iter()
        .scan(0, |start, &size| {
            let generation = jobs.get(*start..*start + size);
            *start += size;
            generation
        })
        .collect();
    anyhow::ensure!(
        generations.iter().map(|generation| generation.len()).sum::<usize>() == jobs.len(),
        "the generations' sizes do not add up to the farm's jobs"
    );
    let next: Vec<AtomicUsize> = generations.iter().map(|_| AtomicUsize::new(0)).collect();
    let generation_done = Barrier::new(threads);
    let failed = AtomicBool::new(false);
    let started = Instant::now();
    let results: Vec<anyhow::Result<(u64, f64)>> = std::thread::scope(|scope| {
        let one_thread = || -> anyhow::Result<(u64, f64)> {
            let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build();
            let mut robot = InProcess::new(SolverSettings::PRODUCTION);
            let cpu = thread_cpu_time();
            let mut frames = 0;
            let mut error = None;
            for (generation, next) in generations.iter().zip(&next) {
                // A thread that failed still meets the others at every generation's end.
                while let (Ok(runtime), false) = (&runtime, failed.load(Ordering::Relaxed)) {
                    let Some((job, on_the_farm)) = generation.get(next.fetch_add(1, Ordering::Relaxed)) else { break };
                    let outcome =
                        runtime.block_on(evaluate(&mut robot, job, scoring, None)).map_err(anyhow::Error::from);
                    match outcome.and_then(|outcome| ensure_same_ending(&outcome, on_the_farm).map(|()| outcome)) {
                        Ok(outcome) => frames += outcome.frames,
                        Err(e) => {
                            failed.store(true, Ordering::Relaxed);
                            error = Some(e);
                        }
                    }
                }
                generation_done.wait();
            }
            match (runtime, error) {
                (Err(e), _) => Err(e.into()),
                (Ok(_), Some(e)) => Err(e),
                (Ok(_), None) => Ok((frames, (thread_cpu_time() - cpu).as_secs_f64())),
            }
        };
        let handles: Vec<_> = (0..threads).map(|_| scope.spawn(one_thread)).collect();
        handles
            .into_iter()
            .map(|handle| handle.join().unwrap_or_else(|_| Err(anyhow::anyhow!("a replay thread panicked"))))
            .collect()
    });
    let wall_s = started.elapsed().as_secs_f64();
    let (mut frames, mut cpu_s) = (0, 0.0);
    for result in results {
        let (thread_frames, thread_cpu_s) = result?;
        frames += thread_frames;
        cpu_s += thread_cpu_s;
    }
    Ok((frames, wall_s, cpu_s))
}

fn ensure_same_ending(outcome: &Outcome, on_the_farm: &Outcome) -> anyhow::Result<()> {
    anyhow::ensure!(
        ending(outcome) == ending(on_the_farm),
        "a job evaluated again in process ended in {} frames with fitness {}, on the farm in {} frames with {}: a run is not deterministic",
        outcome.frames,
        outcome.combined,
        on_the_farm.frames,
        on_the_farm.combined
    );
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
    /// Every evaluation's job and outcome, generation by generation, in commit order within each.
    jobs: Vec<(Job, Outcome)>,
    /// How many of `jobs` each generation has, in order.
    generation_sizes: Vec<usize>,
    /// The run's scoring settings, with which its jobs were evaluated.
    scoring: Settings,
    frames: u64,
    /// From the first job's start to the last commit.
    span_s: f64,
    /// From the farm's start to its exit.
    wall_s: f64,
    /// Every thread of the farm's processes.
    cpu: TreeCpu,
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
    let mut cpu = TreeCpuWatch::default();
    while farm.is_running() {
        cpu.read(farm.id());
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let wall_s = started.elapsed().as_secs_f64();
    if farm.exited().is_none_or(|status| !status.success()) {
        anyhow::bail!("the farm with {workers} workers failed");
    }
    let store = Store::open(&dir.path().join("run").join("run.sqlite"))?;
    let config: RunConfig =
        serde_json::from_value(store.config()?).context("the farm's run configuration cannot be read")?;
    let mut evaluations = store.evaluations_from(1)?;
    let frames: u64 = evaluations.iter().map(|e| e.outcome.frames).sum();
    // From the first job's start (its commit less its own duration) to the last commit.
    let first = evaluations.first().map_or(0.0, |e| e.outcome.wall_s);
    let span_s = store.commit_span_s()? + first;
    // A generation's jobs are made once the one before is done, so its commits come after.
    evaluations.sort_by_key(|e| e.generation);
    let generation_sizes = evaluations.chunk_by(|a, b| a.generation == b.generation).map(<[_]>::len).collect();
    let jobs = evaluations
        .into_iter()
        .map(|e| e.job.map(|job| (job, e.outcome)).context("an evaluation was stored without its job"))
        .collect::<anyhow::Result<_>>()?;
    Ok(FarmRun { jobs, generation_sizes, scoring: config.scoring, frames, span_s, wall_s, cpu: cpu.by_kind() })
}
