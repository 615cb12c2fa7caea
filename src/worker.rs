//! `gaitfarm worker`: evaluates a coordinator's jobs on a robot until the run (or every run
//! of a campaign) is finished, or with `--job FILE` that one job, printing its outcome.

use gaitfarm_cli::input_file::{check, load_settings, read_json};
use gaitfarm_cli::stop_signal::wait_for_stop_signal;
use gaitfarm_net::access_control::Identity;
use gaitfarm_net::connect::{ConnectArgs, stream_publisher};
use gaitfarm_protocol::{CampaignId, ClientId, RobotId, RunId, keys};
use gaitfarm_robot_sim::client::Presence;
use gaitfarm_worker::evaluation::Job;
use gaitfarm_worker::job_loop::JobSource;
use gaitfarm_worker::serving::{Worker, WorkerOptions};
use std::path::Path;
use std::time::Duration;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub connect: ConnectArgs,
    /// The run whose coordinator hands out the jobs
    #[arg(long, default_value = "main")]
    pub run: RunId,
    /// Serve a campaign instead of one run: take jobs of any of its unfinished runs, as the
    /// campaign's coordinator shares them out, until every run has ended
    #[arg(long, conflicts_with = "run")]
    pub campaign: Option<CampaignId>,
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
    /// This worker's name on the network [default: HOST-PID for a user worker@HOST, else
    /// worker-PID]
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
            body: gaitfarm_protocol::body::BodyVariant::NOMINAL,
        });
    }
    let job: Job = read_json(path, "a job", " (see gaitfarm worker --help)")?;
    check(path, job.forward_gait.validate().map_err(|e| format!("the forward gait: {e}")))?;
    check(path, job.backward_gait.validate().map_err(|e| format!("the backward gait: {e}")))?;
    Ok(job)
}

/// A host's credentials lease under that host's names only (the router refuses the others), so
/// a worker told another name would wait for jobs forever: it says so and stops instead.
fn refuse_a_name_the_credentials_do_not_carry(user: Option<&str>, name: &ClientId) -> anyhow::Result<()> {
    let Some(user) = user else { return Ok(()) };
    let Ok(identity) = Identity::of(user) else { return Ok(()) };
    if let Identity::Worker { host } = &identity {
        if !identity.may_act_as(name.as_str()) {
            anyhow::bail!(
                "--name {name}: the credentials are {user}'s, which lease and hand in only as {host} or {host}-*; \
                 the router refuses every other name (leave --name out, or give {host}-N)"
            );
        }
    }
    Ok(())
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    let one_job = match &args.job {
        Some(path) => Some((load_job(path, args.seed)?, load_settings(args.settings.as_deref())?)),
        None => None,
    };
    let session = args.connect.open().await?;
    let name = match &args.name {
        Some(name) => name.clone(),
        None => {
            // A host's user may act only under the host's names (net/src/access_control.rs).
            let user = args.connect.user();
            let host = user.as_deref().and_then(|u| u.strip_prefix("worker@")).unwrap_or("worker");
            ClientId::new(format!("{host}-{}", std::process::id()))?
        }
    };
    refuse_a_name_the_credentials_do_not_carry(args.connect.user().as_deref(), &name)?;
    let presence = Presence::declare(&session, name.clone()).await?;
    let fitness = stream_publisher(&session, keys::worker_fitness(&name))?;
    let options = WorkerOptions {
        source: match &args.campaign {
            Some(campaign) => JobSource::Campaign(campaign.clone()),
            None => JobSource::Run(args.run.clone()),
        },
        robot: args.robot.clone(),
        realtime: args.realtime,
        simulate_here: args.simulate_here,
    };
    let worker = Worker { options: &options, session: &session, presence: &presence, fitness: &fitness };
    let result = tokio::select! {
        result = worker.work(one_job) => result,
        () = wait_for_stop_signal() => {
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
