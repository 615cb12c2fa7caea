//! One way to start a farm's processes on this machine: a zenoh router, a coordinator, a
//! robot-sim serving a robot per worker, and the workers, each a supervised child of this
//! process (restarted when it fails, stopped when the farm is dropped). `gaitfarm farm`,
//! `gaitfarm calibrate --farm` and the benchmarks all start theirs here.

use crate::supervisor::{Children, Supervised, log_tail};
use anyhow::{Context, bail};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use zenoh::Session;

/// Where the robots are simulated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Simulation {
    /// In a robot-sim process, reached over zenoh as a real robot would be.
    RobotSim,
    /// Inside each worker (no robot traffic; the fastest farm).
    Worker,
}

/// How long a child has to show it is up (a router listening, a coordinator serving).
const START_PATIENCE: Duration = Duration::from_secs(30);

/// A farm's children, started in order and stopped in reverse when the farm is dropped.
pub struct Farm {
    endpoint: String,
    logs: PathBuf,
    children: Children,
}

impl Farm {
    /// A farm whose children connect to `endpoint` and log into `logs` (created).
    pub fn new(endpoint: &str, logs: &Path) -> anyhow::Result<Self> {
        std::fs::create_dir_all(logs).with_context(|| format!("cannot create {}", logs.display()))?;
        Ok(Self { endpoint: endpoint.to_owned(), logs: logs.to_owned(), children: Children::default() })
    }

    pub fn endpoint(&self) -> &str {
        &self.endpoint
    }

    pub fn logs(&self) -> &Path {
        &self.logs
    }

    /// `ROLE --connect ENDPOINT`: the start of every child's command line but the router's.
    fn connected(&self, role: &str) -> Vec<String> {
        vec![role.to_owned(), "--connect".into(), self.endpoint.clone()]
    }

    /// Starts a router listening on the farm's endpoint and waits until it accepts connections.
    pub async fn start_router(&mut self) -> anyhow::Result<()> {
        let args = vec!["router".to_owned(), "--listen".into(), self.endpoint.clone()];
        let router = self.children.push(Supervised::start("router", args.clone(), args, &self.logs)?);
        wait_for_listener(&self.endpoint, router).await
    }

    /// Starts a coordinator with `args` after `coordinator --connect ENDPOINT`, and with
    /// `restart_args` when it is started again (a coordinator resumes its run).
    pub fn start_coordinator(&mut self, args: &[String], restart_args: &[String]) -> anyhow::Result<()> {
        let with = |extra: &[String]| [self.connected("coordinator"), extra.to_vec()].concat();
        let coordinator = Supervised::start("coordinator", with(args), with(restart_args), &self.logs)?;
        self.children.push(coordinator);
        Ok(())
    }

    /// Waits for the coordinator to serve (its liveliness token `key`: a run's or a
    /// campaign's), failing early if the coordinator child exits.
    pub async fn wait_for_coordinator(&mut self, session: &Session, key: &str) -> anyhow::Result<()> {
        let deadline = Instant::now() + START_PATIENCE;
        while Instant::now() < deadline {
            if let Some(coordinator) = self.children.find("coordinator")
                && let Some(status) = coordinator.exited()
            {
                bail!("the coordinator exited ({status}) before serving:\n{}", log_tail(coordinator.log()));
            }
            if let Ok(replies) = session.liveliness().get(key).timeout(Duration::from_millis(500)).await
                && replies.recv_async().await.is_ok()
            {
                return Ok(());
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        bail!("the coordinator did not start serving within 30 s; its log:\n{}", self.log_tail_of("coordinator"))
    }

    /// Starts `workers` workers, named `PREFIX-wI`, that take their jobs as `jobs` says
    /// (`--run RUN` or `--campaign CAMPAIGN`), with their robots simulated as `simulation` says:
    /// a robot-sim process serving `PREFIX-I` for each, or in the workers.
    pub fn start_workers(
        &mut self,
        jobs: &[String],
        prefix: &str,
        workers: u16,
        simulation: Simulation,
    ) -> anyhow::Result<()> {
        if simulation == Simulation::RobotSim {
            let mut robot_sim = self.connected("robot-sim");
            robot_sim.extend(["--name".into(), prefix.to_owned(), "--robots".into(), workers.to_string()]);
            self.children.push(Supervised::start("robot-sim", robot_sim.clone(), robot_sim, &self.logs)?);
        }
        for i in 0..workers {
            let mut worker = self.connected("worker");
            worker.extend(jobs.iter().cloned());
            worker.extend(["--name".into(), format!("{prefix}-w{i}")]);
            match simulation {
                Simulation::RobotSim => worker.extend(["--robot".into(), format!("{prefix}-{i}")]),
                Simulation::Worker => worker.push("--simulate-here".into()),
            }
            self.children.push(Supervised::start(&format!("worker-{i}"), worker.clone(), worker, &self.logs)?);
        }
        Ok(())
    }

    /// Keeps the children running until one fails for good; returns why.
    pub async fn supervise(&mut self) -> anyhow::Error {
        self.children.supervise().await
    }

    /// Waits up to `patience` for the child `name` to exit by itself.
    pub async fn wait_for_exit(&mut self, name: &str, patience: Duration) {
        let deadline = Instant::now() + patience;
        while self.children.find(name).is_some_and(Supervised::is_running) && Instant::now() < deadline {
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }

    /// How often each child that was restarted was, by name.
    pub fn restarts(&self) -> BTreeMap<String, u32> {
        self.children.restarts()
    }

    /// The restarts as the farm's last lines print them: `worker-0 1, robot-sim 2`, or `none`.
    pub fn restarts_line(&self) -> String {
        let restarted: Vec<String> = self.restarts().iter().map(|(name, n)| format!("{name} {n}")).collect();
        if restarted.is_empty() { "none".into() } else { restarted.join(", ") }
    }

    fn log_tail_of(&mut self, name: &str) -> String {
        self.children.find(name).map(|child| log_tail(child.log())).unwrap_or_default()
    }
}

/// Waits until the router accepts TCP connections, so that this process can connect as a
/// plain client; other kinds of endpoint are left to zenoh.
async fn wait_for_listener(endpoint: &str, router: &mut Supervised) -> anyhow::Result<()> {
    let Some(address) = endpoint.strip_prefix("tcp/") else { return Ok(()) };
    let deadline = Instant::now() + START_PATIENCE;
    while Instant::now() < deadline {
        if let Some(status) = router.exited() {
            bail!("the router exited ({status}) before listening:\n{}", log_tail(router.log()));
        }
        if tokio::net::TcpStream::connect(address).await.is_ok() {
            return Ok(());
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    bail!("the farm's router did not listen on {endpoint} within 30 s; its log:\n{}", log_tail(router.log()))
}
