//! `gaitfarm farm`: a whole local farm as separate OS processes: a zenoh router, the
//! coordinator, one robot-sim process serving a robot per worker, and the workers; this process
//! watches the run live and supervises them: a child that fails is started again (the
//! coordinator resuming its run), and the run goes on. Ctrl-C stops every child cleanly and
//! leaves a run that `--resume` continues.

use crate::coordinator::RunArgs;
use crate::supervisor::{Children, Supervised, log_tail};
use anyhow::{Context, bail};
use gaitfarm_coordinator::run::Run;
use gaitfarm_coordinator::store::Store;
use gaitfarm_protocol::connect::{ConnectArgs, DEFAULT_ROUTER, Mode};
use gaitfarm_protocol::keys;
use gaitfarm_protocol::run_stream::History;
use std::path::Path;
use std::time::{Duration, Instant};
use zenoh::Session;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
    /// Where the farm's zenoh router listens; every child connects there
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
    /// Serve the dashboard of the run (at ADDR, by default 127.0.0.1:8047) and print its
    /// address; the farm then keeps serving it after the run, until interrupted
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = crate::dashboard::DEFAULT_LISTEN)]
    pub dashboard: Option<String>,
    /// Do not write the report (the figures and report.html in RUN_DIR/report) at the end
    #[arg(long)]
    pub no_report: bool,
    /// Print the run as JSON lines (as `gaitfarm watch --json`) instead of a progress bar
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Simulation {
    RobotSim,
    Worker,
}

