//! Counters from the kernel for the cost benchmarks: CPU time by process and thread, context
//! switches and the interrupts that wake threads across CPUs.
//!
//! Process CPU time is the scheduler's exact runtime, which holds the soft interrupts (loopback
//! networking) run in the process's context. /proc/stat's per-state ticks are not used: they are
//! sampled at the tick, and on machine A they put 10 times more time in soft interrupts than
//! the kernel's softirq tracepoints measure.

/// CPU seconds (user and system) this process has used, all its threads.
pub fn process_cpu_s() -> f64 {
    // SAFETY: getrusage writes only into the struct we pass.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) };
    let t = |tv: libc::timeval| tv.tv_sec as f64 + tv.tv_usec as f64 * 1e-6;
    t(usage.ru_utime) + t(usage.ru_stime)
}

/// CPU seconds of each thread of another process, by thread name, from /proc.
fn thread_cpu_s(pid: u32) -> anyhow::Result<Vec<(String, f64)>> {
    Ok(threads_of(pid)?.into_iter().map(|thread| (thread.name, thread.cpu_s)).collect())
}

/// One thread's CPU seconds so far.
struct ThreadCpu {
    tid: u32,
    name: String,
    cpu_s: f64,
}

fn threads_of(pid: u32) -> anyhow::Result<Vec<ThreadCpu>> {
    // SAFETY: sysconf has no side effects.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    let mut threads = Vec::new();
    for task in std::fs::read_dir(format!("/proc/{pid}/task"))? {
        let task = task?;
        let Some(tid) = task.file_name().to_str().and_then(|tid| tid.parse().ok()) else { continue };
        let Ok(stat) = std::fs::read_to_string(task.path().join("stat")) else { continue };
        // The name sits in parentheses and may hold spaces; utime and stime are the 12th and
        // 13th fields after it.
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else { continue };
        let fields: Vec<&str> = stat[close + 1..].split_whitespace().collect();
        let ticks = |i: usize| fields.get(i).and_then(|f| f.parse::<f64>().ok()).unwrap_or(0.0);
        threads.push(ThreadCpu { tid, name: stat[open + 1..close].to_owned(), cpu_s: (ticks(11) + ticks(12)) / hz });
    }
    Ok(threads)
}

/// What a process tree's threads did, by kind.
#[derive(Debug, Default, Clone, Copy)]
pub struct TreeCpu {
    /// robot-sim's robot threads and, with robots in the workers, the workers' own threads.
    pub robots_and_workers_s: f64,
    /// zenoh's runtimes (`rx`, `tx`, `acc`, `net`, `app`).
    pub zenoh_s: f64,
    /// Every other thread: main threads, tokio's, the coordinator's and the router's.
    pub rest_s: f64,
}

impl TreeCpu {
    pub fn total_s(&self) -> f64 {
        self.robots_and_workers_s + self.zenoh_s + self.rest_s
    }
}

/// The CPU time of a process and its children, thread by thread, read while they run: a
/// thread's last reading stands for it once it has exited, so what it did after that reading
/// (at most one period's worth) is missed.
#[derive(Default)]
pub struct TreeCpuWatch {
    /// (pid, tid) -> (thread name, CPU seconds).
    seen: std::collections::HashMap<(u32, u32), (String, f64)>,
    /// pid -> the process's first argument (`worker`, `robot-sim`, ...).
    roles: std::collections::HashMap<u32, String>,
}

impl TreeCpuWatch {
    /// Reads the CPU time of every thread of `root` and its children now.
    pub fn read(&mut self, root: u32) {
        let children = std::fs::read_to_string(format!("/proc/{root}/task/{root}/children")).unwrap_or_default();
        let pids = std::iter::once(root).chain(children.split_whitespace().filter_map(|pid| pid.parse().ok()));
        for pid in pids {
            // An exited process not yet reaped has no command line left: it keeps its role.
            let read_role = std::fs::read(format!("/proc/{pid}/cmdline")).ok().and_then(|cmdline| {
                cmdline.split(|&b| b == 0).nth(1).map(|arg| String::from_utf8_lossy(arg).into_owned())
            });
            if let Some(role) = read_role {
                self.roles.insert(pid, role);
            }
            // A process gone between the listing and the reading keeps its last reading.
            let Ok(threads) = threads_of(pid) else { continue };
            for thread in threads {
                self.seen.insert((pid, thread.tid), (thread.name, thread.cpu_s));
            }
        }
    }

