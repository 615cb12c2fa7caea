//! What one evaluation run costs: CPU seconds in this process, and through a robot-sim process
//! over zenoh (this process's CPU, router and worker, plus the robot-sim child's), with both
//! processes on the one CPU a run in one process uses, and spread over the machine's CPUs.

use super::cpu_time::thread_cpu_time;
use super::placement::{allowed_cpus, cpus_of, only, place_process};
use super::proc_counters::{context_switches, process_cpu_s, robot_sim_cpu_s, wakeup_interrupts};
use super::robot_sim_child::{free_loopback_endpoint, router_and_robot_sim};
use anyhow::bail;
use gaitfarm_protocol::client_to_robot::{RobotConfig, Surface};
use gaitfarm_protocol::known_gait::known_gait;
use gaitfarm_protocol::sensors::SensorFrame;
use gaitfarm_protocol::{ClientId, GaitParams, HeadRequest, RobotId, WalkRequest};
use gaitfarm_robot_sim::client::{Presence, RobotClient};
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::evaluation::{Job, Settings, evaluate};
use gaitfarm_worker::in_process::InProcess;
use gaitfarm_worker::link::{LinkError, Lockstep, RobotLink};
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
    /// Each run's CPU against the in-process run of its round.
    ratios: Vec<f64>,
    /// In this process: the robot's steps, the simulation's share of `here_s`.
    simulation_s: f64,
}

impl Cost {
    fn total_s(&self) -> f64 {
        self.here_s + self.robot_thread_s + self.robot_sim_rest_s
    }

    fn per_frame(&self, count: u64) -> f64 {
        count as f64 / self.frames.max(1) as f64
    }

    /// The ratio of the sums against `local`, and each run's ratio: median and range.
    fn against(&mut self, local: &Cost) -> String {
        let percent = |ratio: f64| 100.0 * (ratio - 1.0);
        self.ratios.sort_by(f64::total_cmp);
        let median = self.ratios.get(self.ratios.len() / 2).copied().unwrap_or(f64::NAN);
        let (lowest, highest) = (self.ratios.first().copied(), self.ratios.last().copied());
        format!(
            "{:+.1} % CPU and {:+.1} % wall time; run by run median {:+.1} %, from {:+.1} to {:+.1} %",
            percent(self.total_s() / local.total_s()),
            percent(self.wall_s / local.wall_s),
            percent(median),
            percent(lowest.unwrap_or(f64::NAN)),
            percent(highest.unwrap_or(f64::NAN))
        )
    }
}

/// A robot in this process whose work is timed: the simulation's share of a run in one
/// process, to set against the robot thread of robot-sim.
struct TimedInProcess {
    robot: InProcess,
    simulation: Duration,
}

impl TimedInProcess {
    /// Counts the CPU time since `started` as the robot's and passes `result` on.
    fn charged<T>(&mut self, started: Duration, result: T) -> T {
        self.simulation += thread_cpu_time() - started;
        result
    }
}

// InProcess's methods never wait, so each `.await` below ends without yielding and the span
// between the two clock readings holds the robot's work alone, on this thread.
impl RobotLink for TimedInProcess {
    async fn configure(&mut self, config: RobotConfig) -> Result<(), LinkError> {
        let (started, result) = (thread_cpu_time(), self.robot.configure(config).await);
        self.charged(started, result)
    }
    async fn set_gait(&mut self, gait: GaitParams) -> Result<(), LinkError> {
        let (started, result) = (thread_cpu_time(), self.robot.set_gait(gait).await);
        self.charged(started, result)
    }
    async fn step(&mut self, walk: WalkRequest, head: HeadRequest) -> Result<SensorFrame, LinkError> {
        let (started, result) = (thread_cpu_time(), self.robot.step(walk, head).await);
        self.charged(started, result)
    }
    async fn reset(&mut self) -> Result<(), LinkError> {
        let (started, result) = (thread_cpu_time(), self.robot.reset().await);
        self.charged(started, result)
    }
}

/// One run in this process.
async fn in_this_process(job: &Job, settings: &Settings, cost: &mut Cost) -> anyhow::Result<f64> {
    let mut robot = TimedInProcess { robot: InProcess::new(SolverSettings::PRODUCTION), simulation: Duration::ZERO };
    // The counters are read outside the CPU-timed span, which holds the evaluation alone.
    let (switches, interrupts) = (context_switches("self")?, wakeup_interrupts()?);
    let (cpu, wall) = (process_cpu_s(), Instant::now());
    let outcome = evaluate(&mut robot, job, settings, None).await?;
    let cpu_s = process_cpu_s() - cpu;
    cost.here_s += cpu_s;
    cost.simulation_s += robot.simulation.as_secs_f64();
    cost.wall_s += wall.elapsed().as_secs_f64();
    cost.wakeup_interrupts += wakeup_interrupts()? - interrupts;
    cost.switches_here += context_switches("self")? - switches;
    cost.frames += outcome.frames;
    Ok(cpu_s)
}

