//! `gaitfarm compare A B`: whether two runs, or two sets of runs by name (a campaign's against
//! the same runs made alone, say), stored the same: configuration, final populations and state,
//! every evaluation, individual and generation, the wall times aside. Exits 1 when any differs.

use anyhow::{Context, bail};
use gaitfarm_coordinator::evolution::run_dir::STORE_FILE;
use gaitfarm_coordinator::evolution::same_run::StoredRun;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A run's directory (or its run.sqlite), or a directory of runs' directories (a
    /// campaign's, say), each compared with B's run of the same name
    pub a: PathBuf,
    /// The run, or the directory of runs, to compare A with
    pub b: PathBuf,
}

/// The runs under `path`, by name: itself if it is a run, else each directory in it that is.
fn runs(path: &Path) -> anyhow::Result<Vec<(String, PathBuf)>> {
    if path.is_file() {
        return Ok(vec![(path.display().to_string(), path.to_owned())]);
    }
    if path.join(STORE_FILE).exists() {
        return Ok(vec![(path.display().to_string(), path.join(STORE_FILE))]);
    }
    let mut runs = Vec::new();
    for entry in std::fs::read_dir(path).with_context(|| format!("cannot read {}", path.display()))? {
        let entry = entry?;
        let store = entry.path().join(STORE_FILE);
        if store.exists() {
            runs.push((entry.file_name().to_string_lossy().into_owned(), store));
        }
    }
    runs.sort();
    if runs.is_empty() {
        bail!("{} holds no run (no {STORE_FILE} in it or in any directory in it)", path.display());
    }
    Ok(runs)
}

fn is_run(path: &Path) -> bool {
    path.is_file() || path.join(STORE_FILE).exists()
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let (a, b) = (runs(&args.a)?, runs(&args.b)?);
    let pairs: Vec<(String, PathBuf, PathBuf)> = match (a.as_slice(), b.as_slice()) {
        // Two runs, whatever their names.
        ([(name, a)], [(_, b)]) if is_run(&args.a) && is_run(&args.b) => vec![(name.clone(), a.clone(), b.clone())],
        _ => {
            let mut pairs = Vec::new();
            for (name, store) in &a {
                match b.iter().find(|(other, _)| other == name) {
                    Some((_, other)) => pairs.push((name.clone(), store.clone(), other.clone())),
                    None => bail!("{} has no run {name} to compare with {}", args.b.display(), store.display()),
                }
            }
            pairs
        }
    };
    let mut differing = 0;
    for (name, a, b) in &pairs {
        let first = StoredRun::read(a).with_context(|| format!("cannot read {}", a.display()))?;
        let second = StoredRun::read(b).with_context(|| format!("cannot read {}", b.display()))?;
        let differences = first.differences(&second);
        if differences.is_empty() {
            println!("{name}: the same run ({} evaluations)", first.evaluations.len());
        } else {
            differing += 1;
            let how: Vec<String> = differences.iter().map(ToString::to_string).collect();
            println!("{name}: DIFFERENT: {}", how.join("; "));
        }
    }
    if differing > 0 {
        bail!("{differing} of {} runs differ", pairs.len());
    }
    println!("all {} identical", pairs.len());
    Ok(())
}
