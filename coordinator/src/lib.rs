//! The coordinator: the genetic algorithm of the paper's section 2.4 ([`operators`],
//! [`generation`]), a run's [`config`], the evaluation [`jobs`] of each generation and their
//! [`leases`] (kept in the [`lease_ledger`]), the SQLite [`store`] each run keeps, the [`run`] that ties them together as a
//! resumable state machine, and the [`service`] that puts it on zenoh. [`synthetic`] is a
//! stand-in evaluation for measuring and testing the coordinator without robots.

pub mod calibration_board;
pub mod calibration_run;
pub mod calibration_store;
pub mod config;
pub mod generation;
pub mod jobs;
pub mod lease_ledger;
pub mod leases;
pub mod operators;
pub mod run;
pub mod service;
pub mod store;
pub mod synthetic;