/// One run through the robot-sim child, its CPU set against `local_cpu_s`.
async fn through_robot_sim(
    link: &mut Lockstep,
    robot_sim: u32,
    job: &Job,
    settings: &Settings,
    local_cpu_s: f64,
    cost: &mut Cost,
) -> anyhow::Result<()> {
    let child = robot_sim.to_string();
    let (switches, child_switches) = (context_switches("self")?, context_switches(&child)?);
    let ((robot, rest), interrupts) = (robot_sim_cpu_s(robot_sim)?, wakeup_interrupts()?);
    let (cpu, thread, wall) = (process_cpu_s(), thread_cpu_time(), Instant::now());
    let outcome = evaluate(link, job, settings, None).await?;
    let worker_thread_s = (thread_cpu_time() - thread).as_secs_f64();
    let here_s = process_cpu_s() - cpu;
    cost.wall_s += wall.elapsed().as_secs_f64();
    cost.wakeup_interrupts += wakeup_interrupts()? - interrupts;
    let (robot_after, rest_after) = robot_sim_cpu_s(robot_sim)?;
    cost.worker_thread_s += worker_thread_s;
    cost.here_s += here_s;
    cost.robot_thread_s += robot_after - robot;
    cost.robot_sim_rest_s += rest_after - rest;
    cost.switches_here += context_switches("self")? - switches;
    cost.switches_robot_sim += context_switches(&child)? - child_switches;
    cost.frames += outcome.frames;
    cost.ratios.push((here_s + robot_after - robot + rest_after - rest) / local_cpu_s);
    Ok(())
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
            body: gaitfarm_protocol::body::BodyVariant::NOMINAL,
        })
        .collect();
    let allowed = allowed_cpus()?;
    let cpus = cpus_of(&allowed);
    let Some(&one_cpu) = cpus.last() else { bail!("this process may run on no CPU") };
    let spread = cpus.len() > 1;

    let endpoint = match args.endpoint {
        Some(endpoint) => endpoint,
        None => free_loopback_endpoint()?,
    };
    let (router, robot_sim) = router_and_robot_sim(&endpoint, &args.cfg, &["--name", "cost"]).await?;
    let presence = Presence::declare(&router, ClientId::new("eval-cost")?).await?;
    let client = RobotClient::connect(&router, &presence, RobotId::new("cost-0")?, Duration::from_secs(20)).await?;
    client.claim().await?;
    // The in-process runs between the measured ones can outlast the claim's lease.
    let keeper = client.keep_claimed();
    let mut link = Lockstep { client };
    // One run to warm up the child, then the measured ones.
    evaluate(&mut link, &jobs[0], &settings, None).await?;

    // The paths take turns, run by run, so that the shared machine's slow spells fall on all
    // alike: in this process and through robot-sim with both processes on one CPU, then
    // through robot-sim with both free to use every CPU this process may.
    let (here, child) = (std::process::id(), robot_sim.id());
    let one = only(one_cpu)?;
    let (mut local, mut on_one_cpu, mut spread_out) = (Cost::default(), Cost::default(), Cost::default());
    for job in &jobs {
        place_process(here, &one)?;
        place_process(child, &one)?;
        let local_cpu_s = in_this_process(job, &settings, &mut local).await?;
        through_robot_sim(&mut link, child, job, &settings, local_cpu_s, &mut on_one_cpu).await?;
        if spread {
            place_process(here, &allowed)?;
            place_process(child, &allowed)?;
            through_robot_sim(&mut link, child, job, &settings, local_cpu_s, &mut spread_out).await?;
        }
    }
    place_process(here, &allowed)?;
    // Released while this session still knows the step query the robot keeps open: the robot
    // ends it now, not as its process exits after this one has forgotten the query (zenoh then
    // warns "Received ResponseFinal for unknown Request").
    drop(keeper);
    link.client.release().await?;
    if on_one_cpu.robot_thread_s <= 0.0 {
        bail!("could not read the robot-sim child's CPU time from /proc");
    }
    let runs = args.runs as f64;
    println!(
        "one evaluation run of the known gait ({} frames), mean of {} runs of each path, taking turns",
        local.frames / args.runs.max(1),
        args.runs
    );
    println!(
        "in this process, on CPU {one_cpu}: {:.3} CPU s ({:.3} the robot's simulation + {:.3} the worker's), {:.3} s wall",
        local.total_s() / runs,
        local.simulation_s / runs,
        (local.here_s - local.simulation_s) / runs,
        local.wall_s / runs
    );
    let mut remote = vec![(format!("both processes on CPU {one_cpu}"), on_one_cpu)];
    if spread {
        remote.push((format!("spread over CPUs {cpus:?}"), spread_out));
    }
    for (placement, cost) in &remote {
        println!(
            "through robot-sim, {placement}: {:.3} CPU s ({:.3} robot thread + {:.3} robot-sim's zenoh threads + {:.3} here: {:.3} evaluation thread, {:.3} zenoh), {:.3} s wall",
            cost.total_s() / runs,
            cost.robot_thread_s / runs,
            cost.robot_sim_rest_s / runs,
            cost.here_s / runs,
            cost.worker_thread_s / runs,
            (cost.here_s - cost.worker_thread_s) / runs,
            cost.wall_s / runs
        );
        println!(
            "    context switches per frame {:.1} ({:.1} here + {:.1} in robot-sim); wake-up interrupts between the CPUs per frame {:.2} ({:.2} in one process)",
            cost.per_frame(cost.switches_here + cost.switches_robot_sim),
            cost.per_frame(cost.switches_here),
            cost.per_frame(cost.switches_robot_sim),
            cost.per_frame(cost.wakeup_interrupts),
            local.per_frame(local.wakeup_interrupts)
        );
    }
    println!("the zenoh path adds (goal at most 10 %, against the run in one process on one CPU):");
    for (placement, cost) in &mut remote {
        println!("    {placement}: {}", cost.against(&local));
    }
    if !spread {
        println!("(this process may use one CPU only, so the spread placement was not measured)");
    }
    Ok(())
}
