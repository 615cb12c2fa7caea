//! `gaitfarm watch`: follows a run live on the terminal.

use anyhow::Context;
use gaitfarm_cli::stop_signal::wait_for_stop_signal;
use gaitfarm_farm::terminal::follow;
use gaitfarm_net::connect::ConnectArgs;
use gaitfarm_protocol::RunId;
use std::time::Duration;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub connect: ConnectArgs,
    /// The run to follow
    #[arg(long, default_value = "main")]
    pub run: RunId,
    /// Print one JSON object per line ({"evaluation": ...}, {"generation": ...}, {"status": ...})
    /// instead of the table and progress bar
    #[arg(long)]
    pub json: bool,
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    let session = args.connect.open().await.context("cannot reach the farm")?;
    let status = tokio::select! {
        status = follow(&session, &args.run, args.json, std::future::pending()) => Some(status?),
        () = wait_for_stop_signal() => None,
    };
    if let (Some(status), false) = (status, args.json) {
        let best: Vec<String> = status.best.iter().map(|(name, f)| format!("{name} {f:.1}")).collect();
        println!("run {} finished: {} evaluations; best {}", status.run, status.evaluations, best.join(", "));
    }
    let _ = tokio::time::timeout(Duration::from_secs(3), session.close()).await;
    Ok(())
}
