//! Three hosts on this machine, built as network namespaces: a router host and two worker
//! hosts, each joined to the router host by a veth pair of its own. Needs root. Dropping them
//! deletes the namespaces, and with them the links and every firewall rule set inside.

use std::path::PathBuf;
use std::process::Command;
use std::sync::atomic::{AtomicU32, Ordering};

/// Worker hosts: each has a link of its own to the router host.
pub const WORKER_HOSTS: usize = 2;
/// The worker hosts' names in the farm's processes.
pub const HOST_LETTERS: [&str; WORKER_HOSTS] = ["a", "b"];
/// Each worker host's robot-sim and worker, by their names in the logs and the fault schedule.
pub const HOST_PROCESSES: [(&str, &str); WORKER_HOSTS] = [("robot-sim-a", "worker-a"), ("robot-sim-b", "worker-b")];

/// Runs a command; its standard error is the error.
fn sh(command: &[&str]) -> Result<(), String> {
    let output = Command::new(command[0]).args(&command[1..]).output().map_err(|e| format!("{command:?}: {e}"))?;
    match output.status.success() {
        true => Ok(()),
        false => Err(format!("{command:?}: {}", String::from_utf8_lossy(&output.stderr).trim())),
    }
}

pub struct Hosts {
    pub router: String,
    pub workers: [String; WORKER_HOSTS],
    /// The router host's end of each worker host's link.
    router_ends: [String; WORKER_HOSTS],
    /// The worker host's end of each link.
    worker_ends: [String; WORKER_HOSTS],
}

/// The router host's address on the link to worker host `i`.
pub fn router_address(i: usize) -> String {
    format!("10.213.{}.1", i + 1)
}

/// Where a namespace's handle lies, for `setns`.
pub fn netns_path(name: &str) -> PathBuf {
    PathBuf::from(format!("/var/run/netns/{name}"))
}

impl Hosts {
    /// Builds the namespaces and links, named uniquely for this process.
    pub fn build() -> Result<Self, String> {
        static COUNT: AtomicU32 = AtomicU32::new(0);
        let tag = format!("{}{}", std::process::id() % 100_000, COUNT.fetch_add(1, Ordering::Relaxed));
        let hosts = Self {
            router: format!("gfr{tag}"),
            workers: [format!("gfa{tag}"), format!("gfb{tag}")],
            router_ends: [format!("gr0{tag}"), format!("gr1{tag}")],
            worker_ends: [format!("gw0{tag}"), format!("gw1{tag}")],
        };
        // From here on, a failure deletes what was built (the drop).
        for ns in hosts.names() {
            sh(&["ip", "netns", "add", ns])?;
            sh(&["ip", "-n", ns, "link", "set", "lo", "up"])?;
        }
        for i in 0..WORKER_HOSTS {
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

    fn names(&self) -> [&String; WORKER_HOSTS + 1] {
        [&self.router, &self.workers[0], &self.workers[1]]
    }

    /// Takes worker host `i`'s link down (cut) or up again.
    pub fn set_link(&self, i: usize, up: bool) -> Result<(), String> {
        let state = if up { "up" } else { "down" };
        sh(&["ip", "-n", &self.router, "link", "set", &self.router_ends[i], state])
    }

    /// Drops `percent` % of the packets in and out of worker host `i` (iptables' `statistic`
    /// match: this kernel may have no `netem`), or stops dropping them (`lose` false).
    pub fn set_loss(&self, i: usize, percent: f64, lose: bool) -> Result<(), String> {
        let p = format!("{}", percent / 100.0);
        let w = &self.worker_ends[i];
        let action = if lose { "-A" } else { "-D" };
        for (chain, direction) in [("INPUT", "-i"), ("OUTPUT", "-o")] {
            let rule = [action, chain, direction, w, "-m", "statistic", "--mode", "random", "--probability", &p];
            let mut command = vec!["ip", "netns", "exec", &self.workers[i], "iptables"];
            command.extend(rule);
            command.extend(["-j", "DROP"]);
            sh(&command)?;
        }
        Ok(())
    }

    /// The packets worker host `i`'s loss rules have dropped so far, in and out: proof that
    /// the loss happened (a rule that matches nothing drops nothing).
    pub fn dropped_packets(&self, i: usize) -> Result<u64, String> {
        let mut dropped = 0;
        for chain in ["INPUT", "OUTPUT"] {
            let command = ["ip", "netns", "exec", &self.workers[i], "iptables", "-L", chain, "-v", "-n", "-x"];
            let output =
                Command::new(command[0]).args(&command[1..]).output().map_err(|e| format!("{command:?}: {e}"))?;
            if !output.status.success() {
                return Err(format!("{command:?}: {}", String::from_utf8_lossy(&output.stderr).trim()));
            }
            // Rule lines start with their packet count; the DROP rules are the loss rules.
            for line in String::from_utf8_lossy(&output.stdout).lines() {
                let fields: Vec<&str> = line.split_whitespace().collect();
                if fields.get(2) == Some(&"DROP") && line.contains("statistic") {
                    dropped += fields[0].parse::<u64>().map_err(|e| format!("{line:?}: {e}"))?;
                }
            }
        }
        Ok(dropped)
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        // Deleting a namespace takes its end of each veth pair, and the pair with it.
        for ns in self.names() {
            let _ = sh(&["ip", "netns", "del", ns]);
        }
    }
}

/// Why this machine cannot build the hosts (not root, no namespaces), if it cannot.
pub fn cannot_build() -> Option<String> {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        return Some("building hosts as network namespaces needs root".into());
    }
    Hosts::build().err().map(|error| format!("this machine cannot build network namespaces: {error}"))
}
