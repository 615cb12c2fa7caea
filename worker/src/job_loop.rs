//! A worker's life on a farm: ask the run's coordinator for a job (or the campaign's, for a
//! job of any of its runs), run it on the robot (an evaluation, whose fitness is published at
//! once, or a calibration measurement), hand in the result to its run until the coordinator
//! confirms it is committed, and ask again, until the run (or every run of the campaign) is
//! finished. The worker keeps nothing between jobs.
//!
//! Nothing the worker can outlive ends the loop: a coordinator that does not answer (stopped,
//! restarting, cut off) or cannot store (a full disk) is asked again with backoff, a finished
//! result is kept until it is committed, and a robot that goes away mid-job hands the job back to the caller
//! ([`JobLoopError::RobotLost`]), which claims a robot again and passes the job in to be run
//! from its start: its seed makes the rerun the same.

use crate::arc_measurement::{MeasureError, MeasureSettings, measure_arc};
use crate::backoff::Backoff;
use crate::evaluation::{Job, Outcome, Settings, evaluate};
use crate::link::{LinkError, RobotLink};
use gaitfarm_net::connect::{RpcError, call};
use gaitfarm_protocol::coordinator_to_worker::{CampaignLeaseReply, Lease, LeaseReply, ResultReply, Task};
use gaitfarm_protocol::worker_to_coordinator::{JobResult, LeaseRequest, TaskOutcome};
use gaitfarm_protocol::{CampaignId, ClientId, RunId, keys};
use std::time::{Duration, Instant};
use zenoh::Session;
use zenoh::pubsub::Publisher;

#[derive(Debug, thiserror::Error)]
pub enum JobLoopError {
    #[error("the robot went away during job {job_id}: {source}")]
    RobotLost { job_id: String, source: LinkError },
    #[error("the robot refused job {job_id}: {source}")]
    Robot { job_id: String, source: LinkError },
    #[error("the coordinator sent job {job_id} with settings this worker cannot use: {reason}")]
    Settings { job_id: String, reason: String },
    #[error("the coordinator of {source_of_jobs} refused this worker: {reason}")]
    Refused { source_of_jobs: JobSource, reason: String },
    #[error(transparent)]
    Rpc(#[from] RpcError),
}

/// Longer than the coordinator holds a lease request for (5 s).
const LEASE_TIMEOUT: Duration = Duration::from_secs(10);
const RESULT_TIMEOUT: Duration = Duration::from_secs(10);
/// Pauses before asking a coordinator that did not answer again: from the first, doubling to
/// the last.
const RETRY_FIRST: Duration = Duration::from_millis(500);
const RETRY_MAX: Duration = Duration::from_secs(5);

/// Whether an error talking to the coordinator is worth waiting out: no answer, or a session
/// that lost its links for now. A malformed exchange (another protocol version) is not.
fn coordinator_unreachable(error: &RpcError) -> bool {
    matches!(error, RpcError::NoReply { .. } | RpcError::Zenoh { .. })
}

/// Whose jobs a worker runs: one run's, or those of every run of a campaign.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum JobSource {
    Run(RunId),
    Campaign(CampaignId),
}

impl std::fmt::Display for JobSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            JobSource::Run(run) => write!(f, "run {run}"),
            JobSource::Campaign(campaign) => write!(f, "campaign {campaign}"),
        }
    }
}

/// A job and the run it belongs to, where its result is handed in.
#[derive(Debug, Clone)]
pub struct RunLease {
    pub run: RunId,
    pub lease: Lease<Settings>,
}

/// A worker's part of a run or campaign, carried over from one robot to the next.
#[derive(Debug, Default)]
pub struct Progress {
    /// Jobs whose results were handed in.
    pub done: u64,
    /// A job whose robot went away during it, to be run again from its start.
    pub interrupted: Option<RunLease>,
}

