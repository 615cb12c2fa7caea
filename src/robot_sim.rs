//! `gaitfarm robot-sim`: serve simulated robots until Ctrl-C or SIGTERM.

use anyhow::Context;
use gaitfarm_cli::solver_args::SolverArgs;
use gaitfarm_cli::stop_signal::wait_for_stop_signal;
use gaitfarm_net::connect::ConnectArgs;
use gaitfarm_protocol::robot_to_client::Clock;
use gaitfarm_robot_sim::server::{RobotServer, ServeOptions};
use std::time::Duration;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub connect: ConnectArgs,
    /// How many robots to serve; each runs on its own thread
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=256))]
    pub robots: u16,
    /// This process's name; robots are NAME-0, NAME-1, ... (must be unique on the farm)
    #[arg(long, default_value = "sim0")]
    pub name: String,
    /// Publish sensor frames at 30 Hz of wall-clock time instead of stepping on request, as a
    /// real robot would
    #[arg(long)]
    pub realtime: bool,
    #[command(flatten)]
    pub solver: SolverArgs,
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    let session = args.connect.open().await?;
    let options = ServeOptions {
        name: args.name,
        robots: args.robots as usize,
        clock: if args.realtime { Clock::Realtime } else { Clock::Lockstep },
        settings: args.solver.settings(),
    };
    let server = RobotServer::start(&session, &options).await.context("cannot serve the robots")?;
    let ids: Vec<String> = server.robot_ids().iter().map(|id| id.to_string()).collect();
    tracing::info!(robots = %ids.join(","), "robot-sim ready");
    wait_for_stop_signal().await;
    tracing::info!("stopping");
    server.shutdown();
    if tokio::time::timeout(Duration::from_secs(3), session.close()).await.is_err() {
        tracing::warn!("the zenoh session did not close within 3 s");
    }
    Ok(())
}