/// The coordinator's arguments: the run's, passed on as given.
fn coordinator_args(args: &Args, dir: &Path) -> Vec<String> {
    let run = &args.run;
    if run.resume {
        return coordinator_resume_args(args, dir);
    }
    let mut out = coordinator_connection_args(args, dir);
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

/// The arguments of a coordinator that continues the run in `dir`, as a restart does.
fn coordinator_resume_args(args: &Args, dir: &Path) -> Vec<String> {
    let mut out = coordinator_connection_args(args, dir);
    out.push("--resume".into());
    out
}

/// Where the coordinator connects, and the run it serves.
fn coordinator_connection_args(args: &Args, dir: &Path) -> Vec<String> {
    let run = args.run.run.as_str();
    ["coordinator", "--connect", &args.listen, "--run", run, "--run-dir", &dir.display().to_string()]
        .map(String::from)
        .to_vec()
}

/// Waits until the farm's router accepts TCP connections, so that this process can
/// connect as a plain client; other kinds of endpoint are left to zenoh.
async fn wait_for_listener(endpoint: &str, router: &mut Supervised) -> anyhow::Result<()> {
    let Some(address) = endpoint.strip_prefix("tcp/") else { return Ok(()) };
    let deadline = Instant::now() + Duration::from_secs(30);
    while Instant::now() < deadline {
        if let Some(status) = router.exited() {
            bail!("the router exited ({status}) before listening:\n{}", log_tail(router.log()));
        }
        if tokio::net::TcpStream::connect(address).await.is_ok() {
            return Ok(());
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    bail!("the farm's router did not listen on {endpoint} within 30 s; its log:\n{}", log_tail(router.log()))
}

/// Waits for the coordinator's liveliness token, failing early if the coordinator exits.
async fn wait_for_coordinator(session: &Session, args: &Args, coordinator: &mut Supervised) -> anyhow::Result<()> {
    let key = keys::run_alive(&args.run.run);
    let deadline = Instant::now() + Duration::from_secs(30);
    while Instant::now() < deadline {
        if let Some(status) = coordinator.exited() {
            bail!("the coordinator exited ({status}) before serving:\n{}", log_tail(coordinator.log()));
        }
        if let Ok(replies) = session.liveliness().get(&key).timeout(Duration::from_millis(500)).await {
            if replies.recv_async().await.is_ok() {
                return Ok(());
            }
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    bail!("the coordinator did not start serving within 30 s; its log:\n{}", log_tail(coordinator.log()))
}

/// The run's whole history from its store, once the run there is finished: what a farm whose
/// own session was cut off from the coordinator at the end (its router frozen, say) shows.
async fn stored_history_once_finished(dir: &Path, args: &Args) -> History {
    let store = dir.join(crate::coordinator::STORE_FILE);
    loop {
        tokio::time::sleep(Duration::from_secs(2)).await;
        // Only read while a coordinator may be running: opening the run itself could complete
        // a generation in the store, which is the coordinator's to do.
        if stored_run_is_finished(&store)
            && let Ok(run) = Run::resume(&store)
            && let Ok(history) = run.history(args.run.run.as_str(), 0)
        {
            return history;
        }
    }
}

fn stored_run_is_finished(store: &Path) -> bool {
    let state = Store::open(store).ok().and_then(|store| store.meta("state").ok().flatten());
    let state: Option<serde_json::Value> = state.and_then(|text| serde_json::from_str(&text).ok());
    state.is_some_and(|state| state["finished"] == true)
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

    let mut children = Children::default();
    let router = vec!["router".to_owned(), "--listen".into(), args.listen.clone()];
    let router = children.push(Supervised::start("router", router.clone(), router, &logs)?);
    wait_for_listener(&args.listen, router).await?;
    let coordinator =
        Supervised::start("coordinator", coordinator_args(&args, &dir), coordinator_resume_args(&args, &dir), &logs)?;
    let coordinator = children.push(coordinator);
    let session =
        ConnectArgs { mode: Some(Mode::Client), ..ConnectArgs::connecting_to(args.listen.clone()) }.open().await?;
    wait_for_coordinator(&session, &args, coordinator).await?;

    let connect = |role: &str| vec![role.to_owned(), "--connect".into(), args.listen.clone()];
    if args.simulation == Simulation::RobotSim {
        let mut robot_sim = connect("robot-sim");
        robot_sim.extend(["--name".into(), "farm".into(), "--robots".into(), args.workers.to_string()]);
        children.push(Supervised::start("robot-sim", robot_sim.clone(), robot_sim, &logs)?);
    }
    for i in 0..args.workers {
        let name = format!("worker-{i}");
        let mut worker = connect("worker");
        worker.extend(["--run".into(), args.run.run.to_string(), "--name".into(), format!("farm-w{i}")]);
        match args.simulation {
            Simulation::RobotSim => worker.extend(["--robot".into(), format!("farm-{i}")]),
            Simulation::Worker => worker.push("--simulate-here".into()),
        }
        children.push(Supervised::start(&name, worker.clone(), worker, &logs)?);
    }
    let dashboard = match &args.dashboard {
        Some(listen) => {
            let dashboard = crate::dashboard::start(session.clone(), args.run.run.clone(), listen).await?;
            // On standard error in JSON mode, which keeps standard output for the run's lines.
            let line = format!("dashboard at http://{}/", dashboard.address);
            if args.json {
                eprintln!("{line}")
            } else {
                println!("{line}")
            }
            Some(dashboard)
        }
        None => None,
    };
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
        status = crate::watch::follow(&session, &args.run.run, args.json, stored_history_once_finished(&dir, &args)) => status?,
        error = children.supervise() => return Err(error),
        () = crate::robot_sim::wait_for_stop_signal() => {
            println!("interrupted: stopping the farm; continue with gaitfarm farm --resume --run-dir {}", dir.display());
            return Ok(());
        }
    };
    // The coordinator lingers briefly so that every worker hears the run is over.
    let deadline = Instant::now() + Duration::from_secs(15);
    while children.find("coordinator").is_some_and(Supervised::is_running) && Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let restarts = children.restarts();
    let report = if args.no_report { None } else { crate::report::write_at_end(&dir).await };
    if args.json {
        println!("{}", serde_json::json!({ "farm": { "restarts": restarts, "report": report } }));
    } else {
        let best: Vec<String> = status.best.iter().map(|(name, f)| format!("{name} {f:.1}")).collect();
        println!(
            "run {} finished in {:.1} s: {} evaluations, best fitness {}",
            status.run,
            started.elapsed().as_secs_f64(),
            status.evaluations,
            best.join(", ")
        );
        let restarted: Vec<String> = restarts.iter().map(|(name, n)| format!("{name} {n}")).collect();
        println!("children restarted: {}", if restarted.is_empty() { "none".into() } else { restarted.join(", ") });
        println!("store: {}", dir.join(crate::coordinator::STORE_FILE).display());
        for (name, _) in &status.best {
            println!("best {name} parameter set: {}", dir.join(format!("best-{name}.json")).display());
        }
        if let Some(page) = &report {
            println!("report: {}", page.display());
        }
    }
    if let Some(dashboard) = dashboard {
        println!("the dashboard stays at http://{}/ until interrupted (Ctrl-C)", dashboard.address);
        tokio::select! {
            _ = dashboard.served => {}
            () = crate::robot_sim::wait_for_stop_signal() => {}
        }
    }
    let _ = tokio::time::timeout(Duration::from_secs(3), session.close()).await;
    Ok(())
}
