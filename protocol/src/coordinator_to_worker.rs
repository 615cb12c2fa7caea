//! The coordinator's answers to a worker's requests.

use crate::evaluation::Job;
use crate::measurement::ArcJob;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum LeaseReply {
    Job(Box<Lease>),
    /// Nothing to hand out now (every open job is leased); ask again.
    NoJobYet,
    /// The run has ended: the worker may stop.
    Finished,
}

/// One evaluation job, leased to one worker until a deadline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Lease {
    /// Names the evaluation within its run, e.g. `g3-f12-b17`; a result is recorded once per id.
    pub job_id: String,
    /// Unique per lease: the same job leased again after a timeout gets a new number.
    pub lease: u64,
    /// Seconds the worker has to hand in the result before the job is leased to another.
    pub deadline_s: f64,
    pub task: Task,
}

/// What a job asks of a worker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Task {
    /// An evaluation run, with the run's scoring settings (course, weights, controller) as
    /// JSON as for `gaitfarm eval --settings`, so that a worker needs no configuration.
    Evaluate { job: Box<Job>, settings_json: String },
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
}
