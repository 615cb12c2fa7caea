//! gaitfarm's processes run on this machine: a supervised local farm for an evolution or a
//! calibration, and a run followed on the terminal.
//!
//! One [`farm`] of supervised child processes
//! ([`children`], [`supervisor`]) for an [`evolution`], a [`campaign`] of many, or a [`calibration`] (whose
//! measurements also run on threads here), the [`demo`]'s robot-sim, and a run followed live
//! on the [`terminal`].

pub mod calibration;
pub mod campaign;
pub mod children;
pub mod demo;
pub mod evolution;
pub mod farm;
pub mod supervisor;
pub mod terminal;