/// Works until the coordinator says the run (or every run of the campaign) is finished. A job
/// interrupted by a robot that went away is left in `progress` for the next call, which runs
/// it first.
pub async fn work_for(
    session: &Session,
    worker: &ClientId,
    source: &JobSource,
    robot: &mut impl RobotLink,
    fitness: &Publisher<'_>,
    progress: &mut Progress,
) -> Result<(), JobLoopError> {
    let request = LeaseRequest { worker: worker.clone() };
    let mut checked: Option<Settings> = None;
    loop {
        let leased = match progress.interrupted.take() {
            Some(leased) => {
                tracing::info!(job = %leased.lease.job_id, run = %leased.run, "running the interrupted job again from its start");
                leased
            }
            None => match ask_for_job(session, worker, source, &request).await? {
                Some(leased) => leased,
                None => return Ok(()),
            },
        };
        let leased_at = Instant::now();
        let outcome = match run_task(robot, &leased, fitness, &mut checked).await {
            Ok(outcome) => outcome,
            Err(JobLoopError::RobotLost { job_id, source }) => {
                progress.interrupted = Some(leased);
                return Err(JobLoopError::RobotLost { job_id, source });
            }
            Err(error) => return Err(error),
        };
        hand_in(session, worker, &leased, outcome, leased_at).await?;
        progress.done += 1;
    }
}

/// What a lease request got, whichever key it went to.
enum Answer {
    Job(Box<RunLease>),
    NoJobYet,
    Finished,
    Paused(String),
    Refused(String),
}

/// Asks `source`'s coordinator once for a job.
async fn ask_once(
    session: &Session,
    worker: &ClientId,
    source: &JobSource,
    request: &LeaseRequest,
) -> Result<Answer, RpcError> {
    Ok(match source {
        JobSource::Run(run) => {
            match call::<_, LeaseReply<Settings>>(session, &keys::run_lease(run, worker), request, LEASE_TIMEOUT)
                .await?
            {
                LeaseReply::Job(lease) => Answer::Job(Box::new(RunLease { run: run.clone(), lease: *lease })),
                LeaseReply::NoJobYet => Answer::NoJobYet,
                LeaseReply::Finished => Answer::Finished,
                LeaseReply::Paused { reason } => Answer::Paused(reason),
                LeaseReply::Refused { reason } => Answer::Refused(reason),
            }
        }
        JobSource::Campaign(campaign) => {
            let key = keys::campaign_lease(campaign, worker);
            match call::<_, CampaignLeaseReply<Settings>>(session, &key, request, LEASE_TIMEOUT).await? {
                CampaignLeaseReply::Job { run, lease } => Answer::Job(Box::new(RunLease { run, lease: *lease })),
                CampaignLeaseReply::NoJobYet => Answer::NoJobYet,
                CampaignLeaseReply::Finished => Answer::Finished,
                CampaignLeaseReply::Paused { reason } => Answer::Paused(reason),
                CampaignLeaseReply::Refused { reason } => Answer::Refused(reason),
            }
        }
    })
}

/// The next job, or `None` once the run (or campaign) is finished; waits out a coordinator
/// that does not answer.
async fn ask_for_job(
    session: &Session,
    worker: &ClientId,
    source: &JobSource,
    request: &LeaseRequest,
) -> Result<Option<RunLease>, JobLoopError> {
    let mut backoff = Backoff::new(RETRY_FIRST, RETRY_MAX);
    loop {
        match ask_once(session, worker, source, request).await {
            Ok(Answer::Job(leased)) => return Ok(Some(*leased)),
            Ok(Answer::NoJobYet) => backoff.reset(),
            Ok(Answer::Finished) => return Ok(None),
            Ok(Answer::Paused(reason)) => {
                backoff.wait(|| tracing::warn!(%source, reason, "the coordinator hands out no job for now")).await;
            }
            Ok(Answer::Refused(reason)) => {
                return Err(JobLoopError::Refused { source_of_jobs: source.clone(), reason });
            }
            Err(error) if coordinator_unreachable(&error) => {
                backoff.wait(|| tracing::info!(%source, %error, "waiting for the coordinator")).await;
            }
            Err(error) => return Err(error.into()),
        }
    }
}

