//! The run store: one SQLite file per run that anyone can open with standard tools. It holds the
//! run's configuration, every individual (genes, parents, operator) and every evaluation with
//! all its terms, the worker, the timings and the attempts. An evaluation is recorded at most
//! once: a late or duplicate result for the same job id is ignored, and the caller learns which
//! it was, so that it acknowledges only what is committed.

use rusqlite::{Connection, OptionalExtension, params};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Bumped whenever the schema changes; a store of another version is refused.
pub const SCHEMA_VERSION: i64 = 1;

const SCHEMA: &str = "
CREATE TABLE meta (
    key   TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
CREATE TABLE individuals (
    population TEXT    NOT NULL,   -- 'forward' or 'backward'
    id         INTEGER NOT NULL,
    generation INTEGER NOT NULL,   -- the generation it was made for
    genes      TEXT    NOT NULL,   -- JSON: the Table 1 parameter set
    origin     TEXT    NOT NULL,   -- JSON: known, mutation of a parent, recombination of two
    PRIMARY KEY (population, id)
);
CREATE TABLE evaluations (
    job_id           TEXT PRIMARY KEY,
    generation       INTEGER NOT NULL,
    forward_id       INTEGER NOT NULL,
    backward_id      INTEGER NOT NULL,
    worker           TEXT    NOT NULL,
    attempts         INTEGER NOT NULL,
    wall_s           REAL    NOT NULL,
    forward_fitness  REAL    NOT NULL,
    backward_fitness REAL,            -- NULL when aborted in the forward part
    combined         REAL    NOT NULL,
    aborted          TEXT,            -- why, when aborted
    outcome          TEXT    NOT NULL, -- JSON: every term of both parts
    committed_at     TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);
";

#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("a run store already exists at {0}; use --resume to continue it, or choose another run directory")]
    Exists(PathBuf),
    #[error("there is no run store at {0}")]
    Missing(PathBuf),
    #[error("the run store {path} has schema version {found}, this program reads version {SCHEMA_VERSION}")]
    Version { path: PathBuf, found: i64 },
    #[error("the run store failed: {0}")]
    Sqlite(#[from] rusqlite::Error),
    #[error("a stored value is not valid JSON: {0}")]
    Json(#[from] serde_json::Error),
}

/// One committed evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvaluationRecord {
    pub job_id: String,
    pub generation: u32,
    pub forward_id: u64,
    pub backward_id: u64,
    pub worker: String,
    pub attempts: u32,
    pub wall_s: f64,
    pub forward_fitness: f64,
    pub backward_fitness: Option<f64>,
    pub combined: f64,
    pub aborted: Option<String>,
    /// Every term of both parts, as JSON.
    pub outcome: String,
}

/// One stored individual.
#[derive(Debug, Clone, PartialEq)]
pub struct IndividualRecord {
    pub population: String,
    pub id: u64,
    pub generation: u32,
    pub genes: serde_json::Value,
    pub origin: serde_json::Value,
}

pub struct Store {
    connection: Connection,
}

impl Store {
    /// Creates a new store; refuses to overwrite an existing one.
    pub fn create(path: &Path, config: &serde_json::Value) -> Result<Self, StoreError> {
        if path.exists() {
            return Err(StoreError::Exists(path.to_owned()));
        }
        let mut connection = Connection::open(path)?;
        connection.pragma_update(None, "journal_mode", "WAL")?;
        let transaction = connection.transaction()?;
        transaction.execute_batch(SCHEMA)?;
        transaction.execute(
            "INSERT INTO meta (key, value) VALUES ('schema_version', ?1)",
            params![SCHEMA_VERSION.to_string()],
        )?;
        transaction.execute("INSERT INTO meta (key, value) VALUES ('config', ?1)", params![config.to_string()])?;
        transaction.commit()?;
        Ok(Self { connection })
    }

    /// Opens an existing store of this schema version.
    pub fn open(path: &Path) -> Result<Self, StoreError> {
        if !path.exists() {
            return Err(StoreError::Missing(path.to_owned()));
        }
        let connection = Connection::open(path)?;
        let found: Option<String> = connection
            .query_row("SELECT value FROM meta WHERE key = 'schema_version'", [], |row| row.get(0))
            .optional()?;
        let found = found.and_then(|v| v.parse::<i64>().ok()).unwrap_or(0);
        if found != SCHEMA_VERSION {
            return Err(StoreError::Version { path: path.to_owned(), found });
        }
        Ok(Self { connection })
    }

    pub fn config(&self) -> Result<serde_json::Value, StoreError> {
        let text: String =
            self.connection.query_row("SELECT value FROM meta WHERE key = 'config'", [], |row| row.get(0))?;
        Ok(serde_json::from_str(&text)?)
    }

    /// Sets a piece of the run's state (the random generator's, say) under a key.
    pub fn set_meta(&self, key: &str, value: &str) -> Result<(), StoreError> {
        self.connection.execute(
            "INSERT INTO meta (key, value) VALUES (?1, ?2) ON CONFLICT (key) DO UPDATE SET value = excluded.value",
            params![key, value],
        )?;
        Ok(())
    }

    pub fn meta(&self, key: &str) -> Result<Option<String>, StoreError> {
        Ok(self
            .connection
            .query_row("SELECT value FROM meta WHERE key = ?1", params![key], |row| row.get(0))
            .optional()?)
    }

    pub fn record_individual(&self, individual: &IndividualRecord) -> Result<(), StoreError> {
        self.connection.execute(
            "INSERT OR IGNORE INTO individuals (population, id, generation, genes, origin) VALUES (?1, ?2, ?3, ?4, ?5)",
            params![
                individual.population,
                individual.id as i64,
                individual.generation,
                individual.genes.to_string(),
                individual.origin.to_string()
            ],
        )?;
        Ok(())
    }

    pub fn individuals(&self, population: &str) -> Result<Vec<IndividualRecord>, StoreError> {
        let mut statement = self.connection.prepare(
            "SELECT population, id, generation, genes, origin FROM individuals WHERE population = ?1 ORDER BY id",
        )?;
        let rows = statement.query_map(params![population], |row| {
            Ok((
                row.get::<_, String>(0)?,
                row.get::<_, i64>(1)?,
                row.get::<_, u32>(2)?,
                row.get::<_, String>(3)?,
                row.get::<_, String>(4)?,
            ))
        })?;
        let mut individuals = Vec::new();
        for row in rows {
            let (population, id, generation, genes, origin) = row?;
            individuals.push(IndividualRecord {
                population,
                id: id as u64,
                generation,
                genes: serde_json::from_str(&genes)?,
                origin: serde_json::from_str(&origin)?,
            });
        }
        Ok(individuals)
    }

    /// Commits an evaluation. Returns `false`, changing nothing, when the job was already
    /// recorded: evaluations happen at least once and are recorded exactly once.
    pub fn record_evaluation(&self, e: &EvaluationRecord) -> Result<bool, StoreError> {
        let inserted = self.connection.execute(
            "INSERT OR IGNORE INTO evaluations (job_id, generation, forward_id, backward_id, worker, attempts, wall_s,
                 forward_fitness, backward_fitness, combined, aborted, outcome)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12)",
            params![
                e.job_id,
                e.generation,
                e.forward_id as i64,
                e.backward_id as i64,
                e.worker,
                e.attempts,
                e.wall_s,
                e.forward_fitness,
                e.backward_fitness,
                e.combined,
                e.aborted,
                e.outcome
            ],
        )?;
        Ok(inserted == 1)
    }

    pub fn evaluations(&self) -> Result<Vec<EvaluationRecord>, StoreError> {
        let mut statement = self.connection.prepare(
            "SELECT job_id, generation, forward_id, backward_id, worker, attempts, wall_s, forward_fitness,
                    backward_fitness, combined, aborted, outcome FROM evaluations ORDER BY generation, job_id",
        )?;
        let rows = statement.query_map([], |row| {
            Ok(EvaluationRecord {
                job_id: row.get(0)?,
                generation: row.get(1)?,
                forward_id: row.get::<_, i64>(2)? as u64,
                backward_id: row.get::<_, i64>(3)? as u64,
                worker: row.get(4)?,
                attempts: row.get(5)?,
                wall_s: row.get(6)?,
                forward_fitness: row.get(7)?,
                backward_fitness: row.get(8)?,
                combined: row.get(9)?,
                aborted: row.get(10)?,
                outcome: row.get(11)?,
            })
        })?;
        Ok(rows.collect::<Result<Vec<_>, _>>()?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(job: &str, worker: &str) -> EvaluationRecord {
        EvaluationRecord {
            job_id: job.into(),
            generation: 0,
            forward_id: 3,
            backward_id: 4,
            worker: worker.into(),
            attempts: 1,
            wall_s: 1.5,
            forward_fitness: 95.5,
            backward_fitness: None,
            combined: 12.0,
            aborted: Some("the robot fell".into()),
            outcome: "{}".into(),
        }
    }

    #[test]
    fn a_result_is_recorded_exactly_once() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.sqlite");
        let store = Store::create(&path, &serde_json::json!({"seed": 1})).unwrap();
        assert!(store.record_evaluation(&record("g0-j3", "worker-a")).unwrap());
        // The same job again, from a worker whose lease had expired: ignored.
        assert!(!store.record_evaluation(&record("g0-j3", "worker-b")).unwrap());
        let stored = store.evaluations().unwrap();
        assert_eq!(stored, vec![record("g0-j3", "worker-a")]);
    }

    #[test]
    fn a_store_survives_reopening_and_refuses_to_be_overwritten() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.sqlite");
        {
            let store = Store::create(&path, &serde_json::json!({"seed": 9})).unwrap();
            store.set_meta("rng", "abc").unwrap();
            store.set_meta("rng", "def").unwrap();
            let individual = IndividualRecord {
                population: "forward".into(),
                id: 7,
                generation: 2,
                genes: serde_json::json!({"x_f": 1.0}),
                origin: serde_json::json!({"Mutation": {"parent": 3}}),
            };
            store.record_individual(&individual).unwrap();
            store.record_evaluation(&record("g2-j7", "w")).unwrap();
        }
        assert!(matches!(Store::create(&path, &serde_json::json!({})), Err(StoreError::Exists(_))));
        let store = Store::open(&path).unwrap();
        assert_eq!(store.config().unwrap()["seed"], 9);
        assert_eq!(store.meta("rng").unwrap().as_deref(), Some("def"));
        assert_eq!(store.individuals("forward").unwrap()[0].id, 7);
        assert_eq!(store.evaluations().unwrap().len(), 1);
        assert!(matches!(Store::open(&dir.path().join("nope.sqlite")), Err(StoreError::Missing(_))));
    }

    #[test]
    fn another_schema_version_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.sqlite");
        let store = Store::create(&path, &serde_json::json!({})).unwrap();
        store.set_meta("schema_version", "99").unwrap();
        drop(store);
        let error = Store::open(&path).err().unwrap();
        assert!(error.to_string().contains("schema version 99"));
    }
}
