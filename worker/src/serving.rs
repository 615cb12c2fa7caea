//! The worker as a process: it claims a robot over zenoh (or simulates one in this process),
//! then takes evaluation jobs from the run's coordinator (or from any run of a campaign) until
//! the run (or campaign) is finished, publishing each fitness; or runs one job and prints its
//! outcome.
//!
//! Serving a run, a worker outlives its robot: a robot that stops answering or loses the claim
//! (robot-sim restarted, frozen, cut off) is claimed again, or any free one where none was
//! named, with backoff for as long as it takes, and the interrupted job is run again from its
//! start.

use crate::backoff::Backoff;
use crate::evaluation::{Job, Settings, evaluate};
use crate::job_loop::{JobLoopError, JobSource, Progress, work_for};
use crate::link::{Lockstep, Realtime, RobotLink};
use anyhow::bail;
use gaitfarm_protocol::{RobotId, keys};
use gaitfarm_robot::client::{Presence, RobotClient};
use std::time::Duration;
use zenoh::Session;
use zenoh::pubsub::Publisher;

/// Where a worker gets its robot and whose jobs it runs.
#[derive(Debug, Clone)]
pub struct WorkerOptions {
    /// Whose jobs to run: one run's, or any run's of a campaign.
    pub source: JobSource,
    /// The robot to claim; the first free one found if none.
    pub robot: Option<RobotId>,
    /// The robot runs in real time: drive it and read its frames instead of stepping it.
    pub realtime: bool,
    /// Simulate the robot in this process (the `in-process` feature) instead of claiming one.
    pub simulate_here: bool,
}

/// How long `--job` waits for a robot before it gives up.
const ONE_JOB_PATIENCE: Duration = Duration::from_secs(20);
/// Pauses between tries to claim a robot: from the first, doubling to the last.
const CLAIM_RETRY_FIRST: Duration = Duration::from_millis(200);
const CLAIM_RETRY_MAX: Duration = Duration::from_secs(5);

/// Claims the named robot, or the first free one seen; tries again with backoff until
/// `patience` runs out (forever without one).
pub async fn claim(
    session: &Session,
    presence: &Presence,
    wanted: Option<&RobotId>,
    patience: Option<Duration>,
) -> anyhow::Result<RobotClient> {
    let started = tokio::time::Instant::now();
    let mut backoff = Backoff::new(CLAIM_RETRY_FIRST, CLAIM_RETRY_MAX);
    loop {
        let candidates = match wanted {
            Some(robot) => vec![robot.clone()],
            None => robots_seen(session).await,
        };
        // A named robot always says why it was not claimed; with none named, this stands.
        let mut why = "no robot is on the network".to_owned();
        for robot in candidates {
            let claimed = match RobotClient::connect(session, presence, robot, Duration::from_secs(2)).await {
                Ok(client) => client.claim().await.map(|()| client),
                Err(error) => Err(error),
            };
            match claimed {
                Ok(client) => return Ok(client),
                Err(error) => why = error.to_string(),
            }
        }
        if patience.is_some_and(|p| started.elapsed() >= p) {
            bail!("no robot could be claimed within {:?} ({why}): is a robot-sim connected?", started.elapsed());
        }
        backoff.wait(|| tracing::info!(reason = why, "waiting for a robot to claim")).await;
    }
}

/// The robots whose liveliness tokens this session sees, in order.
async fn robots_seen(session: &Session) -> Vec<RobotId> {
    let mut robots = Vec::new();
    if let Ok(replies) = session.liveliness().get(keys::all_robots_alive()).timeout(Duration::from_secs(1)).await {
        while let Ok(reply) = replies.recv_async().await {
            if let Some(robot) = reply.result().ok().and_then(|s| keys::robot_from_alive_key(s.key_expr().as_str())) {
                robots.push(robot);
            }
        }
    }
    robots.sort();
    robots
}

/// What a worker holds while it works: its options, session, presence and fitness key.
pub struct Worker<'a> {
    pub options: &'a WorkerOptions,
    pub session: &'a Session,
    pub presence: &'a Presence,
    pub fitness: &'a Publisher<'static>,
}

impl Worker<'_> {
    /// Gets a robot (claimed over zenoh, or simulated here) and drives it: one job, or the
    /// run's jobs on a robot claimed again each time the last one went away.
    pub async fn work(&self, one_job: Option<(Job, Settings)>) -> anyhow::Result<()> {
        if self.options.simulate_here {
            return self.work_here(one_job).await;
        }
        let wanted = self.options.robot.as_ref();
        if let Some((job, settings)) = one_job {
            let client = claim(self.session, self.presence, wanted, Some(ONE_JOB_PATIENCE)).await?;
            let _keeper = client.keep_claimed();
            return match self.options.realtime {
                true => self.run_one(&mut Realtime::new(self.session, client).await?, &job, &settings).await,
                false => self.run_one(&mut Lockstep { client }, &job, &settings).await,
            };
        }
        let mut progress = Progress::default();
        loop {
            let client = claim(self.session, self.presence, wanted, None).await?;
            tracing::info!(robot = %client.robot(), "claimed");
            let _keeper = client.keep_claimed();
            let served = match self.options.realtime {
                true => match Realtime::new(self.session, client).await {
                    Ok(mut link) => self.serve_run(&mut link, &mut progress).await,
                    Err(error) => {
                        tracing::warn!(%error, "cannot follow the robot's frames; claiming again");
                        tokio::time::sleep(CLAIM_RETRY_MAX).await;
                        continue;
                    }
                },
                false => self.serve_run(&mut Lockstep { client }, &mut progress).await,
            };
            match served {
                Ok(()) => {
                    tracing::info!(jobs = progress.done, source = %self.options.source, "finished");
                    return Ok(());
                }
                Err(JobLoopError::RobotLost { job_id, source }) => {
                    tracing::warn!(job = job_id, error = %source, "the robot went away; claiming one again");
                    tokio::time::sleep(CLAIM_RETRY_FIRST).await;
                }
                Err(error) => return Err(error.into()),
            }
        }
    }

    #[cfg(feature = "in-process")]
    async fn work_here(&self, one_job: Option<(Job, Settings)>) -> anyhow::Result<()> {
        let mut link = crate::in_process::InProcess::new(gaitfarm_robot_sim::world::SolverSettings::PRODUCTION);
        match one_job {
            Some((job, settings)) => self.run_one(&mut link, &job, &settings).await,
            None => Ok(self.serve_run(&mut link, &mut Progress::default()).await?),
        }
    }

    #[cfg(not(feature = "in-process"))]
    async fn work_here(&self, _one_job: Option<(Job, Settings)>) -> anyhow::Result<()> {
        bail!("this worker was built without the in-process robot (the worker crate's `in-process` feature)")
    }

    async fn run_one(&self, link: &mut impl RobotLink, job: &Job, settings: &Settings) -> anyhow::Result<()> {
        let outcome = evaluate(link, job, settings, None).await?;
        let json = serde_json::to_string(&outcome)?;
        self.fitness.put(json.clone()).await.map_err(|e| anyhow::anyhow!("cannot publish the outcome: {e}"))?;
        println!("{json}");
        Ok(())
    }

    /// The coordinator's jobs until the run (or campaign) is finished, or until the robot goes.
    async fn serve_run(&self, link: &mut impl RobotLink, progress: &mut Progress) -> Result<(), JobLoopError> {
        let source = &self.options.source;
        tracing::info!(%source, "asking the coordinator for jobs");
        work_for(self.session, &self.presence.client, source, link, self.fitness, progress).await
    }
}
