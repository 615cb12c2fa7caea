//! `gaitfarm dashboard`: a page in the browser that follows a run live (the fitness chart
//! growing point by point, the generation's evaluations with their terms, the workers and
//! robots and what each does, the best parameter sets, the run's state) and replays any
//! committed evaluation frame by frame with the camera's images.

mod board;
mod http;
mod presence;
mod replays;

use crate::run_follower::{self, RunView};
use anyhow::Context;
use board::Board;
use gaitfarm_protocol::RunId;
use gaitfarm_protocol::connect::ConnectArgs;
use gaitfarm_protocol::run_stream::{CommittedEvaluation, GenerationSummary, RunStatus};
use std::net::SocketAddr;
use zenoh::Session;

pub const DEFAULT_LISTEN: &str = "127.0.0.1:8047";

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub connect: ConnectArgs,
    /// The run to follow
    #[arg(long, default_value = "main")]
    pub run: RunId,
    /// Where the page is served (port 0: any free port). The page has no access control:
    /// keep it on loopback, or behind a proxy that has
    #[arg(long, default_value = DEFAULT_LISTEN)]
    pub listen: String,
}

/// The follower's events, onto the board.
struct OnBoard(Board);

impl RunView for OnBoard {
    fn evaluation(&mut self, evaluation: &CommittedEvaluation) {
        self.0.evaluation(evaluation);
    }
    fn generation(&mut self, summary: &GenerationSummary) {
        self.0.generation(summary);
    }
    fn status(&mut self, status: &RunStatus) {
        self.0.status(status);
    }
    fn config(&mut self, config: &serde_json::Value) {
        self.0.config(config);
    }
}

/// A dashboard being served.
pub struct Dashboard {
    pub address: SocketAddr,
    pub served: tokio::task::JoinHandle<()>,
}

/// Serves a dashboard of `run` on `listen`, following the run over `session`.
pub async fn start(session: Session, run: RunId, listen: &str) -> anyhow::Result<Dashboard> {
    let listener = tokio::net::TcpListener::bind(listen)
        .await
        .with_context(|| format!("the dashboard cannot listen on {listen}: choose another --listen address"))?;
    let address = listener.local_addr()?;
    if !address.ip().is_loopback() {
        tracing::warn!(%address, "the dashboard listens beyond loopback and has no access control");
    }
    let board = Board::default();
    let presence = presence::follow_presence(&session, &run, &board).await?;
    let follower_board = board.clone();
    let served = tokio::spawn(async move {
        let _presence = presence;
        let follow = async {
            match run_follower::follow(&session, &run, OnBoard(follower_board), std::future::pending()).await {
                Ok((_, status)) => {
                    tracing::info!(run = %status.run, "the run is finished; the dashboard keeps serving it")
                }
                Err(error) => tracing::error!(%error, "the dashboard cannot follow the run"),
            }
            std::future::pending::<()>().await
        };
        let serve = axum::serve(listener, http::router(board));
        tokio::select! {
            () = follow => {}
            result = serve => if let Err(error) = result {
                tracing::error!(%error, "the dashboard's web server stopped");
            }
        }
    });
    Ok(Dashboard { address, served })
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    let session = args.connect.open().await.context("cannot reach the farm")?;
    let dashboard = start(session.clone(), args.run.clone(), &args.listen).await?;
    println!("dashboard of run {} at http://{}/", args.run, dashboard.address);
    tokio::select! {
        _ = dashboard.served => {}
        () = crate::robot_sim::wait_for_stop_signal() => {}
    }
    let _ = tokio::time::timeout(std::time::Duration::from_secs(3), session.close()).await;
    Ok(())
}
