//! Keeps a farm's child processes running: one that fails is started again after a pause that
//! doubles with each failure in a row, up to a limit of restarts per minute, past which the
//! child is taken to be broken and the farm gives up with its log. A child that exits
//! successfully has done its part (a worker at the run's end) and stays stopped. Each start
//! writes the child's pid to `NAME.pid` beside its log, for whoever wants to signal it.

use crate::children::{ChildProcess, Log};
use std::path::{Path, PathBuf};
use std::process::ExitStatus;
use std::time::{Duration, Instant};

/// Restarts allowed per child within a minute.
pub const RESTARTS_PER_MINUTE: usize = 6;
const FIRST_PAUSE: Duration = Duration::from_millis(500);
const MAX_PAUSE: Duration = Duration::from_secs(8);
/// A child that ran this long before failing is restarted after the first pause again.
const STEADY: Duration = Duration::from_secs(60);
const CHECK_EVERY: Duration = Duration::from_millis(200);

pub struct Supervised {
    name: String,
    args: Vec<String>,
    /// The arguments of every start after the first (a coordinator resumes its run).
    restart_args: Vec<String>,
    log: PathBuf,
    /// The network namespace every start runs in, where not this process's.
    netns: Option<PathBuf>,
    child: Option<ChildProcess>,
    started: Instant,
    /// When a failed child is to be started again.
    restart_at: Option<Instant>,
    pause: Duration,
    recent_restarts: Vec<Instant>,
    restarts: u32,
    done: bool,
}

impl Supervised {
    /// Starts `gaitfarm ARGS...`, logging to `LOGS/NAME.log`.
    pub fn start(name: &str, args: Vec<String>, restart_args: Vec<String>, logs: &Path) -> anyhow::Result<Self> {
        Self::start_in(name, args, restart_args, logs, None)
    }

    /// [`Supervised::start`] in the network namespace at `netns`, every restart too.
    pub fn start_in(
        name: &str,
        args: Vec<String>,
        restart_args: Vec<String>,
        logs: &Path,
        netns: Option<&Path>,
    ) -> anyhow::Result<Self> {
        let mut supervised = Self {
            name: name.to_owned(),
            args,
            restart_args,
            log: logs.join(format!("{name}.log")),
            netns: netns.map(Path::to_owned),
            child: None,
            started: Instant::now(),
            restart_at: None,
            pause: FIRST_PAUSE,
            recent_restarts: Vec::new(),
            restarts: 0,
            done: false,
        };
        let args = supervised.args.clone();
        supervised.spawn(&args)?;
        Ok(supervised)
    }

    fn spawn(&mut self, args: &[String]) -> anyhow::Result<()> {
        let child = ChildProcess::spawn_in(&self.name, args, Log::File(&self.log), self.netns.as_deref())?;
        let pid_file = self.log.with_extension("pid");
        if let Err(error) = std::fs::write(&pid_file, format!("{}\n", child.id())) {
            tracing::warn!(file = %pid_file.display(), %error, "cannot write the pid file");
        }
        tracing::debug!(child = %self.name, pid = child.id(), "started");
        self.child = Some(child);
        self.started = Instant::now();
        Ok(())
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn log(&self) -> &Path {
        &self.log
    }

    /// The running child's process id (none while it waits to be started again).
    pub fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(ChildProcess::id)
    }

    /// Whether the child has exited successfully, its part done, and stays stopped.
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// The child's exit status if it has exited since the last look (and is not restarted yet).
    pub fn exited(&mut self) -> Option<ExitStatus> {
        self.child.as_mut()?.exited()
    }

    /// Whether the child is running now (not exited, nor waiting to be started again).
    pub fn is_running(&mut self) -> bool {
        self.child.as_mut().is_some_and(ChildProcess::is_running)
    }

    /// Looks at the child once: notes an exit, restarts a failed one when its pause is over.
    /// Errors when the child fails too often to be worth restarting.
    fn check(&mut self, now: Instant) -> anyhow::Result<()> {
        if self.done {
            return Ok(());
        }
        if let Some(status) = self.exited() {
            self.child = None;
            if status.success() {
                tracing::info!(child = %self.name, "exited after its work");
                self.done = true;
                return Ok(());
            }
            self.recent_restarts.retain(|t| now.duration_since(*t) < Duration::from_secs(60));
            if self.recent_restarts.len() >= RESTARTS_PER_MINUTE {
                anyhow::bail!(
                    "{} failed {} times within a minute ({status}); giving up. Its log ({}):\n{}",
                    self.name,
                    RESTARTS_PER_MINUTE + 1,
                    self.log.display(),
                    log_tail(&self.log)
                );
            }
            if now.duration_since(self.started) >= STEADY {
                self.pause = FIRST_PAUSE;
            }
            tracing::warn!(child = %self.name, %status, pause = ?self.pause, "child failed; starting it again");
            self.restart_at = Some(now + self.pause);
            self.pause = (self.pause * 2).min(MAX_PAUSE);
        }
        if self.restart_at.is_some_and(|at| now >= at) {
            self.restart_at = None;
            self.recent_restarts.push(now);
            self.restarts += 1;
            let args = self.restart_args.clone();
            self.spawn(&args)?;
            tracing::info!(child = %self.name, restarts = self.restarts, "child started again");
        }
        Ok(())
    }
}

/// A farm's children, in the order they were started, stopped in the reverse order when
/// dropped (workers before the router they talk through).
#[derive(Default)]
pub struct Children(Vec<Supervised>);

impl Children {
    /// Adds a started child; returns it.
    pub fn push(&mut self, child: Supervised) -> &mut Supervised {
        self.0.push(child);
        let last = self.0.len() - 1;
        &mut self.0[last]
    }

    pub fn find(&mut self, name: &str) -> Option<&mut Supervised> {
        self.0.iter_mut().find(|c| c.name == name)
    }

    /// Watches the children until one fails for good; returns why.
    pub async fn supervise(&mut self) -> anyhow::Error {
        loop {
            if let Err(error) = self.check() {
                return error;
            }
            tokio::time::sleep(CHECK_EVERY).await;
        }
    }

    /// Looks at every child once (see [`Children::supervise`]), for a caller with a loop of
    /// its own; errors when one fails for good.
    pub fn check(&mut self) -> anyhow::Result<()> {
        let now = Instant::now();
        self.0.iter_mut().try_for_each(|child| child.check(now))
    }

    /// How often each child that was restarted was, by name.
    pub fn restarts(&self) -> std::collections::BTreeMap<String, u32> {
        self.0.iter().filter(|c| c.restarts > 0).map(|c| (c.name.clone(), c.restarts)).collect()
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        while let Some(child) = self.0.pop() {
            drop(child);
        }
    }
}

/// The last lines of a log, for an error message.
pub fn log_tail(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(8)..].join("\n")
}
