//! `gaitfarm worker`: claims a robot over zenoh (or simulates one in this process), then takes
//! evaluation jobs from the run's coordinator until the run is finished, publishing each
//! fitness. With `--job FILE` it runs that one job instead and prints its outcome.

use anyhow::{Context, bail};
use gaitfarm_protocol::connect::{ConnectArgs, reliable_publisher};
use gaitfarm_protocol::{ClientId, RobotId, RunId, keys};
use gaitfarm_robot_sim::client::{Presence, RobotClient};
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::evaluation::{Job, Settings, evaluate};
use gaitfarm_worker::job_loop::work_for_run;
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
        let gait = gaitfarm_robot_sim::known_gait::known_gait();
        return Ok(Job {
            forward_gait: gait,
            backward_gait: gait,
            seed,
            surface: gaitfarm_protocol::client_to_robot::Surface::Carpet,
            always_run_backward: false,
        });
    }
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read the job file {}", path.display()))?;
    let job: Job = serde_json::from_str(&text).with_context(|| format!("{} is not a job", path.display()))?;
    job.forward_gait.validate().context("the job's forward gait is out of bounds")?;
    job.backward_gait.validate().context("the job's backward gait is out of bounds")?;
    Ok(job)
}

/// Claims the named robot, or the first free one seen within the timeout.
async fn claim(session: &Session, presence: &Presence, wanted: Option<RobotId>) -> anyhow::Result<RobotClient> {
    let timeout = Duration::from_secs(20);
    if let Some(robot) = wanted {
        let client = RobotClient::connect(session, presence, robot, timeout).await?;
        client.claim().await?;
        return Ok(client);
    }
    let deadline = tokio::time::Instant::now() + timeout;
    while tokio::time::Instant::now() < deadline {
        let mut robots = Vec::new();
        if let Ok(replies) = session.liveliness().get(keys::all_robots_alive()).timeout(Duration::from_secs(1)).await {
            while let Ok(reply) = replies.recv_async().await {
                if let Some(robot) = reply.result().ok().and_then(|s| keys::robot_from_alive_key(s.key_expr().as_str()))
                {
                    robots.push(robot);
                }
            }
        }
        robots.sort();
        for robot in robots {
            let client = RobotClient::new(session, presence, robot);
            if client.claim().await.is_ok() {
                return Ok(client);
            }
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    bail!("no free robot appeared within {timeout:?}: is a robot-sim connected?")
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    let one_job = match &args.job {
        Some(path) => Some((load_job(path, args.seed)?, crate::eval::load_settings(args.settings.as_deref())?)),
        None => None,
    };
    let session = args.connect.clone().for_robot_link().open().await?;
    let name = match &args.name {
        Some(name) => name.clone(),
        None => ClientId::new(format!("worker-{}", std::process::id()))?,
    };
    let presence = Presence::declare(&session, name.clone()).await?;
    let fitness = reliable_publisher(&session, keys::worker_fitness(&name))?;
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
    /// Gets a robot (claimed over zenoh, or simulated here) and drives it.
    async fn work(&self, one_job: Option<(Job, Settings)>) -> anyhow::Result<()> {
        if self.args.simulate_here {
            return self.drive(&mut InProcess::new(SolverSettings::PRODUCTION), one_job).await;
        }
        let client = claim(self.session, self.presence, self.args.robot.clone()).await?;
        tracing::info!(robot = %client.robot(), "claimed");
        if self.args.realtime {
            self.drive(&mut Realtime::new(self.session, client).await?, one_job).await
        } else {
            self.drive(&mut Lockstep { client }, one_job).await
        }
    }

    /// Runs the one job, or the coordinator's jobs until its run is finished.
    async fn drive(&self, link: &mut impl RobotLink, one_job: Option<(Job, Settings)>) -> anyhow::Result<()> {
        if let Some((job, settings)) = one_job {
            let outcome = evaluate(link, &job, &settings, None).await?;
            let json = serde_json::to_string(&outcome)?;
            self.fitness.put(json.clone()).await.map_err(|e| anyhow::anyhow!("cannot publish the outcome: {e}"))?;
            println!("{json}");
            return Ok(());
        }
        let run = &self.args.run;
        tracing::info!(%run, "asking the coordinator for jobs");
        let done = work_for_run(self.session, &self.presence.client, run, link, self.fitness).await?;
        tracing::info!(jobs = done, %run, "the run is finished");
        Ok(())
    }
}
