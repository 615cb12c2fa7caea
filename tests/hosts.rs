//! A farm over three hosts, built as network namespaces on this machine: a router host with
//! the router and the coordinator, and two worker hosts, each with a robot-sim and a worker,
//! joined to the router host by a veth pair each (`gaitfarm bench chaos`'s hosts). The same run three times: undisturbed; with
//! one worker host's link down for 30 s in the middle; and with that host's link slowed by
//! 50 ms each way and losing 1 % of its packets throughout. Every run must record each
//! evaluation exactly once and end with the same populations. Needs root (as CI runs); where
//! namespaces cannot be built the test fails and says why (unless `GAITFARM_SKIP=root`).
//!
//! This machine's kernel has no `netem` queueing discipline, so the latency comes from a
//! relay in the router host that holds every byte 50 ms in each direction (the worker host
//! reaches the router through it), and the loss from iptables' `statistic` match on the worker
//! host's interface. Each disturbance is shown to have happened: host 0 hands in nothing during
//! the cut while host 1 goes on, the relay held host 0's bytes, the loss rules dropped packets.
//! `-- --nocapture` prints the wall times and those counts.

mod harness;

use gaitfarm_chaos::hosts::{Hosts, router_address};
use gaitfarm_chaos::relay::{self, Delay};
use gaitfarm_coordinator::evolution::store::Store;
use harness::{Deployment, run_results};
use std::path::Path;
use std::time::{Duration, Instant};

const ROUTER_PORT: u16 = 7447;
const RELAY_PORT: u16 = 7448;
/// The paper's run: ten individuals, ten generations, 55 evaluations; long enough that a
/// 30 s cut after the fifth falls in the middle.
const EVALUATIONS: usize = 55;
const CUT_AFTER: u64 = 5;
const CUT: Duration = Duration::from_secs(30);
const DELAY: Duration = Duration::from_millis(50);
const RUN_TIMEOUT: Duration = Duration::from_secs(600);

#[derive(Debug, Clone, Copy, PartialEq)]
enum Disturbance {
    None,
    LinkCut,
    SlowLossyLink,
}

