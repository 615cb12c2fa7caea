//! `gaitfarm router`: zenoh's router inside the gaitfarm binary, so that a farm over several
//! hosts needs nothing else installed. It carries no gaitfarm logic: every role connects to
//! it, and routers of several sites connect to each other with `--connect`.

use anyhow::{Context, bail};
use gaitfarm_net::connect::{ConnectArgs, ConnectError, DEFAULT_ROUTER, Mode};
use std::time::Duration;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Where to listen [default: tcp/127.0.0.1:7447, this host only; tcp/0.0.0.0:7447 opens
    /// it to the network]. --connect joins another router
    #[command(flatten)]
    pub connect: ConnectArgs,
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    let mut connect = args.connect;
    match connect.mode {
        None | Some(Mode::Router) => connect.mode = Some(Mode::Router),
        Some(other) => bail!("gaitfarm router is always a zenoh router; --mode {other:?} is for the other roles"),
    }
    if connect.listen.is_empty() && connect.zenoh_config.is_none() {
        connect.listen.push(DEFAULT_ROUTER.to_owned());
    }
    let listen =
        if connect.listen.is_empty() { "the configured endpoints".to_owned() } else { connect.listen.join(", ") };
    let session = match connect.open().await {
        Ok(session) => session,
        Err(error @ ConnectError::Open(_)) => {
            return Err(error).with_context(|| format!("cannot listen on {listen}: is another router there?"));
        }
        Err(error) => return Err(error.into()),
    };
    tracing::info!(listen, zid = %session.zid(), "router serving");
    gaitfarm_cli::stop_signal::wait_for_stop_signal().await;
    tracing::info!("router stopping");
    if tokio::time::timeout(Duration::from_secs(3), session.close()).await.is_err() {
        tracing::warn!("the zenoh session did not close within 3 s");
    }
    Ok(())
}
