//! A worker's life on a farm: ask the run's coordinator for a job, run it on the robot (an
//! evaluation, whose fitness is published at once, or a calibration measurement), hand in the
//! result until the coordinator confirms it is committed, and ask again, until the run is
//! finished. The worker keeps nothing between jobs.

use crate::arc_measurement::{MeasureError, MeasureSettings, measure_arc};
use crate::evaluation::{Job, Outcome, Settings, evaluate};
use crate::link::{LinkError, RobotLink};
use gaitfarm_protocol::connect::{RpcError, call};
use gaitfarm_protocol::coordinator_to_worker::{Lease, LeaseReply, ResultReply, Task};
use gaitfarm_protocol::worker_to_coordinator::{JobResult, LeaseRequest, TaskOutcome};
use gaitfarm_protocol::{ClientId, RunId, keys};
use std::time::{Duration, Instant};
use zenoh::Session;
use zenoh::pubsub::Publisher;

#[derive(Debug, thiserror::Error)]
pub enum JobLoopError {
    #[error("the robot failed during job {job_id}: {source}")]
    Robot { job_id: String, source: LinkError },
    #[error("the coordinator sent job {job_id} with settings this worker cannot use: {reason}")]
    Settings { job_id: String, reason: String },
    #[error(transparent)]
    Rpc(#[from] RpcError),
}

/// Longer than the coordinator holds a lease request for (5 s).
const LEASE_TIMEOUT: Duration = Duration::from_secs(10);
const RESULT_TIMEOUT: Duration = Duration::from_secs(10);
/// Pause before asking again when no coordinator answered.
const RETRY: Duration = Duration::from_millis(500);

/// How many jobs were done when the coordinator said the run is finished.
pub async fn work_for_run(
    session: &Session,
    worker: &ClientId,
    run: &RunId,
    robot: &mut impl RobotLink,
    fitness: &Publisher<'_>,
) -> Result<u64, JobLoopError> {
    let request = LeaseRequest { worker: worker.clone() };
    let lease_key = keys::run_lease(run);
    let mut settings_cache: Option<(String, Settings)> = None;
    let mut done = 0;
    let mut last_complaint: Option<Instant> = None;
    loop {
        let lease = match call::<_, LeaseReply>(session, &lease_key, &request, LEASE_TIMEOUT).await {
            Ok(LeaseReply::Job(lease)) => lease,
            Ok(LeaseReply::NoJobYet) => continue,
            Ok(LeaseReply::Finished) => return Ok(done),
            Err(RpcError::NoReply { .. }) => {
                if last_complaint.is_none_or(|t| t.elapsed() > Duration::from_secs(10)) {
                    tracing::info!(%run, "waiting for the run's coordinator");
                    last_complaint = Some(Instant::now());
                }
                tokio::time::sleep(RETRY).await;
                continue;
            }
            Err(error) => return Err(error.into()),
        };
        let leased_at = Instant::now();
        let robot_failed = |source| JobLoopError::Robot { job_id: lease.job_id.clone(), source };
        let outcome = match &lease.task {
            Task::Evaluate { job, settings_json } => {
                let settings = settings_for(&lease.job_id, job, settings_json, &mut settings_cache)?;
                tracing::info!(job = %lease.job_id, lease = lease.lease, "evaluating");
                let outcome = evaluate(robot, job, settings, None).await.map_err(robot_failed)?;
                publish_fitness(fitness, &outcome).await;
                TaskOutcome::Evaluated(outcome)
            }
            Task::MeasureArc(job) => {
                tracing::info!(job = %lease.job_id, lease = lease.lease, "measuring");
                match measure_arc(robot, job, &MeasureSettings::default()).await {
                    Ok(measured) => TaskOutcome::Measured(Some(measured)),
                    Err(MeasureError::Blind(end)) => {
                        tracing::warn!(job = %lease.job_id, end, "the pattern was out of sight; not measurable");
                        TaskOutcome::Measured(None)
                    }
                    Err(MeasureError::Link(source)) => return Err(robot_failed(source)),
                }
            }
        };
        hand_in(session, worker, run, &lease, outcome, leased_at).await?;
        done += 1;
    }
}

async fn publish_fitness(fitness: &Publisher<'_>, outcome: &Outcome) {
    match serde_json::to_vec(outcome) {
        Ok(json) => {
            if let Err(error) = fitness.put(json).await {
                tracing::warn!(%error, "cannot publish the fitness");
            }
        }
        Err(error) => tracing::warn!(%error, "cannot encode the fitness"),
    }
}

/// The lease's settings, parsed once per distinct settings text.
fn settings_for<'a>(
    job_id: &str,
    job: &Job,
    settings_json: &str,
    cache: &'a mut Option<(String, Settings)>,
) -> Result<&'a Settings, JobLoopError> {
    let bad = |reason: String| JobLoopError::Settings { job_id: job_id.to_owned(), reason };
    job.forward_gait.validate().map_err(|e| bad(format!("forward gait: {e}")))?;
    job.backward_gait.validate().map_err(|e| bad(format!("backward gait: {e}")))?;
    if cache.as_ref().is_none_or(|(text, _)| text != settings_json) {
        let settings: Settings = serde_json::from_str(settings_json).map_err(|e| bad(e.to_string()))?;
        settings.validate().map_err(|e| bad(e.to_string()))?;
        *cache = Some((settings_json.to_owned(), settings));
    }
    let Some((_, settings)) = cache.as_ref() else { unreachable!("filled above") };
    Ok(settings)
}

/// Sends the result until the coordinator answers; a coordinator that is restarting gets it
/// once it is back. Gives up when the lease is long over, since the job is someone else's then.
async fn hand_in(
    session: &Session,
    worker: &ClientId,
    run: &RunId,
    lease: &Lease,
    outcome: TaskOutcome,
    leased_at: Instant,
) -> Result<(), JobLoopError> {
    let result = JobResult { worker: worker.clone(), job_id: lease.job_id.clone(), lease: lease.lease, outcome };
    let key = keys::run_result(run);
    let give_up = Duration::from_secs_f64(2.0 * lease.deadline_s.clamp(1.0, 86_400.0));
    loop {
        match call::<_, ResultReply>(session, &key, &result, RESULT_TIMEOUT).await {
            Ok(ResultReply::Committed { seq }) => {
                tracing::info!(job = %lease.job_id, seq, "result committed");
                return Ok(());
            }
            Ok(ResultReply::AlreadyRecorded) => {
                tracing::info!(job = %lease.job_id, "the job was already recorded");
                return Ok(());
            }
            Ok(ResultReply::Refused { reason }) => {
                tracing::warn!(job = %lease.job_id, reason, "result refused");
                return Ok(());
            }
            Err(RpcError::NoReply { .. }) if leased_at.elapsed() < give_up => {
                tracing::info!(job = %lease.job_id, "no coordinator to take the result; retrying");
                tokio::time::sleep(RETRY).await;
            }
            Err(error) => return Err(error.into()),
        }
    }
}
