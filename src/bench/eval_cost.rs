//! What one evaluation run costs: CPU seconds in this process, and through a robot-sim process
//! over zenoh (this process's CPU, router and worker, plus the robot-sim child's).

use super::cpu_time::thread_cpu_time;
use super::proc_counters::{context_switches, process_cpu_s, robot_sim_cpu_s, wakeup_interrupts};
use super::robot_sim_child::{RouterRole, free_loopback_endpoint, router_and_robot_sim};
use anyhow::bail;
use gaitfarm_protocol::client_to_robot::Surface;
use gaitfarm_protocol::{ClientId, RobotId};
use gaitfarm_robot_sim::client::{Presence, RobotClient};
use gaitfarm_robot_sim::known_gait::known_gait;
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::evaluation::{Job, Settings, evaluate};
use gaitfarm_worker::link::{InProcess, Lockstep};
use std::time::{Duration, Instant};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Evaluation runs per path
    #[arg(long, default_value_t = 6, value_parser = clap::value_parser!(u64).range(1..))]
    pub runs: u64,
    /// Where the robot-sim child connects to this process's router [default: a free loopback
    /// TCP port]; e.g. unixsock-stream//tmp/gaitfarm-eval.sock
    #[arg(long, value_name = "ENDPOINT")]
    pub endpoint: Option<String>,
    /// A zenoh setting for both processes' sessions, KEY:VALUE as for `--cfg` of every role
    /// (repeatable), e.g. transport/link/tx/queue/batching/enabled:false
    #[arg(long = "cfg", value_name = "KEY:VALUE")]
    pub cfg: Vec<String>,
}

/// CPU and wall seconds summed over the runs of one path.
#[derive(Default)]
struct Cost {
    /// This process (worker, and router where it is one).
    here_s: f64,
    /// Of which the evaluation's own thread: the worker's work, and on the zenoh path its
    /// puts and decoding.
    worker_thread_s: f64,
    robot_thread_s: f64,
    robot_sim_rest_s: f64,
    wall_s: f64,
    frames: u64,
    switches_here: u64,
    switches_robot_sim: u64,
    /// Over the whole machine while the path ran.
    wakeup_interrupts: u64,
}

impl Cost {
    fn total_s(&self) -> f64 {
        self.here_s + self.robot_thread_s + self.robot_sim_rest_s
    }
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    let settings = Settings::default();
    let jobs: Vec<Job> = (0..args.runs)
        .map(|seed| Job {
            forward_gait: known_gait(),
            backward_gait: known_gait(),
            seed,
            surface: Surface::Carpet,
            always_run_backward: false,
        })
        .collect();

    let endpoint = match args.endpoint {
        Some(endpoint) => endpoint,
        None => free_loopback_endpoint()?,
    };
    let (router, robot_sim) =
        router_and_robot_sim(&endpoint, RouterRole::WorkerEnd, &args.cfg, &["--name", "cost"]).await?;
    let presence = Presence::declare(&router, ClientId::new("eval-cost")?).await?;
    let client = RobotClient::connect(&router, &presence, RobotId::new("cost-0")?, Duration::from_secs(20)).await?;
    client.claim().await?;
    let mut link = Lockstep { client };
    // One run to warm up the child, then the measured ones.
    evaluate(&mut link, &jobs[0], &settings, None).await?;

