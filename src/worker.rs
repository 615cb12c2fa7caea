//! `gaitfarm worker`: claims a robot over zenoh (or simulates one in this process), then takes
//! evaluation jobs from the run's coordinator until the run is finished, publishing each
//! fitness. With `--job FILE` it runs that one job instead and prints its outcome.
//!
//! Serving a run, a worker outlives its robot: a robot that stops answering or loses the claim
//! (robot-sim restarted, frozen, cut off) is claimed again, or any free one where none was
//! named, with backoff for as long as it takes, and the interrupted job is run again from its
//! start.

use crate::input_file::{check, read_json};
use anyhow::bail;
use gaitfarm_protocol::connect::{ConnectArgs, stream_publisher};
use gaitfarm_protocol::{ClientId, RobotId, RunId, keys};
use gaitfarm_robot_sim::client::{Presence, RobotClient};
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::backoff::Backoff;
use gaitfarm_worker::evaluation::{Job, Settings, evaluate};
use gaitfarm_worker::job_loop::{JobLoopError, Progress, work_for_run};
use gaitfarm_worker::link::{InProcess, Lockstep, Realtime, RobotLink};
use std::path::Path;
use std::time::Duration;
use zenoh::Session;
use zenoh::pubsub::Publisher;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub connect: ConnectArgs,
    /// The run whose coordinator hands out the jobs
    #[arg(long, default_value = "main")]
    pub run: RunId,
    /// Run this one job instead of serving a coordinator, and print its outcome as JSON:
    /// {"forward_gait": {...}, "backward_gait": {...}, "seed": 1, "surface": "Carpet"};
    /// "known" runs the known gait for both parts with --seed
    #[arg(long, value_name = "FILE|known")]
    pub job: Option<std::path::PathBuf>,
    /// Seed of `--job known`
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Simulate the robot in this process instead of claiming one over zenoh
    #[arg(long, conflicts_with_all = ["robot", "realtime"])]
    pub simulate_here: bool,
    /// The robot to claim [default: the first free one found]
    #[arg(long)]
    pub robot: Option<RobotId>,
    /// The robot runs in real time (robot-sim --realtime, or a real robot): drive it and read
    /// its published frames instead of stepping it
    #[arg(long)]
    pub realtime: bool,
    /// Scoring settings of `--job` as JSON, as for `gaitfarm eval --settings` (a coordinator
    /// sends its run's own)
    #[arg(long, value_name = "FILE", requires = "job")]
    pub settings: Option<std::path::PathBuf>,
    /// This worker's name on the network [default: worker-PID]
    #[arg(long)]
    pub name: Option<ClientId>,
}

fn load_job(path: &Path, seed: u64) -> anyhow::Result<Job> {
    if path == Path::new("known") {
        let gait = gaitfarm_protocol::known_gait::known_gait();
        return Ok(Job {
            forward_gait: gait,
            backward_gait: gait,
            seed,
            surface: gaitfarm_protocol::client_to_robot::Surface::Carpet,
            always_run_backward: false,
        });
    }
    let job: Job = read_json(path, "a job", " (see gaitfarm worker --help)")?;
    check(path, job.forward_gait.validate().map_err(|e| format!("the forward gait: {e}")))?;
    check(path, job.backward_gait.validate().map_err(|e| format!("the backward gait: {e}")))?;
    Ok(job)
}

/// How long `--job` waits for a robot before it gives up.
const ONE_JOB_PATIENCE: Duration = Duration::from_secs(20);
/// Pauses between tries to claim a robot: from the first, doubling to the last.
const CLAIM_RETRY_FIRST: Duration = Duration::from_millis(200);
const CLAIM_RETRY_MAX: Duration = Duration::from_secs(5);

/// Claims the named robot, or the first free one seen; tries again with backoff until
/// `patience` runs out (forever without one).
async fn claim(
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

pub async fn run(args: Args) -> anyhow::Result<()> {
    let one_job = match &args.job {
        Some(path) => Some((load_job(path, args.seed)?, crate::eval::load_settings(args.settings.as_deref())?)),
        None => None,
    };
    let session = args.connect.open().await?;
    let name = match &args.name {
        Some(name) => name.clone(),
        None => ClientId::new(format!("worker-{}", std::process::id()))?,
    };
    let presence = Presence::declare(&session, name.clone()).await?;
    let fitness = stream_publisher(&session, keys::worker_fitness(&name))?;
    let worker = Worker { args: &args, session: &session, presence: &presence, fitness: &fitness };
    let result = tokio::select! {
        result = worker.work(one_job) => result,
        () = crate::robot_sim::wait_for_stop_signal() => {
            tracing::info!("stopping");
            Ok(())
        }
    };
    drop(presence);
    if tokio::time::timeout(Duration::from_secs(3), session.close()).await.is_err() {
        tracing::warn!("the zenoh session did not close within 3 s");
    }
    result
}

/// What a worker holds while it works: its arguments, session, presence and fitness key.
struct Worker<'a> {
    args: &'a Args,
    session: &'a Session,
    presence: &'a Presence,
    fitness: &'a Publisher<'static>,
}

impl Worker<'_> {
    /// Gets a robot (claimed over zenoh, or simulated here) and drives it: one job, or the
    /// run's jobs on a robot claimed again each time the last one went away.
    async fn work(&self, one_job: Option<(Job, Settings)>) -> anyhow::Result<()> {
        if self.args.simulate_here {
            let mut link = InProcess::new(SolverSettings::PRODUCTION);
            return match one_job {
                Some((job, settings)) => self.run_one(&mut link, &job, &settings).await,
                None => Ok(self.serve_run(&mut link, &mut Progress::default()).await?),
            };
        }
        let wanted = self.args.robot.as_ref();
        if let Some((job, settings)) = one_job {
            let client = claim(self.session, self.presence, wanted, Some(ONE_JOB_PATIENCE)).await?;
            let _keeper = client.keep_claimed();
            return match self.args.realtime {
                true => self.run_one(&mut Realtime::new(self.session, client).await?, &job, &settings).await,
                false => self.run_one(&mut Lockstep { client }, &job, &settings).await,
            };
        }
        let mut progress = Progress::default();
        loop {
            let client = claim(self.session, self.presence, wanted, None).await?;
            tracing::info!(robot = %client.robot(), "claimed");
            let _keeper = client.keep_claimed();
            let served = match self.args.realtime {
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
                    tracing::info!(jobs = progress.done, run = %self.args.run, "the run is finished");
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

    async fn run_one(&self, link: &mut impl RobotLink, job: &Job, settings: &Settings) -> anyhow::Result<()> {
        let outcome = evaluate(link, job, settings, None).await?;
        let json = serde_json::to_string(&outcome)?;
        self.fitness.put(json.clone()).await.map_err(|e| anyhow::anyhow!("cannot publish the outcome: {e}"))?;
        println!("{json}");
        Ok(())
    }

    /// The coordinator's jobs until the run is finished, or until the robot goes.
    async fn serve_run(&self, link: &mut impl RobotLink, progress: &mut Progress) -> Result<(), JobLoopError> {
        let run = &self.args.run;
        tracing::info!(%run, "asking the coordinator for jobs");
        work_for_run(self.session, &self.presence.client, run, link, self.fitness, progress).await
    }
}
