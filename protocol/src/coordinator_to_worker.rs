//! The coordinator's answers to a worker's requests.
//!
//! A job carries the run's scoring settings, typed as the scoring crate defines them
//! (`gaitfarm_scoring::settings::Settings`): this crate fixes the messages' shape with
//! `Scoring` as a parameter, so that it needs no scoring of its own.

use crate::evaluation::Job;
use crate::ids::RunId;
use crate::measurement::ArcJob;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum LeaseReply<Scoring> {
    Job(Box<Lease<Scoring>>),
    /// Nothing to hand out now (every open job is leased); ask again.
    NoJobYet,
    /// The run has ended: the worker may stop.
    Finished,
    /// The coordinator cannot store a lease or a result now (its disk is full, say): it hands
    /// out nothing until it can; ask again later.
    Paused {
        reason: String,
    },
    /// The request named another worker than the key it came on (`keys::run_lease`): a worker
    /// asks under its own name only. Nothing was leased.
    Refused {
        reason: String,
    },
}

/// The answer to a lease request on `keys::campaign_lease`: a job of one of the campaign's
/// runs, handed in on that run's own result key, or why there is none.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum CampaignLeaseReply<Scoring> {
    Job {
        run: RunId,
        lease: Box<Lease<Scoring>>,
    },
    /// No run has a job to hand out now; ask again.
    NoJobYet,
    /// Every run of the campaign has ended.
    Finished,
    /// Every unfinished run is paused (its store cannot write); ask again later.
    Paused {
        reason: String,
    },
    /// The request named another worker than its key; nothing was leased.
    Refused {
        reason: String,
    },
}

/// One evaluation job, leased to one worker until a deadline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Lease<Scoring> {
    /// Names the evaluation within its run, e.g. `g3-f12-b17`; a result is recorded once per id.
    pub job_id: String,
    /// Unique per lease: the same job leased again after a timeout gets a new number.
    pub lease: u64,
    /// Seconds the worker has to hand in the result before the job is leased to another.
    pub deadline_s: f64,
    pub task: Task<Scoring>,
}

/// What a job asks of a worker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Task<Scoring> {
    /// An evaluation run, with the run's scoring settings (course, weights, controller), so
    /// that a worker needs no configuration.
    Evaluate { job: Box<Job>, scoring: Box<Scoring> },
    /// A calibration measurement of one arc.
    MeasureArc(Box<ArcJob>),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ResultReply {
    /// Committed to the run store as evaluation number `seq`.
    Committed { seq: u64 },
    /// The job was already recorded (a duplicate or a late result): nothing changed.
    AlreadyRecorded,
    /// Not a job of this run's current generation, or an invalid outcome; nothing stored.
    Refused { reason: String },
    /// The store could not take it now: nothing changed; keep the result and hand it in again.
    NotStored { reason: String },
}
