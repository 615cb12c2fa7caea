//! Which CPUs the cost benchmark's processes run on: all on one CPU, as a run in one process
//! has, or wherever the scheduler puts them.

use anyhow::Context;
use nix::errno::Errno;
use nix::sched::{CpuSet, sched_getaffinity, sched_setaffinity};
use nix::unistd::Pid;

/// The CPUs this process may use, as it was started (`taskset` narrows them).
pub fn allowed_cpus() -> anyhow::Result<CpuSet> {
    sched_getaffinity(Pid::from_raw(0)).context("cannot read this process's CPU affinity")
}

/// The CPUs of `set`, in order.
pub fn cpus_of(set: &CpuSet) -> Vec<usize> {
    (0..CpuSet::count()).filter(|&cpu| set.is_set(cpu).unwrap_or(false)).collect()
}

/// A set of one CPU.
pub fn only(cpu: usize) -> anyhow::Result<CpuSet> {
    let mut set = CpuSet::new();
    set.set(cpu).with_context(|| format!("CPU {cpu} is beyond what the kernel's CPU sets hold"))?;
    Ok(set)
}

/// Puts every thread of process `pid` on `cpus`. Threads started later inherit their creator's
/// CPUs, so a process placed after its threads have started stays placed.
pub fn place_process(pid: u32, cpus: &CpuSet) -> anyhow::Result<()> {
    let tasks = format!("/proc/{pid}/task");
    for task in std::fs::read_dir(&tasks).with_context(|| format!("cannot list the threads in {tasks}"))? {
        let Some(tid) = task?.file_name().to_str().and_then(|name| name.parse::<i32>().ok()) else { continue };
        match sched_setaffinity(Pid::from_raw(tid), cpus) {
            // A thread that ended since the listing has nothing left to place.
            Ok(()) | Err(Errno::ESRCH) => {}
            Err(error) => {
                return Err(error).with_context(|| format!("cannot set the CPUs of thread {tid} of process {pid}"));
            }
        }
    }
    Ok(())
}
