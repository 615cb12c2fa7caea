//! `gaitfarm farm`'s work: a whole local farm evolving a run (router, coordinator, robot-sim,
//! workers, each a supervised process), watched live from this process, optionally with the
//! dashboard, and the report at the end. Ctrl-C stops every child cleanly and leaves a run
//! that `--resume` continues.

use crate::farm::{Farm, Simulation};
use crate::terminal;
use gaitfarm_cli::run_args::RunArgs;
use gaitfarm_cli::stop_signal::wait_for_stop_signal;
use gaitfarm_coordinator::evolution::config::RunConfig;
use gaitfarm_coordinator::evolution::run::Run;
use gaitfarm_coordinator::evolution::run::RunHistory;
use gaitfarm_coordinator::evolution::run_dir::{STORE_FILE, timestamped_run_dir};
use gaitfarm_coordinator::evolution::store::Store;
use gaitfarm_net::connect::{ConnectArgs, Mode};
use gaitfarm_protocol::keys;
use std::path::Path;
use std::time::{Duration, Instant};

/// What a local evolution farm runs, and how it shows it.
#[derive(Debug, Clone)]
pub struct EvolutionFarm {
    pub run: RunArgs,
    /// Where the farm's router listens; every child connects there.
    pub listen: String,
    pub workers: u16,
    pub simulation: Simulation,
    /// Serve the dashboard at this address, and keep serving it after the run.
    pub dashboard: Option<String>,
    /// Write the report at the end.
    pub report: bool,
    /// JSON lines instead of a progress bar.
    pub json: bool,
}

/// The coordinator's arguments after `--connect`: the run's, then those of every restart.
fn coordinator_args(farm: &EvolutionFarm, dir: &Path) -> (Vec<String>, Vec<String>) {
    let serving: Vec<String> =
        ["--run", farm.run.run.as_str(), "--run-dir", &dir.display().to_string()].map(String::from).to_vec();
    let first = [serving.clone(), farm.run.to_coordinator_args()].concat();
    let restart = [serving, vec!["--resume".into()]].concat();
    (first, restart)
}

/// The run's whole history from its store, once the run there is finished: what a farm whose
/// own session was cut off from the coordinator at the end (its router frozen, say) shows.
async fn stored_history_once_finished(dir: &Path, args: &RunArgs) -> RunHistory {
    let store = dir.join(STORE_FILE);
    loop {
        tokio::time::sleep(Duration::from_secs(2)).await;
        // Only read while a coordinator may be running: opening the run itself could complete
        // a generation in the store, which is the coordinator's to do.
        if stored_run_is_finished(&store)
            && let Ok(run) = Run::resume(&store)
            && let Ok(history) = run.history(args.run.as_str(), 0)
        {
            return history;
        }
    }
}

/// Whether the run in `store` is finished, by its stored state (false for no store).
pub(crate) fn stored_run_is_finished(store: &Path) -> bool {
    let state = Store::open(store).ok().and_then(|store| store.database().meta("state").ok().flatten());
    let state: Option<serde_json::Value> = state.and_then(|text| serde_json::from_str(&text).ok());
    state.is_some_and(|state| state["finished"] == true)
}

/// Runs the farm until the run is finished (or interrupted).
pub async fn run(args: EvolutionFarm) -> anyhow::Result<()> {
    if args.run.print_config {
        println!("{}", serde_json::to_string_pretty(&RunConfig::default())?);
        return Ok(());
    }
    // Check the configuration here, so that a mistake is reported before anything starts.
    if !args.run.resume {
        args.run.load_config()?;
    }
    let dir = args.run.run_dir.clone().unwrap_or_else(|| timestamped_run_dir("run"));
    let logs = dir.join("logs");

    let mut farm = Farm::new(&args.listen, &logs)?;
    farm.start_router().await?;
    let (first, restart) = coordinator_args(&args, &dir);
    farm.start_coordinator(&first, &restart)?;
    let session =
        ConnectArgs { mode: Some(Mode::Client), ..ConnectArgs::connecting_to(args.listen.clone()) }.open().await?;
    farm.wait_for_coordinator(&session, &keys::run_alive(&args.run.run)).await?;
    farm.start_workers(&["--run".into(), args.run.run.to_string()], "farm", args.workers, args.simulation)?;
    let dashboard = match &args.dashboard {
        Some(listen) => {
            let dashboard = gaitfarm_dashboard::start(session.clone(), args.run.run.clone(), listen).await?;
            terminal::say_dashboard(args.json, &dashboard);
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
    // One listener for the whole farm: a Ctrl-C between two waits is not lost.
    let stop = wait_for_stop_signal();
    tokio::pin!(stop);
    let status = tokio::select! {
        status = terminal::follow(&session, &args.run.run, args.json, stored_history_once_finished(&dir, &args.run)) => status?,
        error = farm.supervise() => return Err(error),
        () = &mut stop => {
            let resume = format!("gaitfarm farm --resume --run-dir {}", dir.display());
            terminal::say_interrupted("farm", args.json, &dir, &resume);
            return Ok(());
        }
    };
    // The coordinator lingers briefly so that every worker hears the run is over.
    farm.wait_for_exit("coordinator", Duration::from_secs(15)).await;
    let restarts = farm.restarts();
    let report = if args.report { gaitfarm_report::write_at_end(&dir).await } else { None };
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
        println!("children restarted: {}", farm.restarts_line());
        println!("store: {}", dir.join(STORE_FILE).display());
        for (name, _) in &status.best {
            println!("best {name} parameter set: {}", dir.join(format!("best-{name}.json")).display());
        }
        if let Some(page) = &report {
            println!("report: {}", page.display());
        }
    }
    terminal::keep_serving(dashboard, &mut stop).await;
    let _ = tokio::time::timeout(Duration::from_secs(3), session.close()).await;
    Ok(())
}
