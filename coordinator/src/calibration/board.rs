//! A calibration served to a farm: each phase's measurements are leased to workers like
//! evaluations are (pull, deadline, liveliness), every result is stored before it is
//! acknowledged, and the next phase opens when one is complete.

use super::run::{CalibrationRun, MeasureId, Phase};
use super::store::CalibrationStore;
use crate::leases::{Leases, not_a_lease_holder};
use crate::service::{Board, Published, Stream};
use crate::sqlite::StoreError;
use gaitfarm_protocol::ClientId;
use gaitfarm_protocol::coordinator_to_worker::{Lease, LeaseReply, ResultReply, Task};
use gaitfarm_protocol::measurement::{ArcJob, ArcMeasurement};
use gaitfarm_protocol::run_stream::Rejections;
use gaitfarm_protocol::worker_to_coordinator::{JobResult, TaskOutcome};
use gaitfarm_scoring::settings::Settings;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::time::{Duration, Instant};

/// Seconds a worker has for one measurement (a few simulated seconds).
const LEASE_S: f64 = 60.0;

pub struct CalibrationBoard {
    calibration: CalibrationRun,
    store: CalibrationStore,
    leases: Leases,
    /// The open phase's jobs by job id.
    open: HashMap<String, (MeasureId, ArcJob)>,
    rejected: Rejections,
}

/// The status published after every measurement.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CalibrationStatus {
    pub run: String,
    pub finished: bool,
    pub phase: Phase,
    pub phase_done: usize,
    pub phase_jobs: usize,
    /// The mean speed error of each round so far.
    pub errors: Vec<f64>,
    /// What this coordinator turned away since it started.
    pub rejected: Rejections,
    /// Why the calibration is paused (its store cannot write), while it is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub paused: Option<String>,
}

#[derive(Serialize)]
struct MeasurementMessage<'a> {
    id: &'a MeasureId,
    measurement: Option<&'a ArcMeasurement>,
}

fn job_id(id: &MeasureId) -> String {
    serde_json::to_string(id).unwrap_or_default()
}

impl CalibrationBoard {
    /// Serves `calibration` (already replayed from `store` when resuming).
    pub fn new(calibration: CalibrationRun, store: CalibrationStore) -> Result<Self, StoreError> {
        let mut board = Self {
            calibration,
            store,
            leases: Leases::default(),
            open: HashMap::new(),
            rejected: Rejections::default(),
        };
        board.open_phase();
        for job_id in board.open.keys() {
            for (lease, worker) in board.store.database().leases_of(job_id)? {
                board.leases.restore(job_id, lease, worker);
            }
        }
        Ok(board)
    }

    pub fn calibration(&self) -> &CalibrationRun {
        &self.calibration
    }

    pub fn into_calibration(self) -> CalibrationRun {
        self.calibration
    }

    fn open_phase(&mut self) {
        let jobs = self.calibration.open_jobs();
        self.leases.open(jobs.iter().map(|(id, _)| job_id(id)));
        self.open = jobs.into_iter().map(|(id, job)| (job_id(&id), (id, job))).collect();
    }

    fn status(&self, run: &str, paused: Option<&str>) -> Vec<u8> {
        let jobs = self.calibration.jobs().len();
        let status = CalibrationStatus {
            run: run.to_owned(),
            finished: self.calibration.phase() == Phase::Done,
            phase: self.calibration.phase(),
            phase_done: jobs - self.calibration.remaining(),
            phase_jobs: jobs,
            errors: self.calibration.errors().to_vec(),
            rejected: self.rejected,
            paused: paused.map(String::from),
        };
        serde_json::to_vec(&status).unwrap_or_default()
    }
}

impl Board for CalibrationBoard {
    type Error = StoreError;

