//! `gaitfarm coordinator`: holds a run's populations and its store, leases the evaluation jobs
//! to workers over zenoh, and publishes the run live, until the run is finished or it is
//! stopped (Ctrl-C, SIGTERM), after which `--resume` continues it.

use crate::input_file::{check, read_json};
use anyhow::{Context, bail};
use gaitfarm_coordinator::config::{Populations, RunConfig};
use gaitfarm_coordinator::run::Run;
use gaitfarm_coordinator::service::{Ending, Served, ServiceOptions, serve};
use gaitfarm_protocol::RunId;
use gaitfarm_protocol::connect::ConnectArgs;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The store's file name inside a run directory.
pub const STORE_FILE: &str = "run.sqlite";

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub connect: ConnectArgs,
    #[command(flatten)]
    pub run: RunArgs,
}

/// What a run is and where it lives; shared with `gaitfarm farm`.
#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// The run's name on the network: workers and watchers use the same
    #[arg(long, default_value = "main")]
    pub run: RunId,
    /// Directory of the run: its store (run.sqlite) and the best parameter sets at the end
    #[arg(long, value_name = "DIR")]
    pub run_dir: Option<PathBuf>,
    /// Continue the run stored in --run-dir where it stopped
    #[arg(long, requires = "run_dir")]
    pub resume: bool,
    /// The run's configuration as JSON; fields left out keep the paper's values.
    /// `--print-config` shows them all
    #[arg(long, value_name = "FILE", conflicts_with = "resume")]
    pub config: Option<PathBuf>,
    /// Seed of the run [default: the configuration's, 1]
    #[arg(long, conflicts_with = "resume")]
    pub seed: Option<u64>,
    /// Generations to evaluate, the first included [default: the configuration's, 10]
    #[arg(long, conflicts_with = "resume")]
    pub generations: Option<u32>,
    /// Two populations (forward and backward part) or one for both [default: two]
    #[arg(long, value_enum, conflicts_with = "resume")]
    pub populations: Option<Populations>,
    /// Print the default configuration as JSON and exit
    #[arg(long)]
    pub print_config: bool,
}

impl RunArgs {
    pub fn load_config(&self) -> anyhow::Result<RunConfig> {
        let hint = " (gaitfarm coordinator --print-config shows every setting)";
        let mut config: RunConfig = match &self.config {
            Some(path) => read_json(path, "a run configuration", hint)?,
            None => RunConfig::default(),
        };
        config.seed = self.seed.unwrap_or(config.seed);
        config.generations = self.generations.unwrap_or(config.generations);
        config.populations = self.populations.unwrap_or(config.populations);
        let source = self.config.as_deref().unwrap_or(Path::new("the run configuration"));
        check(source, config.validate())?;
        Ok(config)
    }
}

/// `runs/{kind}-{unix time}`: where a run is kept when no directory is named.
pub fn timestamped_run_dir(kind: &str) -> PathBuf {
    let seconds = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    PathBuf::from("runs").join(format!("{kind}-{seconds}"))
}

/// Opens the run: a new one in `dir`, or the stored one with `--resume`.
pub fn open_run(args: &RunArgs, dir: &Path) -> anyhow::Result<Run> {
    let store = dir.join(STORE_FILE);
    if args.resume {
        let run = Run::resume(&store).with_context(|| format!("cannot resume the run in {}", dir.display()))?;
        tracing::info!(generation = run.generation(), dir = %dir.display(), "resumed");
        return Ok(run);
    }
    let config = args.load_config()?;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create the run directory {}", dir.display()))?;
    Run::start(config, &store).with_context(|| format!("cannot start a run in {}", dir.display()))
}

/// Writes each population's best parameter set as `best-{population}.json`.
pub fn write_best(run: &Run, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut paths = Vec::new();
    for (population, best) in run.best() {
        let path = dir.join(format!("best-{population}.json"));
        let json = serde_json::to_string_pretty(&best.gait)?;
        std::fs::write(&path, json + "\n").with_context(|| format!("cannot write {}", path.display()))?;
        paths.push(path);
    }
    Ok(paths)
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    if args.run.print_config {
        println!("{}", serde_json::to_string_pretty(&RunConfig::default())?);
        return Ok(());
    }
    let Some(dir) = args.run.run_dir.clone() else {
        bail!("--run-dir is required: the directory where the run's store is kept");
    };
    let run = open_run(&args.run, &dir)?;
    let session = args.connect.open().await?;
    let options = ServiceOptions::new(args.run.run.clone());
    let Served { board: run, ending, .. } =
        serve(&session, run, &options, crate::robot_sim::wait_for_stop_signal()).await?;
    match ending {
        Ending::Finished => {
            for path in write_best(&run, &dir)? {
                tracing::info!(path = %path.display(), "best parameter set written");
            }
            for (population, best) in run.best() {
                println!(
                    "best {population}: individual {} with fitness {:.1}",
                    best.id,
                    best.fitness.unwrap_or(f64::NAN)
                );
            }
        }
        Ending::Stopped => {
            println!("stopped in generation {}; continue with --resume --run-dir {}", run.generation(), dir.display())
        }
    }
    if tokio::time::timeout(Duration::from_secs(3), session.close()).await.is_err() {
        tracing::warn!("the zenoh session did not close within 3 s");
    }
    Ok(())
}