    pub fn by_kind(&self) -> TreeCpu {
        let mut cpu = TreeCpu::default();
        for ((pid, _), (name, seconds)) in &self.seen {
            let zenoh = ["rx", "tx", "acc", "net", "app"]
                .iter()
                .any(|runtime| name.strip_prefix(runtime).is_some_and(|rest| rest.is_empty() || rest.starts_with('-')));
            // A robot-sim's robots run on threads named after them; a worker's own work (and
            // its robot, in the worker) on its main thread.
            let in_worker = self.roles.get(pid).is_some_and(|role| role == "worker");
            let robot_or_worker = name.starts_with("robot ") || (in_worker && !name.starts_with("tokio"));
            if zenoh {
                cpu.zenoh_s += seconds;
            } else if robot_or_worker {
                cpu.robots_and_workers_s += seconds;
            } else {
                cpu.rest_s += seconds;
            }
        }
        cpu
    }
}

/// Context switches so far (voluntary and not) of every thread of a process, `self` for this
/// one: a steadier measure of the transport's work than CPU time on a noisy machine.
pub fn context_switches(pid: &str) -> anyhow::Result<u64> {
    let mut switches = 0;
    for task in std::fs::read_dir(format!("/proc/{pid}/task"))? {
        let Ok(status) = std::fs::read_to_string(task?.path().join("status")) else { continue };
        for line in status.lines() {
            if let Some(count) = line
                .strip_prefix("voluntary_ctxt_switches:")
                .or_else(|| line.strip_prefix("nonvoluntary_ctxt_switches:"))
            {
                switches += count.trim().parse::<u64>().unwrap_or(0);
            }
        }
    }
    Ok(switches)
}

/// A robot-sim child's CPU seconds so far: its robot thread's and all its other threads'.
pub fn robot_sim_cpu_s(pid: u32) -> anyhow::Result<(f64, f64)> {
    let threads = thread_cpu_s(pid)?;
    let robot: f64 = threads.iter().filter(|(name, _)| name.starts_with("robot ")).map(|(_, s)| s).sum();
    let all: f64 = threads.iter().map(|(_, s)| s).sum();
    Ok((robot, all - robot))
}

/// Rescheduling interrupts so far, over all CPUs: one CPU sends another one to wake a thread
/// there, and on a virtual machine each costs an exit to the host.
pub fn wakeup_interrupts() -> anyhow::Result<u64> {
    let interrupts = std::fs::read_to_string("/proc/interrupts")?;
    let line = interrupts
        .lines()
        .find(|line| line.trim_start().starts_with("RES:"))
        .ok_or_else(|| anyhow::anyhow!("/proc/interrupts has no RES line"))?;
    Ok(line.split_whitespace().skip(1).map_while(|n| n.parse::<u64>().ok()).sum())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn threads_are_sorted_by_what_they_do() {
        let mut watch = TreeCpuWatch::default();
        for (pid, role) in [(100, "robot-sim"), (101, "worker"), (102, "router"), (103, "coordinator")] {
            watch.roles.insert(pid, role.to_owned());
        }
        for (pid, tid, name, seconds) in [
            (100, 1, "robot farm-0", 10.0),
            (100, 2, "rx-1", 1.0),
            (100, 3, "gaitfarm", 0.5),
            (101, 4, "gaitfarm", 3.0),
            (101, 5, "tx-0", 2.0),
            (101, 6, "tokio-rt-worker", 0.25),
            (102, 7, "acc-0", 0.125),
            (103, 8, "txn-writer", 4.0),
        ] {
            watch.seen.insert((pid, tid), (name.to_owned(), seconds));
        }
        let cpu = watch.by_kind();
        assert_eq!(cpu.robots_and_workers_s, 13.0);
        assert_eq!(cpu.zenoh_s, 3.125);
        assert_eq!(cpu.rest_s, 4.75);
    }

    #[test]
    fn a_running_tree_is_read_with_this_process_in_it() {
        let mut watch = TreeCpuWatch::default();
        watch.read(std::process::id());
        assert!(watch.seen.keys().any(|&(pid, _)| pid == std::process::id()));
    }
}
