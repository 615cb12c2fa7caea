//! Requests a worker sends to its run's coordinator: pull the next job, hand in a result.

use crate::evaluation::Outcome;
use crate::ids::ClientId;
use crate::measurement::ArcMeasurement;
use serde::{Deserialize, Serialize};

/// Sent to `keys::run_lease` under the worker's own name: "give me a job". The coordinator may hold the query until a job
/// exists, so an idle worker learns of new work at once without polling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeaseRequest {
    pub worker: ClientId,
}

/// Sent to `keys::run_result` under the worker's own name: the outcome of a leased job. The reply comes only once the
/// result is committed to the run store (or known to be there already).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobResult {
    pub worker: ClientId,
    pub job_id: String,
    /// The lease this answers; results of expired leases are still accepted if the job is open.
    pub lease: u64,
    pub outcome: TaskOutcome,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum TaskOutcome {
    Evaluated(Outcome),
    /// `None`: the pattern was out of sight at one end, so the arc could not be measured.
    Measured(Option<ArcMeasurement>),
}
