//! `gaitfarm coordinator`: serves a run's jobs over zenoh until the run is finished or it is
//! stopped (Ctrl-C, SIGTERM), after which `--resume` continues it.

use anyhow::bail;
use gaitfarm_cli::run_args::RunArgs;
use gaitfarm_cli::stop_signal::wait_for_stop_signal;
use gaitfarm_coordinator::evolution::config::RunConfig;
use gaitfarm_coordinator::evolution::run_dir::{lock_run_dir, resume_run, start_run, write_best};
use gaitfarm_coordinator::service::{Ending, Served, ServiceOptions, serve};
use gaitfarm_net::connect::ConnectArgs;
use std::time::Duration;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub connect: ConnectArgs,
    #[command(flatten)]
    pub run: RunArgs,
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    if args.run.print_config {
        println!("{}", serde_json::to_string_pretty(&RunConfig::default())?);
        return Ok(());
    }
    let Some(dir) = args.run.run_dir.clone() else {
        bail!("--run-dir is required: the directory where the run's store is kept");
    };
    let config = if args.run.resume { None } else { Some(args.run.load_config()?) };
    let _served = lock_run_dir(&dir)?;
    let run = match config {
        Some(config) => start_run(config, &dir)?,
        None => resume_run(&dir)?,
    };
    let session = args.connect.open().await?;
    let options = ServiceOptions::new(args.run.run.clone());
    let Served { board: run, ending, .. } = serve(&session, run, &options, wait_for_stop_signal()).await?;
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
