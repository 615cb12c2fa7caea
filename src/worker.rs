//! `gaitfarm worker`: claims a robot over zenoh, runs an evaluation job against it, publishes
//! the outcome and prints it. The coordinator's job queue comes with its issue; until then the
//! job is given on the command line.

use anyhow::{Context, bail};
use gaitfarm_protocol::connect::{ConnectArgs, reliable_publisher};
use gaitfarm_protocol::{ClientId, RobotId, keys};
use gaitfarm_robot_sim::client::{Presence, RobotClient};
use gaitfarm_worker::evaluation::{Job, evaluate};
use gaitfarm_worker::link::{Lockstep, Realtime};
use std::time::Duration;
use zenoh::Session;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub connect: ConnectArgs,
    /// The job as JSON: {"forward_gait": {...}, "backward_gait": {...}, "seed": 1, "surface": "Carpet"};
    /// without it, the known gait for both parts with --seed
    #[arg(long, value_name = "FILE")]
    pub job: Option<std::path::PathBuf>,
    /// Seed when no --job is given
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The robot to claim [default: the first free one found]
    #[arg(long)]
    pub robot: Option<RobotId>,
    /// The robot runs in real time (robot-sim --realtime, or a real robot): drive it and read
    /// its published frames instead of stepping it
    #[arg(long)]
    pub realtime: bool,
    /// Scoring settings as JSON, as for `gaitfarm eval --settings`
    #[arg(long, value_name = "FILE")]
    pub settings: Option<std::path::PathBuf>,
    /// This worker's name on the network [default: worker-PID]
    #[arg(long)]
    pub name: Option<ClientId>,
}

fn load_job(args: &Args) -> anyhow::Result<Job> {
    let Some(path) = &args.job else {
        let gait = gaitfarm_robot_sim::known_gait::known_gait();
        return Ok(Job {
            forward_gait: gait,
            backward_gait: gait,
            seed: args.seed,
            surface: gaitfarm_protocol::client_to_robot::Surface::Carpet,
        });
    };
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
    let job = load_job(&args)?;
    let settings = crate::eval::load_settings(args.settings.as_deref())?;
    let session = args.connect.open().await?;
    let name = match &args.name {
        Some(name) => name.clone(),
        None => ClientId::new(format!("worker-{}", std::process::id()))?,
    };
    let presence = Presence::declare(&session, name.clone()).await?;
    let fitness = reliable_publisher(&session, keys::worker_fitness(&name))?;
    let client = claim(&session, &presence, args.robot.clone()).await?;
    tracing::info!(robot = %client.robot(), "claimed; evaluating");
    let outcome = if args.realtime {
        let mut link = Realtime::new(&session, client).await?;
        let outcome = evaluate(&mut link, &job, &settings, None).await;
        outcome?
    } else {
        let mut link = Lockstep { client };
        evaluate(&mut link, &job, &settings, None).await?
    };
    let json = serde_json::to_string(&outcome)?;
    fitness.put(json.clone()).await.map_err(|e| anyhow::anyhow!("cannot publish the outcome: {e}"))?;
    println!("{json}");
    if tokio::time::timeout(Duration::from_secs(3), session.close()).await.is_err() {
        tracing::warn!("the zenoh session did not close within 3 s");
    }
    Ok(())
}
