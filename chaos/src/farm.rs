//! The farm over the hosts: the router and the coordinator on the router host, a robot-sim and
//! a worker on each worker host, every process supervised (started again when it fails, the
//! coordinator resuming its run), and the faults of a [`schedule`](super::schedule) done to
//! them and undone when they end.

use super::hosts::{HOST_LETTERS, HOST_PROCESSES, Hosts, WORKER_HOSTS, netns_path, router_address};
use super::relay::{self, Delay};
use super::schedule::{Fault, Kind, Target};
use gaitfarm_farm::supervisor::{Children, Supervised};
use std::path::{Path, PathBuf};
use std::time::Duration;

const ROUTER_PORT: u16 = 7447;
/// Worker host `i` reaches the router through the relay on `RELAY_PORT + i`, which delays it.
const RELAY_PORT: u16 = 7448;

pub struct HostsFarm {
    // Children first: they stop before their hosts go.
    children: Children,
    delays: [Delay; WORKER_HOSTS],
    hosts: Hosts,
}

/// What the farm over the hosts works on.
#[derive(Debug, Clone)]
pub enum Work {
    /// One run, kept in `DIR/run`.
    Run { seed: u64, generations: u32 },
    /// Every run of the campaign kept in this directory (made with its plan beforehand), the
    /// workers serving the campaign.
    Campaign { dir: PathBuf, campaign: gaitfarm_protocol::CampaignId },
}

pub enum Struck {
    /// Done; what ends it, where something does (a kill is over when done).
    Done(Option<Undo>),
    /// Nothing was there to strike: a process waiting to be started again, or done with its part.
    Missed,
}

/// What ends a fault.
#[derive(Debug)]
pub enum Undo {
    Thaw(u32),
    LinkUp(usize),
    NoDelay(usize),
    NoLoss(usize, f64),
}

impl HostsFarm {
    /// Builds the hosts and starts `work`, logging into `dir/logs` (a run's store in
    /// `dir/run`).
    pub fn start(dir: &Path, work: &Work) -> anyhow::Result<Self> {
        let hosts = Hosts::build().map_err(anyhow::Error::msg)?;
        let delays = [Delay::default(), Delay::default()];
        for (i, delay) in delays.iter().enumerate() {
            relay::start(&hosts.router, RELAY_PORT + i as u16, ROUTER_PORT, delay.clone())
                .map_err(anyhow::Error::msg)?;
        }
        let logs = dir.join("logs");
        std::fs::create_dir_all(&logs)?;
        let strings = |args: &[&str]| args.iter().map(|a| a.to_string()).collect::<Vec<_>>();
        let mut children = Children::default();
        let router_host = netns_path(&hosts.router);
        let listen = format!("tcp/0.0.0.0:{ROUTER_PORT}");
        // Open to the other hosts without credentials: this is about faults, not access.
        let router = strings(&["router", "--listen", &listen, "--insecure"]);
        children.push(Supervised::start_in("router", router.clone(), router, &logs, Some(&router_host))?);
        let local = format!("tcp/127.0.0.1:{ROUTER_PORT}");
        let coordinator = strings(&["coordinator", "--mode", "client", "--connect", &local]);
        let (first, restart, jobs) = match work {
            Work::Run { seed, generations } => {
                let serving = [coordinator, strings(&["--run-dir", &dir.join("run").display().to_string()])].concat();
                let first = [
                    serving.clone(),
                    strings(&["--seed", &seed.to_string(), "--generations", &generations.to_string()]),
                ];
                (first, [serving, strings(&["--resume"])], strings(&[]))
            }
            Work::Campaign { dir, campaign } => {
                let serving = [coordinator, strings(&["--campaign-dir", &dir.display().to_string()])].concat();
                ([serving.clone(), Vec::new()], [serving, Vec::new()], strings(&["--campaign", campaign.as_str()]))
            }
        };
        children.push(Supervised::start_in(
            "coordinator",
            first.concat(),
            restart.concat(),
            &logs,
            Some(&router_host),
        )?);
        for (i, (letter, (robot_sim, worker))) in HOST_LETTERS.iter().zip(HOST_PROCESSES).enumerate() {
            let host = netns_path(&hosts.workers[i]);
            let endpoint = format!("tcp/{}:{}", router_address(i), RELAY_PORT + i as u16);
            let sim = strings(&["robot-sim", "--name", letter, "--robots", "1", "--connect", &endpoint]);
            children.push(Supervised::start_in(robot_sim, sim.clone(), sim, &logs, Some(&host))?);
            let robot = format!("{letter}-0");
            let mut args =
                strings(&["worker", "--name", &format!("w{letter}"), "--robot", &robot, "--connect", &endpoint]);
            args.extend(jobs.iter().cloned());
            children.push(Supervised::start_in(worker, args.clone(), args, &logs, Some(&host))?);
        }
        Ok(Self { children, delays, hosts })
    }

