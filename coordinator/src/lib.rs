//! The coordinator of a run: the paper's evolution and the odometry calibration, each leased
//! as jobs to workers over zenoh and kept durably in SQLite.
//!
//! [`evolution`] is the genetic algorithm of the paper's section 2.4 as a resumable run and
//! its store; [`calibration`] is the calibration over the 127 boundary points with its store.
//! Under both: [`sqlite`] (the versioned file and its meta values), the [`lease_ledger`] and
//! the [`leases`] of open jobs, and the [`service`] that serves either kind of run on zenoh.
//! A [`campaign`] is many evolution runs served together.

pub mod calibration;
pub mod campaign;
pub mod evolution;
pub mod lease_ledger;
pub mod leases;
pub mod service;
pub mod sqlite;
