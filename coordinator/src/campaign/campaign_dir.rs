//! The directory a campaign lives in: its plan (`campaign.json`), and a directory per run as
//! `gaitfarm farm --run-dir` would make it (its store, its `config.json`, its best sets at the
//! end). Created once; every later start, after a crash or an interruption, reads the plan and
//! resumes each run that has a store.

use super::plan::{CampaignPlan, PLAN_FILE, PlannedRun};
use crate::evolution::run::{Run, RunError};
use crate::evolution::run_dir::{DirLock, RunDirError, STORE_FILE, lock_run_dir, resume_run, start_run};
use std::path::{Path, PathBuf};

/// Each run's resolved configuration inside its directory: `gaitfarm farm --config` runs it
/// alone.
pub const RUN_CONFIG_FILE: &str = "config.json";

#[derive(Debug, thiserror::Error)]
pub enum CampaignDirError {
    #[error("{0} already holds a campaign; continue it with --resume, or give another --dir")]
    Exists(PathBuf),
    #[error("{0} holds no campaign ({PLAN_FILE} is missing): start it with a campaign file first")]
    Missing(PathBuf),
    #[error("cannot read the campaign's plan {0}: {1}")]
    Read(PathBuf, String),
    #[error("cannot write {0}: {1}")]
    Write(PathBuf, std::io::Error),
    #[error(transparent)]
    RunDir(#[from] RunDirError),
}

/// Makes `dir` the home of `plan`: its plan and every run's configuration written. Refuses a
/// directory that holds a campaign already.
pub fn create(dir: &Path, plan: &CampaignPlan) -> Result<(), CampaignDirError> {
    let path = dir.join(PLAN_FILE);
    if path.exists() {
        return Err(CampaignDirError::Exists(dir.to_owned()));
    }
    std::fs::create_dir_all(dir).map_err(|e| CampaignDirError::Write(dir.to_owned(), e))?;
    for run in &plan.runs {
        let run_dir = plan.run_dir(dir, run);
        std::fs::create_dir_all(&run_dir).map_err(|e| CampaignDirError::Write(run_dir.clone(), e))?;
        write_json(&run_dir.join(RUN_CONFIG_FILE), &run.config)?;
    }
    // The plan last, written whole or not at all: a directory with a plan is a campaign.
    write_json(&path, plan)
}

fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), CampaignDirError> {
    let json = serde_json::to_string_pretty(value).map_err(|e| CampaignDirError::Write(path.to_owned(), e.into()))?;
    let partial = path.with_extension("json.partial");
    std::fs::write(&partial, json + "\n").map_err(|e| CampaignDirError::Write(partial.clone(), e))?;
    std::fs::rename(&partial, path).map_err(|e| CampaignDirError::Write(path.to_owned(), e))
}

/// The plan kept in `dir`.
pub fn read_plan(dir: &Path) -> Result<CampaignPlan, CampaignDirError> {
    let path = dir.join(PLAN_FILE);
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(CampaignDirError::Missing(dir.to_owned())),
        Err(e) => return Err(CampaignDirError::Read(path, e.to_string())),
    };
    serde_json::from_str(&text).map_err(|e| CampaignDirError::Read(path, e.to_string()))
}

/// A run's directory, held by this process while it serves the run.
pub struct OpenRun {
    pub planned: PlannedRun,
    pub dir: PathBuf,
    _lock: DirLock,
}

/// Takes the campaign's directory and every run's for this process, and opens each run:
/// resumed where it has a store, started where not.
pub fn open_runs(dir: &Path, plan: &CampaignPlan) -> Result<(DirLock, Vec<(OpenRun, Run)>), CampaignDirError> {
    let campaign_lock = lock_run_dir(dir)?;
    let mut runs = Vec::with_capacity(plan.runs.len());
    for planned in &plan.runs {
        let run_dir = plan.run_dir(dir, planned);
        let lock = lock_run_dir(&run_dir)?;
        let run = open_run(&run_dir, planned)?;
        runs.push((OpenRun { planned: planned.clone(), dir: run_dir, _lock: lock }, run));
    }
    Ok((campaign_lock, runs))
}

fn open_run(dir: &Path, planned: &PlannedRun) -> Result<Run, CampaignDirError> {
    let store = dir.join(STORE_FILE);
    if !store.exists() {
        return Ok(start_run(planned.config.clone(), dir)?);
    }
    match resume_run(dir) {
        Err(RunDirError::Resume(_, RunError::NoState)) => {
            // Killed while its store was being made: nothing was evaluated; start it again.
            tracing::warn!(dir = %dir.display(), "the run's store was never started; starting it afresh");
            std::fs::remove_file(&store).map_err(|e| CampaignDirError::Write(store.clone(), e))?;
            Ok(start_run(planned.config.clone(), dir)?)
        }
        opened => Ok(opened?),
    }
}
