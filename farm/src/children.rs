//! Child processes of this same executable (or of `$GAITFARM_EXE`), killed when their handle
//! drops, so that neither an error nor Ctrl-C leaves orphans behind.

use anyhow::Context;
use gaitfarm_net::credentials::{CREDENTIALS_FILE_ENV, PASSWORD_ENV, USER_ENV, USERS_FILE_ENV};
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The gaitfarm executable children are started from, where it is not this process's own
/// (a test's process is its test harness).
pub const EXECUTABLE_ENV: &str = "GAITFARM_EXE";

pub struct ChildProcess {
    name: String,
    child: Child,
}

/// Where a child's log (its standard error) goes.
pub enum Log<'a> {
    /// Our own standard error.
    Inherit,
    Discard,
    File(&'a Path),
}

impl ChildProcess {
    /// Starts `gaitfarm ARGS...`.
    pub fn spawn(name: &str, args: &[String], log: Log) -> anyhow::Result<Self> {
        Self::spawn_in(name, args, log, None)
    }

    /// Starts `gaitfarm ARGS...` in the network namespace at `netns` (such as
    /// `/var/run/netns/NAME`, a host of its own), or in this process's where `None`.
    pub fn spawn_in(name: &str, args: &[String], log: Log, netns: Option<&Path>) -> anyhow::Result<Self> {
        let exe = match std::env::var_os(EXECUTABLE_ENV) {
            Some(exe) => std::path::PathBuf::from(exe),
            None => std::env::current_exe().context("cannot find the gaitfarm executable")?,
        };
        let mut command = Command::new(exe);
        // Opened here: the child, between fork and exec, may only make system calls.
        let netns = match netns {
            Some(path) => Some(
                std::fs::File::open(path)
                    .with_context(|| format!("cannot open the network namespace {}", path.display()))?,
            ),
            None => None,
        };
        #[cfg(target_os = "linux")]
        {
            use std::os::fd::AsRawFd;
            use std::os::unix::process::CommandExt;
            let netns = netns.as_ref().map(AsRawFd::as_raw_fd);
            // SAFETY: prctl and setns are async-signal-safe; the closure allocates nothing.
            // prctl makes the kernel send SIGTERM to the child if this process dies without
            // dropping the handle; setns moves the child, alone, into the namespace.
            unsafe {
                command.pre_exec(move || {
                    libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                    if let Some(fd) = netns
                        && libc::setns(fd, libc::CLONE_NEWNET) != 0
                    {
                        return Err(std::io::Error::last_os_error());
                    }
                    Ok(())
                });
            }
        }
        // Every child joins a router that this process started and that authenticates nobody;
        // credentials in the environment, meant for a farm over hosts, would make its sessions
        // insist on authenticating and be refused.
        for variable in [CREDENTIALS_FILE_ENV, USER_ENV, PASSWORD_ENV, USERS_FILE_ENV] {
            command.env_remove(variable);
        }
        let child = command
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(match log {
                Log::Inherit => Stdio::inherit(),
                Log::Discard => Stdio::null(),
                // Appended to, so that a resumed farm keeps the logs of the run's first part.
                Log::File(path) => std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(path)
                    .with_context(|| format!("cannot open the log file {}", path.display()))?
                    .into(),
            })
            .spawn()
            .with_context(|| format!("cannot start {name}"))?;
        Ok(Self { name: name.to_owned(), child })
    }

    pub fn id(&self) -> u32 {
        self.child.id()
    }

    /// Whether the child is still running.
    pub fn is_running(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }

    /// The child's exit status, once it has exited.
    pub fn exited(&mut self) -> Option<ExitStatus> {
        self.child.try_wait().ok().flatten()
    }
}

/// How long a child may take to stop after SIGTERM before it is killed.
const GRACE: Duration = Duration::from_secs(3);

impl Drop for ChildProcess {
    fn drop(&mut self) {
        if !self.is_running() {
            let _ = self.child.wait();
            return;
        }
        tracing::debug!(child = %self.name, "stopping");
        // SIGTERM first, so that the child withdraws its tokens and closes its session cleanly.
        if let Ok(pid) = i32::try_from(self.child.id()) {
            // SAFETY: kill(2) on our own child's pid has no memory effects.
            unsafe { libc::kill(pid, libc::SIGTERM) };
        }
        let deadline = Instant::now() + GRACE;
        while self.is_running() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
