//! A page in the browser that follows a run live and replays any committed evaluation frame by
//! frame.
//!
//! It shows the fitness chart growing point by point, the generation's evaluations with their
//! terms, the workers and robots and what each does, the best parameter sets and the run's
//! state; a replay shows the camera's images too.

mod board;
mod http;
mod presence;
mod replays;

use anyhow::Context;
use board::Board;
use gaitfarm_coordinator::evolution::config::RunConfig;
use gaitfarm_coordinator::evolution::follower::{self as run_follower, RunView};
use gaitfarm_protocol::RunId;
use gaitfarm_protocol::run_stream::{CommittedEvaluation, GenerationSummary, RunStatus};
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

/// Serves a dashboard of `run` on `listen`, following the run over `session`.
pub async fn start(session: Session, run: RunId, listen: &str) -> anyhow::Result<Dashboard> {
    let listener = tokio::net::TcpListener::bind(listen)
        .await
        .with_context(|| format!("the dashboard cannot listen on {listen}: choose another page address"))?;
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
