//! Whether two stores hold the same run: the configuration, the final state (populations,
//! optimizers, the random generator's position), every evaluation's job and outcome by job id
//! (the wall time aside, which no two runs share), every individual and every generation's
//! summary. What a campaign's run is checked against when the same run is made alone, and a
//! run under faults against one undisturbed.

use super::store::Store;
use crate::sqlite::StoreError;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// What a store holds, in the form two stores compare in.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredRun {
    pub config: Value,
    pub state: Value,
    /// By job id: the job and the outcome, its wall time zeroed.
    pub evaluations: BTreeMap<String, (Value, Value)>,
    /// Rows of evaluations: more than `evaluations` holds means one was recorded twice.
    pub rows: usize,
    pub individuals: Vec<(String, u64, u32, Value, Value)>,
    pub generations: Vec<Value>,
}

/// One part in which two runs differ, and how.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Difference {
    pub part: &'static str,
    pub how: String,
}

impl std::fmt::Display for Difference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.part, self.how)
    }
}

impl StoredRun {
    pub fn read(path: &Path) -> Result<Self, StoreError> {
        let store = Store::open(path)?;
        let state = store.database().meta("state")?.map(|text| serde_json::from_str(&text)).transpose()?;
        let config = store.config()?;
        let names: Vec<String> = ["forward", "backward", "single"].map(String::from).to_vec();
        let mut individuals = Vec::new();
        for population in &names {
            for record in store.individuals(population)? {
                individuals.push((record.population, record.id, record.generation, record.genes, record.origin));
            }
        }
        let stored = store.evaluations_from(0)?;
        let rows = stored.len();
        let mut evaluations = BTreeMap::new();
        for mut evaluation in stored {
            evaluation.outcome.wall_s = 0.0;
            let job = serde_json::to_value(&evaluation.job)?;
            evaluations.insert(evaluation.job_id, (job, serde_json::to_value(&evaluation.outcome)?));
        }
        let generations =
            store.generations()?.iter().map(serde_json::to_value).collect::<Result<Vec<_>, serde_json::Error>>()?;
        Ok(Self { config, state: state.unwrap_or(Value::Null), evaluations, rows, individuals, generations })
    }

    /// Every part in which `other` differs from this run; none for the same run.
    pub fn differences(&self, other: &StoredRun) -> Vec<Difference> {
        let mut differences = Vec::new();
        let mut differ = |part: &'static str, how: String| differences.push(Difference { part, how });
        if self.config != other.config {
            differ("configuration", "the runs were made with other configurations".into());
        }
        let lost = self.evaluations.keys().filter(|job| !other.evaluations.contains_key(*job)).count();
        let extra = other.evaluations.keys().filter(|job| !self.evaluations.contains_key(*job)).count();
        let differing = other
            .evaluations
            .iter()
            .filter(|(job, e)| self.evaluations.get(*job).is_some_and(|mine| mine != *e))
            .count();
        if lost + extra + differing > 0 {
            differ(
                "evaluations",
                format!("{lost} missing, {extra} not in the first, {differing} with another job or outcome"),
            );
        }
        if other.rows != other.evaluations.len() || self.rows != self.evaluations.len() {
            differ("evaluations", format!("recorded twice: {} rows for {} jobs", other.rows, other.evaluations.len()));
        }
        for (part, mine, theirs) in [
            ("populations", &self.state["populations"], &other.state["populations"]),
            ("optimizers", &self.state["optimizers"], &other.state["optimizers"]),
            ("random generator", &self.state["rng"], &other.state["rng"]),
            ("finished", &self.state["finished"], &other.state["finished"]),
        ] {
            if mine != theirs {
                differ(part, "differs".into());
            }
        }
        if self.individuals != other.individuals {
            differ(
                "individuals",
                format!("{} against {}, or their genes or origins", self.individuals.len(), other.individuals.len()),
            );
        }
        if self.generations != other.generations {
            differ(
                "generations",
                format!("{} summaries against {}, or their contents", self.generations.len(), other.generations.len()),
            );
        }
        differences
    }
}
