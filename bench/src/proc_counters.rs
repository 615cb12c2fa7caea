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
    // SAFETY: sysconf has no side effects.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    let mut threads = Vec::new();
    for task in std::fs::read_dir(format!("/proc/{pid}/task"))? {
        let Ok(stat) = std::fs::read_to_string(task?.path().join("stat")) else { continue };
        // The name sits in parentheses and may hold spaces; utime and stime are the 12th and
        // 13th fields after it.
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else { continue };
        let fields: Vec<&str> = stat[close + 1..].split_whitespace().collect();
        let ticks = |i: usize| fields.get(i).and_then(|f| f.parse::<f64>().ok()).unwrap_or(0.0);
        threads.push((stat[open + 1..close].to_owned(), (ticks(11) + ticks(12)) / hz));
    }
    Ok(threads)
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