/// Runs one leased task on the robot; a robot that went away is told apart from one that
/// refused the job.
async fn run_task(
    robot: &mut impl RobotLink,
    leased: &RunLease,
    fitness: &Publisher<'_>,
    checked: &mut Option<Settings>,
) -> Result<TaskOutcome, JobLoopError> {
    let lease = &leased.lease;
    let robot_failed = |source: LinkError| match source.is_robot_lost() {
        true => JobLoopError::RobotLost { job_id: lease.job_id.clone(), source },
        false => JobLoopError::Robot { job_id: lease.job_id.clone(), source },
    };
    match &lease.task {
        Task::Evaluate { job, scoring } => {
            check_task(&lease.job_id, job, scoring, checked)?;
            let settings = scoring.as_ref();
            tracing::info!(job = %lease.job_id, run = %leased.run, lease = lease.lease, "evaluating");
            let outcome = evaluate(robot, job, settings, None).await.map_err(robot_failed)?;
            publish_fitness(fitness, &outcome).await;
            Ok(TaskOutcome::Evaluated(outcome))
        }
        Task::MeasureArc(job) => {
            tracing::info!(job = %lease.job_id, run = %leased.run, lease = lease.lease, "measuring");
            match measure_arc(robot, job, &MeasureSettings::default()).await {
                Ok(measured) => Ok(TaskOutcome::Measured(Some(measured))),
                Err(MeasureError::Blind(end)) => {
                    tracing::warn!(job = %lease.job_id, end, "the pattern was out of sight; not measurable");
                    Ok(TaskOutcome::Measured(None))
                }
                Err(MeasureError::Link(source)) => Err(robot_failed(source)),
            }
        }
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

/// Checks a job and its scoring settings before running it: the gaits within their bounds,
/// the settings valid (checked once per distinct settings, the last kept in `checked`).
fn check_task(job_id: &str, job: &Job, scoring: &Settings, checked: &mut Option<Settings>) -> Result<(), JobLoopError> {
    let bad = |reason: String| JobLoopError::Settings { job_id: job_id.to_owned(), reason };
    job.forward_gait.validate().map_err(|e| bad(format!("forward gait: {e}")))?;
    job.backward_gait.validate().map_err(|e| bad(format!("backward gait: {e}")))?;
    if checked.as_ref() != Some(scoring) {
        scoring.validate().map_err(|e| bad(e.to_string()))?;
        *checked = Some(scoring.clone());
    }
    Ok(())
}

/// Sends the result until the coordinator answers, however long that takes: a coordinator
/// that is restarting or cut off gets it once it is back, and takes it if the job is still
/// open (whoever ran it: the job's seed makes every run of it the same).
async fn hand_in(
    session: &Session,
    worker: &ClientId,
    leased: &RunLease,
    outcome: TaskOutcome,
    leased_at: Instant,
) -> Result<(), JobLoopError> {
    let lease = &leased.lease;
    let result = JobResult { worker: worker.clone(), job_id: lease.job_id.clone(), lease: lease.lease, outcome };
    let key = keys::run_result(&leased.run, worker);
    let mut backoff = Backoff::new(RETRY_FIRST, RETRY_MAX);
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
            Ok(ResultReply::NotStored { reason }) => {
                backoff
                    .wait(|| tracing::warn!(job = %lease.job_id, reason, "the coordinator cannot store the result yet; keeping it"))
                    .await;
            }
            Err(error) if coordinator_unreachable(&error) => {
                let held_s = leased_at.elapsed().as_secs();
                backoff
                    .wait(
                        || tracing::info!(job = %lease.job_id, held_s, "no coordinator to take the result; keeping it"),
                    )
                    .await;
            }
            Err(error) => return Err(error.into()),
        }
    }
}
