//! The coordinator's library. So far the genetic algorithm of the paper's section 2.4: the
//! [`operators`] (mutation and recombination of parameter sets) and the [`generation`] step that
//! replaces the worse half of a population. Leasing jobs, the run store and the live streams
//! come with the coordinator issue.

pub mod generation;
pub mod operators;
