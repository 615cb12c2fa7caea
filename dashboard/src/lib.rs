//! A page in the browser that follows a run live and replays any committed evaluation frame by
//! frame; or a campaign: its runs with their progress and best fitness, each run's own page a
//! click away.
//!
//! A run's page shows the fitness chart growing point by point, the generation's evaluations
//! with their terms, the workers and robots and what each does, the best parameter sets gene by
//! gene beside the known set, and the run's state; a replay shows the camera's images too.

mod board;
mod campaign;
mod http;
mod presence;
mod replays;

use anyhow::Context;
use board::Board;
use gaitfarm_coordinator::evolution::config::RunConfig;
use gaitfarm_coordinator::evolution::follower::{self as run_follower, RunView};
use gaitfarm_protocol::run_stream::{CommittedEvaluation, GenerationSummary, RunStatus};
use gaitfarm_protocol::{CampaignId, RunId};
use std::net::SocketAddr;
use zenoh::Session;

pub const DEFAULT_LISTEN: &str = "127.0.0.1:8047";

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
    fn config(&mut self, config: &RunConfig) {
        self.0.config(config);
    }
}

/// A dashboard being served.
pub struct Dashboard {
    pub address: SocketAddr,
    pub served: tokio::task::JoinHandle<()>,
}

/// A run's board, kept up to date from the farm for as long as the returned task runs.
async fn follow_run(session: &Session, run: &RunId) -> anyhow::Result<(Board, tokio::task::JoinHandle<()>)> {
    let board = Board::default();
    let presence = presence::follow_presence(session, run, &board).await?;
    let (session, run, follower_board) = (session.clone(), run.clone(), board.clone());
    let following = tokio::spawn(async move {
        let _presence = presence;
        match run_follower::follow(&session, &run, OnBoard(follower_board), std::future::pending()).await {
            Ok((_, status)) => tracing::info!(run = %status.run, "the run is finished; the dashboard keeps serving it"),
            Err(error) => tracing::error!(%error, %run, "the dashboard cannot follow the run"),
        }
        std::future::pending::<()>().await
    });
    Ok((board, following))
}

async fn bind(listen: &str) -> anyhow::Result<tokio::net::TcpListener> {
    let listener = tokio::net::TcpListener::bind(listen)
        .await
        .with_context(|| format!("the dashboard cannot listen on {listen}: choose another page address"))?;
    let address = listener.local_addr()?;
    if !address.ip().is_loopback() {
        tracing::warn!(%address, "the dashboard listens beyond loopback and has no access control");
    }
    Ok(listener)
}

fn serve(listener: tokio::net::TcpListener, router: axum::Router, keep: impl Send + 'static) -> Dashboard {
    let address = listener.local_addr().unwrap_or_else(|_| SocketAddr::from(([127, 0, 0, 1], 0)));
    let served = tokio::spawn(async move {
        let _keep = keep;
        if let Err(error) = axum::serve(listener, router).await {
            tracing::error!(%error, "the dashboard's web server stopped");
        }
    });
    Dashboard { address, served }
}

/// Serves a dashboard of `run` on `listen`, following the run over `session`.
pub async fn start(session: Session, run: RunId, listen: &str) -> anyhow::Result<Dashboard> {
    let listener = bind(listen).await?;
    let (board, following) = follow_run(&session, &run).await?;
    Ok(serve(listener, http::run_router(board), AbortOnDrop(following)))
}

/// Serves a dashboard of `campaign` on `listen`: the campaign's page, and each run's page,
/// whose run is followed from the first visit on.
pub async fn start_campaign(session: Session, campaign: CampaignId, listen: &str) -> anyhow::Result<Dashboard> {
    let listener = bind(listen).await?;
    let pages = campaign::Campaign::follow(session, &campaign).await?;
    Ok(serve(listener, http::campaign_router(pages), ()))
}

/// A task stopped when its handle is dropped.
struct AbortOnDrop(tokio::task::JoinHandle<()>);

impl Drop for AbortOnDrop {
    fn drop(&mut self) {
        self.0.abort();
    }
}
