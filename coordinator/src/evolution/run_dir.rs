//! The directory a run lives in: its store, opened new or resumed, and the best parameter
//! sets written at its end.

use super::config::RunConfig;
use super::run::{Run, RunError};
use std::path::{Path, PathBuf};

/// The store's file name inside a run directory.
pub const STORE_FILE: &str = "run.sqlite";

/// `runs/{kind}-{unix time}`: where a run (or a calibration) is kept when no directory is named.
pub fn timestamped_run_dir(kind: &str) -> PathBuf {
    let seconds = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    PathBuf::from("runs").join(format!("{kind}-{seconds}"))
}

/// The lock file of a run directory that a coordinator serves.
pub const LOCK_FILE: &str = "coordinator.lock";

/// Why a run directory cannot be opened.
#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    #[error("the run in {dir} is already served by another coordinator (pid {holder}, in {lock}); stop it first")]
    Served { dir: PathBuf, holder: String, lock: PathBuf },
    #[error("cannot lock {0}: {1}")]
    Lock(PathBuf, String),
    #[error("cannot create the run directory {0}: {1}")]
    Create(PathBuf, std::io::Error),
    #[error("cannot start a run in {0}: {1}")]
    Start(PathBuf, RunError),
    #[error("cannot resume the run in {0}: {1}")]
    Resume(PathBuf, RunError),
    #[error("cannot write {0}: {1}")]
    Write(PathBuf, String),
}

/// A run directory held by this process: an exclusive lock on its `coordinator.lock`, which
/// names the holder's pid. The kernel lets go of it when the process ends, however it ends,
/// so a coordinator restarted after a crash takes the directory again at once.
pub struct DirLock {
    _file: nix::fcntl::Flock<std::fs::File>,
}

/// Takes `dir` for this process's coordinator (creating it), or says who holds it.
pub fn lock_run_dir(dir: &Path) -> Result<DirLock, RunDirError> {
    use std::io::{Read, Seek, Write};
    std::fs::create_dir_all(dir).map_err(|e| RunDirError::Create(dir.to_owned(), e))?;
    let path = dir.join(LOCK_FILE);
    let lock_error = |e: &dyn std::fmt::Display| RunDirError::Lock(path.clone(), e.to_string());
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(|e| lock_error(&e))?;
    let mut file = match nix::fcntl::Flock::lock(file, nix::fcntl::FlockArg::LockExclusiveNonblock) {
        Ok(locked) => locked,
        Err((mut file, nix::errno::Errno::EWOULDBLOCK)) => {
            let mut holder = String::new();
            let _ = file.read_to_string(&mut holder);
            let holder = if holder.trim().is_empty() { "unknown".to_owned() } else { holder.trim().to_owned() };
            return Err(RunDirError::Served { dir: dir.to_owned(), holder, lock: path });
        }
        Err((_, errno)) => return Err(lock_error(&errno)),
    };
    file.set_len(0).map_err(|e| lock_error(&e))?;
    file.rewind().map_err(|e| lock_error(&e))?;
    writeln!(file, "{}", std::process::id()).map_err(|e| lock_error(&e))?;
    Ok(DirLock { _file: file })
}

/// Starts a new run of `config` in `dir`.
pub fn start_run(config: RunConfig, dir: &Path) -> Result<Run, RunDirError> {
    std::fs::create_dir_all(dir).map_err(|e| RunDirError::Create(dir.to_owned(), e))?;
    Run::start(config, &dir.join(STORE_FILE)).map_err(|e| RunDirError::Start(dir.to_owned(), e))
}

/// Resumes the run stored in `dir`.
pub fn resume_run(dir: &Path) -> Result<Run, RunDirError> {
    let run = Run::resume(&dir.join(STORE_FILE)).map_err(|e| RunDirError::Resume(dir.to_owned(), e))?;
    tracing::info!(generation = run.generation(), dir = %dir.display(), "resumed");
    Ok(run)
}

/// Writes each population's best parameter set as `best-{population}.json`.
pub fn write_best(run: &Run, dir: &Path) -> Result<Vec<PathBuf>, RunDirError> {
    let mut paths = Vec::new();
    for (population, best) in run.best() {
        let path = dir.join(format!("best-{population}.json"));
        let json =
            serde_json::to_string_pretty(&best.gait).map_err(|e| RunDirError::Write(path.clone(), e.to_string()))?;
        std::fs::write(&path, json + "\n").map_err(|e| RunDirError::Write(path.clone(), e.to_string()))?;
        paths.push(path);
    }
    Ok(paths)
}
