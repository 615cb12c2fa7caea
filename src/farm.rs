//! `gaitfarm farm`: a whole local farm as separate OS processes: the coordinator (with the
//! farm's zenoh router embedded), one robot-sim process serving a robot per worker, and the
//! workers; this process watches the run live. Ctrl-C stops every child cleanly and leaves a
//! run that `--resume` continues.

use crate::children::{ChildProcess, Log};
use crate::coordinator::RunArgs;
use anyhow::{Context, bail};
use gaitfarm_protocol::connect::{ConnectArgs, DEFAULT_ROUTER, Mode};
use gaitfarm_protocol::keys;
use std::path::Path;
use std::time::{Duration, Instant};
use zenoh::Session;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
    /// Where the coordinator's embedded zenoh router listens; every child connects there
    #[arg(long, default_value = DEFAULT_ROUTER)]
    pub listen: String,
    /// Workers, each driving a simulated robot of its own (three fill two cores best: a
    /// worker and its robot take turns, and a third pair uses the gaps)
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u16).range(1..=64))]
    pub workers: u16,
    /// Where the robots are simulated: in a robot-sim process, reached over zenoh as a real
    /// robot would be, or inside each worker (no robot traffic; the fastest farm)
    #[arg(long, value_enum, default_value_t = Simulation::RobotSim)]
    pub simulation: Simulation,
    /// Print the run as JSON lines (as `gaitfarm watch --json`) instead of a progress bar
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Simulation {
    RobotSim,
    Worker,
}

/// The last lines of a child's log, for an error message.
fn log_tail(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(8)..].join("\n")
}

/// The coordinator's arguments: the run's, passed on as given.
fn coordinator_args(args: &Args, dir: &Path) -> Vec<String> {
    let run = &args.run;
    let mut out: Vec<String> = ["coordinator", "--mode", "router", "--listen", &args.listen, "--run", run.run.as_str()]
        .map(String::from)
        .to_vec();
    out.extend(["--run-dir".into(), dir.display().to_string()]);
    if run.resume {
        out.push("--resume".into());
    }
    if let Some(config) = &run.config {
        out.extend(["--config".into(), config.display().to_string()]);
    }
    if let Some(seed) = run.seed {
        out.extend(["--seed".into(), seed.to_string()]);
    }
    if let Some(generations) = run.generations {
        out.extend(["--generations".into(), generations.to_string()]);
    }
    if let Some(populations) = run.populations {
        let name = match populations {
            gaitfarm_coordinator::config::Populations::Two => "two",
            gaitfarm_coordinator::config::Populations::Single => "single",
        };
        out.extend(["--populations".into(), name.into()]);
    }
    out
}

