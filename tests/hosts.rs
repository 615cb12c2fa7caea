//! A farm over three hosts, built as network namespaces on this machine: a router host with
//! the router and the coordinator, and two worker hosts, each with a robot-sim and a worker,
//! joined to the router host by a veth pair each. The same run three times: undisturbed; with
//! one worker host's link down for 30 s in the middle; and with that host's link slowed by
//! 50 ms each way and losing 1 % of its packets throughout. Every run must record each
//! evaluation exactly once and end with the same populations. Needs root (as CI runs); where
//! namespaces cannot be built the test says why and does nothing.
//!
//! This machine's kernel has no `netem` queueing discipline, so the latency comes from a
//! relay in the router host that holds every byte 50 ms in each direction (the worker host
//! reaches the router through it), and the loss from iptables' `statistic` match on the worker
//! host's interface. `-- --nocapture` prints the wall times.

mod harness;

use gaitfarm_coordinator::evolution::store::Store;
use harness::{Deployment, run_results};
use std::os::fd::AsFd;
use std::path::Path;
use std::process::Command;
use std::sync::atomic::{AtomicU32, Ordering};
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

fn sh(command: &[&str]) -> Result<(), String> {
    let output = Command::new(command[0]).args(&command[1..]).output().map_err(|e| format!("{command:?}: {e}"))?;
    match output.status.success() {
        true => Ok(()),
        false => Err(format!("{command:?}: {}", String::from_utf8_lossy(&output.stderr).trim())),
    }
}

/// Three namespaces and two veth pairs, removed when dropped.
struct Hosts {
    router: String,
    workers: [String; 2],
    /// The router host's end of each worker host's link.
    router_ends: [String; 2],
    /// The worker host's end of each link.
    worker_ends: [String; 2],
}

/// The router host's address on the link to worker host `i`.
fn router_address(i: usize) -> String {
    format!("10.213.{}.1", i + 1)
}

impl Hosts {
    fn build() -> Result<Self, String> {
        static COUNT: AtomicU32 = AtomicU32::new(0);
        let tag = format!("{}{}", std::process::id() % 100_000, COUNT.fetch_add(1, Ordering::Relaxed));
        let hosts = Self {
            router: format!("gfr{tag}"),
            workers: [format!("gfa{tag}"), format!("gfb{tag}")],
            router_ends: [format!("gr0{tag}"), format!("gr1{tag}")],
            worker_ends: [format!("gw0{tag}"), format!("gw1{tag}")],
        };
        for ns in [&hosts.router, &hosts.workers[0], &hosts.workers[1]] {
            sh(&["ip", "netns", "add", ns])?;
            sh(&["ip", "-n", ns, "link", "set", "lo", "up"])?;
        }
        for i in 0..2 {
            let (r, w) = (&hosts.router_ends[i], &hosts.worker_ends[i]);
            sh(&["ip", "link", "add", r, "type", "veth", "peer", "name", w])?;
            sh(&["ip", "link", "set", r, "netns", &hosts.router])?;
            sh(&["ip", "link", "set", w, "netns", &hosts.workers[i]])?;
            let router_cidr = format!("{}/24", router_address(i));
            let worker_cidr = format!("10.213.{}.2/24", i + 1);
            sh(&["ip", "-n", &hosts.router, "addr", "add", &router_cidr, "dev", r])?;
            sh(&["ip", "-n", &hosts.workers[i], "addr", "add", &worker_cidr, "dev", w])?;
            sh(&["ip", "-n", &hosts.router, "link", "set", r, "up"])?;
            sh(&["ip", "-n", &hosts.workers[i], "link", "set", w, "up"])?;
        }
        Ok(hosts)
    }

    fn set_link(&self, i: usize, up: bool) {
        let state = if up { "up" } else { "down" };
        sh(&["ip", "-n", &self.router, "link", "set", &self.router_ends[i], state]).unwrap();
    }

    /// Drops `percent` % of the packets in and out of worker host `i`.
    fn lose_packets(&self, i: usize, percent: f64) -> Result<(), String> {
        let p = format!("{}", percent / 100.0);
        let w = &self.worker_ends[i];
        for (chain, direction) in [("INPUT", "-i"), ("OUTPUT", "-o")] {
            let rule = ["-A", chain, direction, w, "-m", "statistic", "--mode", "random", "--probability", &p];
            let mut command = vec!["ip", "netns", "exec", &self.workers[i], "iptables"];
            command.extend(rule);
            command.extend(["-j", "DROP"]);
            sh(&command)?;
        }
        Ok(())
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        // Deleting a namespace takes its end of each veth pair, and the pair with it.
        for ns in [&self.router, &self.workers[0], &self.workers[1]] {
            let _ = sh(&["ip", "netns", "del", ns]);
        }
    }
}

