//! `gaitfarm dashboard`: serves a page that follows a run live and replays its evaluations, or
//! one of a campaign with every run's page a click away.

use anyhow::Context;
use gaitfarm_cli::stop_signal::wait_for_stop_signal;
use gaitfarm_dashboard::DEFAULT_LISTEN;
use gaitfarm_net::connect::ConnectArgs;
use gaitfarm_protocol::{CampaignId, RunId};
use std::time::Duration;

#[derive(Debug, clap::Args)]
pub struct Args {
    // The farm's zenoh session: `--listen` is zenoh's endpoint, `--http` the page's address.
    #[command(flatten)]
    pub connect: ConnectArgs,
    /// The run to follow
    #[arg(long, default_value = "main")]
    pub run: RunId,
    /// Follow a campaign instead: its runs' progress and best fitness, each run's page under
    /// /run/RUN/
    #[arg(long, conflicts_with = "run")]
    pub campaign: Option<CampaignId>,
    /// Where the page is served, as HOST:PORT (port 0: any free port). The page has no access
    /// control: keep it on loopback, or behind a proxy that has
    #[arg(long, value_name = "HOST:PORT", default_value = DEFAULT_LISTEN)]
    pub http: String,
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    let session = args.connect.open().await.context("cannot reach the farm")?;
    let dashboard = match &args.campaign {
        Some(campaign) => {
            let dashboard = gaitfarm_dashboard::start_campaign(session.clone(), campaign.clone(), &args.http).await?;
            println!("dashboard of campaign {campaign} at http://{}/", dashboard.address);
            dashboard
        }
        None => {
            let dashboard = gaitfarm_dashboard::start(session.clone(), args.run.clone(), &args.http).await?;
            println!("dashboard of run {} at http://{}/", args.run, dashboard.address);
            dashboard
        }
    };
    tokio::select! {
        _ = dashboard.served => {}
        () = wait_for_stop_signal() => {}
    }
    let _ = tokio::time::timeout(Duration::from_secs(3), session.close()).await;
    Ok(())
}
