//! A calibration's store: one SQLite file with what the calibration was started with and every
//! measurement as it came in, so that a stopped calibration resumes by replaying them (the
//! calibration is deterministic given its measurements) and measures only what is missing.

use super::run::MeasureId;
use crate::lease_ledger;
use crate::sqlite::{Database, StoreError};
use gaitfarm_protocol::measurement::ArcMeasurement;
use rusqlite::{OptionalExtension, params};
use std::path::Path;

/// 2: the leases.
pub const CALIBRATION_SCHEMA_VERSION: i64 = 2;

const UPGRADES: &[(i64, &str)] = &[(1, lease_ledger::SCHEMA)];

const SCHEMA: &str = "
CREATE TABLE measurements (
    seq         INTEGER PRIMARY KEY,
    id          TEXT NOT NULL UNIQUE,  -- JSON: which sweep step or which point in which round
    measurement TEXT,                  -- JSON: requested and measured speeds; NULL if not measurable
    committed_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);
";

pub struct CalibrationStore {
    db: Database,
}

impl CalibrationStore {
    /// A new store holding `setup` (what the calibration needs to start again); refuses to
    /// overwrite an existing one.
    pub fn create(path: &Path, setup: &serde_json::Value) -> Result<Self, StoreError> {
        let meta = [("setup", setup.to_string())];
        let schema = format!("{SCHEMA}{}", lease_ledger::SCHEMA);
        Ok(Self { db: Database::create(path, &schema, CALIBRATION_SCHEMA_VERSION, &meta)? })
    }

    pub fn open(path: &Path) -> Result<Self, StoreError> {
        Ok(Self { db: Database::open(path, CALIBRATION_SCHEMA_VERSION, UPGRADES)? })
    }

    /// The file under the measurements: its meta values and the lease ledger.
    pub fn database(&self) -> &Database {
        &self.db
    }

    pub fn setup(&self) -> Result<serde_json::Value, StoreError> {
        self.db.meta_json("setup")
    }

    /// Records a measurement once and returns its sequence number; a second one for the same
    /// id is ignored (`None`).
    pub fn record(&self, id: &MeasureId, measurement: Option<&ArcMeasurement>) -> Result<Option<u64>, StoreError> {
        let measurement = measurement.map(serde_json::to_string).transpose()?;
        let inserted = self.db.connection.execute(
            "INSERT OR IGNORE INTO measurements (seq, id, measurement)
             VALUES ((SELECT COALESCE(MAX(seq), 0) + 1 FROM measurements), ?1, ?2)",
            params![serde_json::to_string(id)?, measurement],
        )?;
        Ok((inserted == 1).then(|| self.db.connection.last_insert_rowid() as u64))
    }

    pub fn has(&self, id: &MeasureId) -> Result<bool, StoreError> {
        let found: Option<i64> = self
            .db
            .connection
            .query_row("SELECT seq FROM measurements WHERE id = ?1", params![serde_json::to_string(id)?], |row| {
                row.get(0)
            })
            .optional()?;
        Ok(found.is_some())
    }

    /// Every measurement, in the order it came in.
    pub fn measurements(&self) -> Result<Vec<(MeasureId, Option<ArcMeasurement>)>, StoreError> {
        let mut statement = self.db.connection.prepare("SELECT id, measurement FROM measurements ORDER BY seq")?;
        let rows = statement.query_map([], |row| Ok((row.get::<_, String>(0)?, row.get::<_, Option<String>>(1)?)))?;
        let mut all = Vec::new();
        for row in rows {
            let (id, measurement) = row?;
            all.push((serde_json::from_str(&id)?, measurement.map(|m| serde_json::from_str(&m)).transpose()?));
        }
        Ok(all)
    }
}
