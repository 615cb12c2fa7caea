//! The paper's evolution: a run's [`config`], the genetic operators ([`operators`]) and
//! populations ([`generation`]), the other optimizers a run may use instead ([`optimizer`]), each generation's evaluation [`jobs`], the [`run`] that ties
//! them into a resumable state machine over its [`store`], the [`board`] the service serves,
//! the [`run_dir`] a run lives in, and the [`follower`] with which others watch it;
//! [`same_run`] tells whether two stores hold the same run.
//! [`synthetic`] is a stand-in evaluation for measuring the coordinator without robots.

pub mod board;
pub mod config;
pub mod follower;
pub mod generation;
pub mod jobs;
pub mod operators;
pub mod optimizer;
pub mod robustness;
pub mod run;
pub mod run_dir;
pub mod same_run;
pub mod store;
pub mod synthetic;