    /// Looks after the processes once; errors when one fails for good.
    pub fn check(&mut self) -> anyhow::Result<()> {
        self.children.check()
    }

    /// How often each process that was started again was, by name.
    pub fn restarts(&self) -> std::collections::BTreeMap<String, u32> {
        self.children.restarts()
    }

    /// Whether the coordinator has exited after finishing the run (or every run of the
    /// campaign).
    pub fn is_finished(&mut self) -> bool {
        self.children.find("coordinator").is_some_and(|c| c.is_done())
    }

    /// Whether every worker has exited after the run.
    pub fn workers_done(&mut self) -> bool {
        HOST_PROCESSES.iter().all(|(_, worker)| self.children.find(worker).is_some_and(|c| c.is_done()))
    }

    /// Does `fault`.
    pub fn strike(&mut self, fault: &Fault) -> anyhow::Result<Struck> {
        match (fault.kind, fault.target) {
            (Kind::Kill | Kind::Freeze, Target::Process(name)) => {
                let Some(pid) = self.children.find(name).and_then(|c| c.pid()) else { return Ok(Struck::Missed) };
                let signal = if fault.kind == Kind::Kill { libc::SIGKILL } else { libc::SIGSTOP };
                let pid_t = i32::try_from(pid)?;
                // SAFETY: kill(2) on our own child's pid has no memory effects.
                unsafe { libc::kill(pid_t, signal) };
                Ok(Struck::Done((fault.kind == Kind::Freeze).then_some(Undo::Thaw(pid))))
            }
            (Kind::Cut, Target::Host(i)) => {
                self.hosts.set_link(i, false).map_err(anyhow::Error::msg)?;
                Ok(Struck::Done(Some(Undo::LinkUp(i))))
            }
            (Kind::Delay, Target::Host(i)) => {
                self.delays[i].set(Duration::from_secs_f64(fault.amount / 1000.0));
                Ok(Struck::Done(Some(Undo::NoDelay(i))))
            }
            (Kind::Loss, Target::Host(i)) => {
                self.hosts.set_loss(i, fault.amount, true).map_err(anyhow::Error::msg)?;
                Ok(Struck::Done(Some(Undo::NoLoss(i, fault.amount))))
            }
            (kind, target) => anyhow::bail!("a {kind:?} fault cannot strike {target:?}"),
        }
    }

    pub fn undo(&mut self, undo: &Undo) -> anyhow::Result<()> {
        match *undo {
            Undo::Thaw(pid) => {
                // SAFETY: as above; a frozen process cannot have exited, so the pid is still ours.
                unsafe { libc::kill(i32::try_from(pid)?, libc::SIGCONT) };
            }
            Undo::LinkUp(i) => self.hosts.set_link(i, true).map_err(anyhow::Error::msg)?,
            Undo::NoDelay(i) => self.delays[i].set(Duration::ZERO),
            Undo::NoLoss(i, percent) => self.hosts.set_loss(i, percent, false).map_err(anyhow::Error::msg)?,
        }
        Ok(())
    }
}
