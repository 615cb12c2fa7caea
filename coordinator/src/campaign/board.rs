//! What a campaign's coordinator serves: its evolution runs, then the races of their best sets.

use super::reevaluation::{Reevaluation, ReevaluationError};
use crate::evolution::run::{Run, RunError};
use crate::service::{Board, Published, Stream};
use gaitfarm_protocol::ClientId;
use gaitfarm_protocol::coordinator_to_worker::LeaseReply;
use gaitfarm_protocol::run_stream::Rejections;
use gaitfarm_protocol::worker_to_coordinator::JobResult;
use gaitfarm_scoring::settings::Settings;
use std::time::Instant;

pub enum CampaignBoard {
    Evolution(Box<Run>),
    Reevaluation(Box<Reevaluation>),
}

#[derive(Debug, thiserror::Error)]
pub enum CampaignBoardError {
    #[error(transparent)]
    Run(#[from] RunError),
    #[error(transparent)]
    Reevaluation(#[from] ReevaluationError),
}

impl CampaignBoard {
    /// The evolution run, if this is one.
    pub fn evolution(&self) -> Option<&Run> {
        match self {
            CampaignBoard::Evolution(run) => Some(run),
            CampaignBoard::Reevaluation(_) => None,
        }
    }
}

/// Calls `$method` on whichever board this is, its error made the campaign's.
macro_rules! either {
    ($self:expr, $board:ident => $call:expr) => {
        match $self {
            CampaignBoard::Evolution($board) => $call,
            CampaignBoard::Reevaluation($board) => $call,
        }
    };
}

impl Board for CampaignBoard {
    type Error = CampaignBoardError;

    fn lease(&mut self, worker: &ClientId, now: Instant) -> Result<LeaseReply<Settings>, CampaignBoardError> {
        either!(self, board => Ok(board.as_mut().lease(worker, now)?))
    }
    fn submit(&mut self, run: &str, result: &JobResult) -> Result<Published, CampaignBoardError> {
        either!(self, board => Ok(Board::submit(board.as_mut(), run, result)?))
    }
    fn worker_gone(&mut self, worker: &ClientId) -> Vec<String> {
        either!(self, board => Board::worker_gone(board.as_mut(), worker))
    }
    fn expire(&mut self, now: Instant) -> Vec<String> {
        either!(self, board => Board::expire(board.as_mut(), now))
    }
    fn is_finished(&self) -> bool {
        either!(self, board => Board::is_finished(board.as_ref()))
    }
    fn rejections(&mut self) -> &mut Rejections {
        either!(self, board => Board::rejections(board.as_mut()))
    }
    fn status_json(&self, run: &str, paused: Option<&str>) -> Vec<u8> {
        either!(self, board => Board::status_json(board.as_ref(), run, paused))
    }
    fn history_json(&self, run: &str, from: u64) -> Result<Vec<u8>, CampaignBoardError> {
        either!(self, board => Ok(Board::history_json(board.as_ref(), run, from)?))
    }
    fn recover(&mut self) -> Result<Vec<(Stream, Vec<u8>)>, CampaignBoardError> {
        either!(self, board => Ok(Board::recover(board.as_mut())?))
    }
}