/// One run of the farm over the hosts; returns its results and wall time.
async fn run(disturbance: Disturbance, dir: &Path) -> Result<(harness::Results, Duration), String> {
    let hosts = Hosts::build()?;
    let mut deployment = Deployment::new().await;
    let run = dir.join(format!("{disturbance:?}"));
    let router_listen = format!("tcp/0.0.0.0:{ROUTER_PORT}");
    // Open to the other hosts without credentials: this test is about links, not access.
    deployment.spawn_in_netns(&hosts.router, "router", &["router", "--listen", &router_listen, "--insecure"]);
    // Host 0 reaches the router through the slow relay in that run.
    let mut port = [ROUTER_PORT; 2];
    let delay = Delay::default();
    if disturbance == Disturbance::SlowLossyLink {
        delay.set(DELAY);
        relay::start(&hosts.router, RELAY_PORT, ROUTER_PORT, delay.clone())?;
        hosts.set_loss(0, 1.0, true)?;
        port[0] = RELAY_PORT;
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    let started = Instant::now();
    let local_router = format!("tcp/127.0.0.1:{ROUTER_PORT}");
    // A client of the router: worker hosts reach it only through the router (and the relay).
    let coordinator = ["coordinator", "--mode", "client", "--connect", &local_router, "--run-dir"];
    let mut coordinator: Vec<&str> = coordinator.to_vec();
    let run_dir = run.display().to_string();
    coordinator.extend([run_dir.as_str(), "--seed", "23"]);
    deployment.spawn_in_netns(&hosts.router, "coordinator", &coordinator);
    for (i, port) in port.iter().enumerate() {
        let endpoint = format!("tcp/{}:{}", router_address(i), port);
        let (sim, robot, worker) = (format!("host{i}"), format!("host{i}-0"), format!("w{i}"));
        let sim_args = ["robot-sim", "--name", &sim, "--robots", "1", "--connect", &endpoint];
        deployment.spawn_in_netns(&hosts.workers[i], &sim, &sim_args);
        let worker_args = ["worker", "--name", &worker, "--robot", &robot, "--connect", &endpoint];
        deployment.spawn_in_netns(&hosts.workers[i], &worker, &worker_args);
    }
    if disturbance == Disturbance::LinkCut {
        let store = run.join("run.sqlite");
        let deadline = Instant::now() + RUN_TIMEOUT;
        while Store::open(&store).and_then(|s| s.evaluation_count()).unwrap_or(0) < CUT_AFTER {
            assert!(Instant::now() < deadline, "no evaluation before the cut:\n{}", deployment.log("coordinator"));
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
        // The cut shows in the store: host 0 hands in nothing while host 1 goes on.
        let by = |worker: &str| -> usize {
            let stored = Store::open(&store).and_then(|s| s.evaluations_from(0)).unwrap_or_default();
            stored.iter().filter(|e| e.worker == worker).count()
        };
        hosts.set_link(0, false)?;
        // A result already on its way when the link went down may still land.
        tokio::time::sleep(Duration::from_secs(2)).await;
        let (host0, host1) = (by("w0"), by("w1"));
        tokio::time::sleep(CUT - Duration::from_secs(2)).await;
        let (host0_after, host1_after) = (by("w0"), by("w1"));
        hosts.set_link(0, true)?;
        eprintln!("during the cut: host 0 {host0} -> {host0_after}, host 1 {host1} -> {host1_after} evaluations");
        assert_eq!(host0_after, host0, "host 0 handed in evaluations through a cut link");
        assert!(host1_after >= host1 + 2, "host 1 did not go on during the cut: {host1} -> {host1_after}");
    }
    let finished = deployment.wait("coordinator", RUN_TIMEOUT).await;
    let wall = started.elapsed();
    if !finished {
        return Err(format!("the coordinator failed:\n{}", deployment.log("coordinator")));
    }
    let stored = Store::open(&run.join("run.sqlite")).unwrap().evaluations_from(0).unwrap();
    let mut jobs: Vec<&str> = stored.iter().map(|e| e.job_id.as_str()).collect();
    jobs.sort();
    jobs.dedup();
    assert_eq!((stored.len(), jobs.len()), (EVALUATIONS, EVALUATIONS), "{disturbance:?}: every evaluation once");
    let by_host0 = stored.iter().filter(|e| e.worker == "w0").count();
    if disturbance == Disturbance::SlowLossyLink {
        // The slow, lossy link shows in what it did: bytes held by the relay, packets dropped.
        let (held, dropped) = (delay.held_bytes(), hosts.dropped_packets(0)?);
        eprintln!("the slow link held {held} bytes {DELAY:?} each; the lossy one dropped {dropped} packets");
        assert!(held > 10_000, "host 0's traffic did not go through the slow relay ({held} bytes)");
        assert!(dropped > 0, "the loss rules dropped no packet");
    }
    eprintln!("hosts: {disturbance:?}: {:.1} s; host 0 did {by_host0} of {EVALUATIONS}", wall.as_secs_f64());
    // Each host's worker took part: one host alone finishing the run would pass the rest.
    for host in ["w0", "w1"] {
        assert!(stored.iter().any(|e| e.worker == host), "{disturbance:?}: {host}'s host contributed no evaluation");
    }
    Ok((run_results(&run), wall))
}

#[tokio::test(flavor = "multi_thread")]
async fn a_farm_over_three_hosts_survives_a_cut_link_and_a_slow_lossy_one() {
    if let Some(why) = gaitfarm_chaos::hosts::cannot_build() {
        harness::prerequisite_missing(harness::Prerequisite::Root, &format!("{why} (CI runs as root)"));
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (undisturbed, _) = run(Disturbance::None, dir.path()).await.unwrap();
    let (cut, _) = run(Disturbance::LinkCut, dir.path()).await.unwrap();
    assert!(cut == undisturbed, "the run with a cut link ended unlike the undisturbed one");
    match run(Disturbance::SlowLossyLink, dir.path()).await {
        Ok((slow, _)) => {
            assert!(slow == undisturbed, "the run over a slow, lossy link ended unlike the undisturbed one")
        }
        Err(error) => panic!("{error}"),
    }
}