/// Forwards TCP connections made to `listen` in network namespace `netns` to `target`,
/// holding every byte for `delay` in each direction: a slow link, without netem.
fn start_delaying_relay(netns: &str, listen: u16, target: u16, delay: Duration) -> Result<(), String> {
    let ns = std::fs::File::open(format!("/var/run/netns/{netns}")).map_err(|e| e.to_string())?;
    let (ready, is_ready) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        // Only this thread moves into the namespace: its sockets are the router host's.
        if let Err(error) = nix::sched::setns(ns.as_fd(), nix::sched::CloneFlags::CLONE_NEWNET) {
            let _ = ready.send(Err(error.to_string()));
            return;
        }
        let Ok(runtime) = tokio::runtime::Builder::new_current_thread().enable_all().build() else { return };
        runtime.block_on(async move {
            let listener = match tokio::net::TcpListener::bind(("0.0.0.0", listen)).await {
                Ok(listener) => listener,
                Err(error) => {
                    let _ = ready.send(Err(error.to_string()));
                    return;
                }
            };
            let _ = ready.send(Ok(()));
            while let Ok((inbound, _)) = listener.accept().await {
                tokio::spawn(async move {
                    let Ok(outbound) = tokio::net::TcpStream::connect(("127.0.0.1", target)).await else { return };
                    let (in_read, in_write) = inbound.into_split();
                    let (out_read, out_write) = outbound.into_split();
                    tokio::spawn(delayed_copy(in_read, out_write, delay));
                    tokio::spawn(delayed_copy(out_read, in_write, delay));
                });
            }
        });
    });
    is_ready.recv_timeout(Duration::from_secs(5)).map_err(|e| e.to_string())?
}

async fn delayed_copy(
    mut from: tokio::net::tcp::OwnedReadHalf,
    mut to: tokio::net::tcp::OwnedWriteHalf,
    delay: Duration,
) {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let (chunks, mut due) = tokio::sync::mpsc::unbounded_channel::<(tokio::time::Instant, Vec<u8>)>();
    let writer = tokio::spawn(async move {
        while let Some((at, chunk)) = due.recv().await {
            tokio::time::sleep_until(at).await;
            if to.write_all(&chunk).await.is_err() {
                return;
            }
        }
    });
    let mut buffer = vec![0u8; 64 * 1024];
    while let Ok(n) = from.read(&mut buffer).await {
        if n == 0 || chunks.send((tokio::time::Instant::now() + delay, buffer[..n].to_vec())).is_err() {
            break;
        }
    }
    drop(chunks);
    let _ = writer.await;
}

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
    if disturbance == Disturbance::SlowLossyLink {
        start_delaying_relay(&hosts.router, RELAY_PORT, ROUTER_PORT, DELAY)?;
        hosts.lose_packets(0, 1.0)?;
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
        hosts.set_link(0, false);
        tokio::time::sleep(CUT).await;
        hosts.set_link(0, true);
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
    eprintln!("hosts: {disturbance:?}: {:.1} s; host 0 did {by_host0} of {EVALUATIONS}", wall.as_secs_f64());
    // Each host's worker took part: one host alone finishing the run would pass the rest.
    for host in ["w0", "w1"] {
        assert!(stored.iter().any(|e| e.worker == host), "{disturbance:?}: {host}'s host contributed no evaluation");
    }
    Ok((run_results(&run), wall))
}

#[tokio::test(flavor = "multi_thread")]
async fn a_farm_over_three_hosts_survives_a_cut_link_and_a_slow_lossy_one() {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        harness::prerequisite_missing("building hosts as network namespaces needs root (CI runs as root)");
        return;
    }
    if let Err(error) = Hosts::build() {
        harness::prerequisite_missing(&format!("this machine cannot build network namespaces: {error}"));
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
        Err(error) if error.contains("iptables") => harness::prerequisite_missing(&format!("the lossy link: {error}")),
        Err(error) => panic!("{error}"),
    }
}
