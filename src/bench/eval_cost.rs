//! What one evaluation run costs: CPU seconds in this process, and through a robot-sim process
//! over zenoh (this process's CPU, router and worker, plus the robot-sim child's).

use crate::children::{ChildProcess, Log};
use anyhow::bail;
use gaitfarm_protocol::client_to_robot::Surface;
use gaitfarm_protocol::connect::{ConnectArgs, Mode};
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
    #[arg(long, default_value_t = 3)]
    pub runs: u64,
}

/// CPU seconds (user and system) this process has used, all its threads.
fn process_cpu_s() -> f64 {
    // SAFETY: getrusage writes only into the struct we pass.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) };
    let t = |tv: libc::timeval| tv.tv_sec as f64 + tv.tv_usec as f64 * 1e-6;
    t(usage.ru_utime) + t(usage.ru_stime)
}

/// CPU seconds another process has used, from /proc.
fn child_cpu_s(pid: u32) -> anyhow::Result<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat"))?;
    // Fields after the command name (which may hold spaces) start after the last ')'.
    let rest = stat.rsplit_once(')').map(|(_, r)| r).unwrap_or("");
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| fields.get(i).and_then(|f| f.parse::<f64>().ok()).unwrap_or(0.0);
    // utime and stime are fields 14 and 15 of the whole line: 11 and 12 after the name.
    // SAFETY: sysconf has no side effects.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    Ok((ticks(11) + ticks(12)) / hz)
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

    let cpu = process_cpu_s();
    let wall = Instant::now();
    for job in &jobs {
        let mut robot = InProcess::new(SolverSettings::PRODUCTION);
        evaluate(&mut robot, job, &settings, None).await?;
    }
    let local_cpu = (process_cpu_s() - cpu) / args.runs as f64;
    let local_wall = wall.elapsed().as_secs_f64() / args.runs as f64;

    let port = std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let router = ConnectArgs { mode: Some(Mode::Router), listen: vec![endpoint.clone()], ..ConnectArgs::default() }
        .open()
        .await?;
    let robot_sim = ChildProcess::spawn(
        "robot-sim",
        &["robot-sim".into(), "--connect".into(), endpoint, "--name".into(), "cost".into()],
        Log::Discard,
    )?;
    let presence = Presence::declare(&router, ClientId::new("eval-cost")?).await?;
    let client = RobotClient::connect(&router, &presence, RobotId::new("cost-0")?, Duration::from_secs(20)).await?;
    client.claim().await?;
    let mut link = Lockstep { client };
    // One run to warm up the child, then the measured ones.
    evaluate(&mut link, &jobs[0], &settings, None).await?;
    let (cpu, child_cpu) = (process_cpu_s(), child_cpu_s(robot_sim.id())?);
    let wall = Instant::now();
    for job in &jobs {
        evaluate(&mut link, job, &settings, None).await?;
    }
    let remote_wall = wall.elapsed().as_secs_f64() / args.runs as f64;
    let here = (process_cpu_s() - cpu) / args.runs as f64;
    let there = (child_cpu_s(robot_sim.id())? - child_cpu) / args.runs as f64;
    if there <= 0.0 {
        bail!("could not read the robot-sim child's CPU time");
    }
    let remote_cpu = here + there;
    println!("one evaluation run (20 simulated s, 600 frames), mean of {} runs", args.runs);
    println!("in this process:       {local_cpu:.3} CPU s, {local_wall:.3} s wall");
    println!(
        "through robot-sim:     {remote_cpu:.3} CPU s ({there:.3} robot-sim + {here:.3} worker and router), {remote_wall:.3} s wall"
    );
    println!(
        "the zenoh path adds {:+.1} % CPU (goal at most 10 %) and {:+.1} % wall time",
        100.0 * (remote_cpu / local_cpu - 1.0),
        100.0 * (remote_wall / local_wall - 1.0)
    );
    Ok(())
}