/// Waits until the coordinator's router accepts TCP connections, so that this process can
/// connect as a plain client; other kinds of endpoint are left to zenoh.
async fn wait_for_listener(endpoint: &str, coordinator: &mut ChildProcess, log: &Path) -> anyhow::Result<()> {
    let Some(address) = endpoint.strip_prefix("tcp/") else { return Ok(()) };
    let deadline = Instant::now() + Duration::from_secs(30);
    while Instant::now() < deadline {
        if let Some(status) = coordinator.exited() {
            bail!("the coordinator exited ({status}) before serving:\n{}", log_tail(log));
        }
        if tokio::net::TcpStream::connect(address).await.is_ok() {
            return Ok(());
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    bail!("the coordinator's router did not listen on {endpoint} within 30 s; its log:\n{}", log_tail(log))
}

/// Waits for the coordinator's liveliness token, failing early if the coordinator exits.
async fn wait_for_coordinator(
    session: &Session,
    args: &Args,
    coordinator: &mut ChildProcess,
    log: &Path,
) -> anyhow::Result<()> {
    let key = keys::run_alive(&args.run.run);
    let deadline = Instant::now() + Duration::from_secs(30);
    while Instant::now() < deadline {
        if let Some(status) = coordinator.exited() {
            bail!("the coordinator exited ({status}) before serving:\n{}", log_tail(log));
        }
        if let Ok(replies) = session.liveliness().get(&key).timeout(Duration::from_millis(500)).await {
            if replies.recv_async().await.is_ok() {
                return Ok(());
            }
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    bail!("the coordinator did not start serving within 30 s; its log:\n{}", log_tail(log))
}

/// Returns (with an error) as soon as a child the run needs exits.
async fn watch_children(children: &mut [ChildProcess], logs: &Path) -> anyhow::Error {
    loop {
        for child in children.iter_mut() {
            if let Some(status) = child.exited() {
                let log = logs.join(format!("{}.log", child.name()));
                return anyhow::anyhow!("{} exited ({status}) during the run:\n{}", child.name(), log_tail(&log));
            }
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    if args.run.print_config {
        println!("{}", serde_json::to_string_pretty(&gaitfarm_coordinator::config::RunConfig::default())?);
        return Ok(());
    }
    // Check the configuration here, so that a mistake is reported before anything starts.
    if !args.run.resume {
        args.run.load_config()?;
    }
    let dir = args.run.run_dir.clone().unwrap_or_else(|| crate::coordinator::timestamped_run_dir("run"));
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let log = |name: &str| logs.join(format!("{name}.log"));

    let coordinator_log = log("coordinator");
    let mut coordinator =
        ChildProcess::spawn("coordinator", &coordinator_args(&args, &dir), Log::File(&coordinator_log))?;
    wait_for_listener(&args.listen, &mut coordinator, &coordinator_log).await?;
    let session =
        ConnectArgs { mode: Some(Mode::Client), ..ConnectArgs::connecting_to(args.listen.clone()) }.open().await?;
    wait_for_coordinator(&session, &args, &mut coordinator, &coordinator_log).await?;

    let connect = |role: &str| vec![role.to_owned(), "--connect".into(), args.listen.clone()];
    let mut helpers = Vec::new();
    if args.simulation == Simulation::RobotSim {
        let mut robot_sim = connect("robot-sim");
        robot_sim.extend(["--name".into(), "farm".into(), "--robots".into(), args.workers.to_string()]);
        helpers.push(ChildProcess::spawn("robot-sim", &robot_sim, Log::File(&log("robot-sim")))?);
    }
    for i in 0..args.workers {
        let name = format!("worker-{i}");
        let mut worker = connect("worker");
        worker.extend(["--run".into(), args.run.run.to_string(), "--name".into(), format!("farm-w{i}")]);
        match args.simulation {
            Simulation::RobotSim => worker.extend(["--robot".into(), format!("farm-{i}")]),
            Simulation::Worker => worker.push("--simulate-here".into()),
        }
        helpers.push(ChildProcess::spawn(&name, &worker, Log::File(&log(&name)))?);
    }
    if !args.json {
        println!(
            "farm: coordinator on {}, {} workers, run {} in {} (logs in {})",
            args.listen,
            args.workers,
            args.run.run,
            dir.display(),
            logs.display()
        );
    }
    let started = Instant::now();
    let status = tokio::select! {
        status = crate::watch::follow(&session, &args.run.run, args.json) => status?,
        error = watch_children(&mut helpers, &logs) => return Err(error),
        () = crate::robot_sim::wait_for_stop_signal() => {
            println!("interrupted: stopping the farm; continue with gaitfarm farm --resume --run-dir {}", dir.display());
            return Ok(());
        }
    };
    // The coordinator lingers briefly so that every worker hears the run is over.
    let deadline = Instant::now() + Duration::from_secs(15);
    while coordinator.is_running() && Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    if !args.json {
        let best: Vec<String> = status.best.iter().map(|(name, f)| format!("{name} {f:.1}")).collect();
        println!(
            "run {} finished in {:.1} s: {} evaluations, best fitness {}",
            status.run,
            started.elapsed().as_secs_f64(),
            status.evaluations,
            best.join(", ")
        );
        println!("store: {}", dir.join(crate::coordinator::STORE_FILE).display());
        for (name, _) in &status.best {
            println!("best {name} parameter set: {}", dir.join(format!("best-{name}.json")).display());
        }
    }
    let _ = tokio::time::timeout(Duration::from_secs(3), session.close()).await;
    Ok(())
}