    fn lease(&mut self, worker: &ClientId, now: Instant) -> Result<LeaseReply<Settings>, StoreError> {
        if self.calibration.phase() == Phase::Done {
            return Ok(LeaseReply::Finished);
        }
        let Some(granted) = self.leases.grant(worker, now, Duration::from_secs_f64(LEASE_S)) else {
            return Ok(LeaseReply::NoJobYet);
        };
        if let Err(error) = self.store.database().record_lease(&granted.job_id, granted.lease, worker) {
            self.leases.revoke(&granted);
            return Err(error);
        }
        let Some((_, job)) = self.open.get(&granted.job_id) else {
            unreachable!("the lease table holds only the open phase's jobs")
        };
        Ok(LeaseReply::Job(Box::new(Lease {
            job_id: granted.job_id,
            lease: granted.lease,
            deadline_s: LEASE_S,
            task: Task::MeasureArc(Box::new(job.clone())),
        })))
    }

    fn submit(&mut self, _run: &str, result: &JobResult) -> Result<Published, StoreError> {
        let reply = |reply| Published { reply, messages: Vec::new(), store_failed: None };
        let Some((id, _)) = self.open.get(&result.job_id) else {
            let known = serde_json::from_str::<MeasureId>(&result.job_id).ok();
            if let Some(id) = known
                && self.store.has(&id)?
            {
                return Ok(reply(ResultReply::AlreadyRecorded));
            }
            return Ok(reply(ResultReply::Refused { reason: format!("{} is not an open measurement", result.job_id) }));
        };
        let id = *id;
        if !self.leases.is_open(&result.job_id) {
            return Ok(reply(ResultReply::AlreadyRecorded));
        }
        if !self.leases.was_granted(&result.job_id, result.lease, &result.worker) {
            return Ok(reply(ResultReply::Refused { reason: not_a_lease_holder(result) }));
        }
        let TaskOutcome::Measured(measurement) = &result.outcome else {
            self.leases.requeue(&result.job_id);
            return Ok(reply(ResultReply::Refused { reason: "a measurement was asked for".into() }));
        };
        let finite = |m: &ArcMeasurement| {
            [m.measured.forward_mm_s, m.measured.left_mm_s, m.measured.turn_rad_s, m.walked_s]
                .iter()
                .all(|v| v.is_finite())
        };
        if measurement.as_ref().is_some_and(|m| !finite(m)) {
            self.leases.requeue(&result.job_id);
            return Ok(reply(ResultReply::Refused { reason: "the measurement holds a NaN or infinite number".into() }));
        }
        // Closed only once stored: a store that fails leaves the job as it was.
        let Some(seq) = self.store.record(&id, measurement.as_ref())? else {
            self.leases.close(&result.job_id);
            return Ok(reply(ResultReply::AlreadyRecorded));
        };
        self.leases.close(&result.job_id);
        let phase = self.calibration.phase();
        self.calibration.submit(id, *measurement);
        if self.calibration.phase() != phase {
            tracing::info!(phase = ?self.calibration.phase(), errors = ?self.calibration.errors(), "calibration phase complete");
            self.open_phase();
        }
        let message =
            serde_json::to_vec(&MeasurementMessage { id: &id, measurement: measurement.as_ref() }).unwrap_or_default();
        Ok(Published {
            reply: ResultReply::Committed { seq },
            messages: vec![(Stream::Measurements, message)],
            store_failed: None,
        })
    }

    fn worker_gone(&mut self, worker: &ClientId) -> Vec<String> {
        self.leases.worker_gone(worker)
    }

    fn expire(&mut self, now: Instant) -> Vec<String> {
        self.leases.expire(now)
    }

    fn is_finished(&self) -> bool {
        self.calibration.phase() == Phase::Done
    }

    fn rejections(&mut self) -> &mut Rejections {
        &mut self.rejected
    }

    fn status_json(&self, run: &str, paused: Option<&str>) -> Vec<u8> {
        self.status(run, paused)
    }

    fn recover(&mut self) -> Result<Vec<(Stream, Vec<u8>)>, StoreError> {
        self.store.database().check_room()?;
        Ok(Vec::new())
    }
    fn history_json(&self, _run: &str, from: u64) -> Result<Vec<u8>, StoreError> {
        let all = self.store.measurements()?;
        let messages: Vec<MeasurementMessage> = all
            .iter()
            .skip(from.saturating_sub(1) as usize)
            .map(|(id, m)| MeasurementMessage { id, measurement: m.as_ref() })
            .collect();
        Ok(serde_json::to_vec(&messages).unwrap_or_default())
    }
}