    // The two paths take turns, run by run, so that the shared machine's slow spells fall on
    // both alike.
    let mut local = Cost::default();
    let mut remote = Cost::default();
    let mut pair_ratios = Vec::with_capacity(jobs.len());
    for job in &jobs {
        let before = (local.total_s(), remote.total_s());
        // The counters are read outside the CPU-timed span, which holds the evaluation alone.
        let (switches, interrupts) = (context_switches("self")?, wakeup_interrupts()?);
        let (cpu, wall) = (process_cpu_s(), Instant::now());
        let outcome = evaluate(&mut InProcess::new(SolverSettings::PRODUCTION), job, &settings, None).await?;
        local.here_s += process_cpu_s() - cpu;
        local.wall_s += wall.elapsed().as_secs_f64();
        local.wakeup_interrupts += wakeup_interrupts()? - interrupts;
        local.switches_here += context_switches("self")? - switches;
        local.frames += outcome.frames;

        let child = robot_sim.id().to_string();
        let (switches, child_switches) = (context_switches("self")?, context_switches(&child)?);
        let ((robot, rest), interrupts) = (robot_sim_cpu_s(robot_sim.id())?, wakeup_interrupts()?);
        let (cpu, thread, wall) = (process_cpu_s(), thread_cpu_time(), Instant::now());
        let outcome = evaluate(&mut link, job, &settings, None).await?;
        remote.worker_thread_s += (thread_cpu_time() - thread).as_secs_f64();
        remote.here_s += process_cpu_s() - cpu;
        remote.wall_s += wall.elapsed().as_secs_f64();
        remote.wakeup_interrupts += wakeup_interrupts()? - interrupts;
        let (robot_after, rest_after) = robot_sim_cpu_s(robot_sim.id())?;
        remote.robot_thread_s += robot_after - robot;
        remote.robot_sim_rest_s += rest_after - rest;
        remote.switches_here += context_switches("self")? - switches;
        remote.switches_robot_sim += context_switches(&child)? - child_switches;
        remote.frames += outcome.frames;
        pair_ratios.push((remote.total_s() - before.1) / (local.total_s() - before.0));
    }
    pair_ratios.sort_by(f64::total_cmp);
    if remote.robot_thread_s <= 0.0 {
        bail!("could not read the robot-sim child's CPU time from /proc");
    }
    let runs = args.runs as f64;
    println!("one evaluation run (20 simulated s, 600 frames), mean of {} runs of each path, taking turns", args.runs);
    println!("in this process:    {:.3} CPU s, {:.3} s wall", local.total_s() / runs, local.wall_s / runs);
    println!(
        "through robot-sim:  {:.3} CPU s ({:.3} robot thread + {:.3} robot-sim's zenoh threads + {:.3} here: {:.3} evaluation thread, {:.3} zenoh), {:.3} s wall",
        remote.total_s() / runs,
        remote.robot_thread_s / runs,
        remote.robot_sim_rest_s / runs,
        remote.here_s / runs,
        remote.worker_thread_s / runs,
        (remote.here_s - remote.worker_thread_s) / runs,
        remote.wall_s / runs
    );
    println!(
        "the zenoh path adds {:+.1} % CPU (goal at most 10 %) and {:+.1} % wall time",
        100.0 * (remote.total_s() / local.total_s() - 1.0),
        100.0 * (remote.wall_s / local.wall_s - 1.0)
    );
    let per_frame = |switches: u64, cost: &Cost| switches as f64 / cost.frames.max(1) as f64;
    println!(
        "context switches per frame: {:.1} in this process; {:.1} through robot-sim ({:.1} here + {:.1} in robot-sim)",
        per_frame(local.switches_here, &local),
        per_frame(remote.switches_here + remote.switches_robot_sim, &remote),
        per_frame(remote.switches_here, &remote),
        per_frame(remote.switches_robot_sim, &remote)
    );
    println!(
        "wake-up interrupts between the CPUs per frame: {:.2} in this process, {:.2} through robot-sim",
        local.wakeup_interrupts as f64 / local.frames.max(1) as f64,
        remote.wakeup_interrupts as f64 / remote.frames.max(1) as f64
    );
    let percent = |ratio: f64| 100.0 * (ratio - 1.0);
    println!(
        "run by run (each through robot-sim against the in-process run just before it): median {:+.1} %, from {:+.1} to {:+.1} %",
        percent(pair_ratios[pair_ratios.len() / 2]),
        percent(pair_ratios[0]),
        percent(pair_ratios[pair_ratios.len() - 1])
    );
    Ok(())
}
