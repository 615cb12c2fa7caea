//! The coordinator's library. So far the genetic algorithm of the paper's section 2.4: the
//! [`operators`] (mutation and recombination of parameter sets) and the [`generation`] step that
//! replaces the worse half of a population; and the [`store`], the SQLite file each run keeps.
//! Leasing jobs over zenoh, resuming and the live streams come with the coordinator issue.

pub mod generation;
pub mod operators;
pub mod store;
