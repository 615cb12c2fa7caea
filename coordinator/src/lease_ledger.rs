//! Every lease a coordinator hands out, kept in its store before the worker hears of it, so
//! that a coordinator started again with `--resume` still knows which workers may hand in a
//! result for each open job. Both stores (a run's, a calibration's) hold this table.

use crate::sqlite::{Database, StoreError};
use gaitfarm_protocol::ClientId;
use rusqlite::params;

pub(crate) const SCHEMA: &str = "
CREATE TABLE leases (
    job_id     TEXT    NOT NULL,
    lease      INTEGER NOT NULL, -- the lease number's 64 bits, as SQLite's signed integer
    worker     TEXT    NOT NULL,
    granted_at TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);
CREATE INDEX leases_by_job ON leases (job_id);
";

impl Database {
    /// Keeps a lease before it is handed out.
    pub fn record_lease(&self, job_id: &str, lease: u64, worker: &ClientId) -> Result<(), StoreError> {
        let mut statement =
            self.connection.prepare_cached("INSERT INTO leases (job_id, lease, worker) VALUES (?1, ?2, ?3)")?;
        statement.execute(params![job_id, lease as i64, worker.as_str()])?;
        Ok(())
    }

    /// The leases of a job, oldest first; a row whose worker is no valid id (edited by hand)
    /// is left out.
    pub fn leases_of(&self, job_id: &str) -> Result<Vec<(u64, ClientId)>, StoreError> {
        let mut statement =
            self.connection.prepare_cached("SELECT lease, worker FROM leases WHERE job_id = ?1 ORDER BY rowid")?;
        let rows = statement.query_map(params![job_id], |row| Ok((row.get::<_, i64>(0)?, row.get::<_, String>(1)?)))?;
        let mut leases = Vec::new();
        for row in rows {
            let (lease, worker) = row?;
            if let Ok(worker) = ClientId::new(&worker) {
                leases.push((lease as u64, worker));
            }
        }
        Ok(leases)
    }
}
