//! Replays of committed evaluations, made on request and kept for a while: the job runs again
//! on a simulated robot in this process (off the async threads), which gives exactly the
//! committed evaluation, with its trajectory and every few frames the camera's image.

use gaitfarm_coordinator::evolution::config::RunConfig;
use gaitfarm_protocol::run_stream::CommittedEvaluation;
use gaitfarm_report::replay::{Replay, replay};
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use tokio::sync::Mutex as AsyncMutex;

/// Every how many frames a camera image is kept.
pub const CAMERA_EVERY: u64 = 3;
/// Replays kept in memory (a few MB each).
const KEPT: usize = 4;

/// The latest replays, by evaluation number, newest last.
type Kept = VecDeque<(u64, Arc<Replay>)>;

#[derive(Default, Clone)]
pub struct Replays {
    kept: Arc<Mutex<Kept>>,
    /// One replay is made at a time: each takes a core for about a second.
    making: Arc<AsyncMutex<()>>,
}

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("there is no committed evaluation {0} yet")]
    Unknown(u64),
    #[error("evaluation {0} has no job to run again (its coordinator's store is older than schema 4)")]
    NoJob(u64),
    #[error("the coordinator has not said how its run is scored yet; try again in a second")]
    NoConfig,
    #[error("the replay failed: {0:#}")]
    Failed(anyhow::Error),
}

impl Replays {
    fn find(&self, seq: u64) -> Option<Arc<Replay>> {
        let kept = self.kept.lock().ok()?;
        kept.iter().find(|(s, _)| *s == seq).map(|(_, r)| r.clone())
    }

    pub async fn get(
        &self,
        seq: u64,
        evaluation: Option<CommittedEvaluation>,
        config: Option<Box<RunConfig>>,
    ) -> Result<Arc<Replay>, ReplayError> {
        if let Some(replay) = self.find(seq) {
            return Ok(replay);
        }
        let evaluation = evaluation.ok_or(ReplayError::Unknown(seq))?;
        let job = evaluation.job.ok_or(ReplayError::NoJob(seq))?;
        let config = config.ok_or(ReplayError::NoConfig)?;
        let _making = self.making.lock().await;
        if let Some(replay) = self.find(seq) {
            return Ok(replay);
        }
        let made = tokio::task::spawn_blocking(move || -> anyhow::Result<Replay> {
            let runtime = tokio::runtime::Builder::new_current_thread().build()?;
            runtime.block_on(replay(&job, &config.scoring, CAMERA_EVERY))
        })
        .await
        .map_err(|e| ReplayError::Failed(anyhow::anyhow!("the replay thread failed: {e}")))?
        .map_err(ReplayError::Failed)?;
        let made = Arc::new(made);
        if let Ok(mut kept) = self.kept.lock() {
            if kept.len() >= KEPT {
                kept.pop_front();
            }
            kept.push_back((seq, made.clone()));
        }
        Ok(made)
    }
}
