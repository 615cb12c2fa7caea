//! The physics solver's settings on the command line, shared by `robot-sim`, `eval` and the
//! benchmarks that simulate.

use gaitfarm_robot_sim::world::SolverSettings;

/// Expert settings: the walk depends on them, and the production ones were chosen against a
/// fine reference (`gaitfarm bench fidelity`).
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct SolverArgs {
    /// Physics steps per 8 ms motor frame
    #[arg(long, default_value_t = SolverSettings::PRODUCTION.substeps, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub substeps: u32,
    /// Solver substeps per physics step (each rebuilds the multibody's mass matrix)
    #[arg(long, default_value_t = SolverSettings::PRODUCTION.iterations as u32, value_parser = clap::value_parser!(u32).range(1..=32))]
    pub iterations: u32,
    /// Gauss-Seidel passes per solver substep
    #[arg(long, default_value_t = SolverSettings::PRODUCTION.pgs_iterations as u32, value_parser = clap::value_parser!(u32).range(1..=32))]
    pub pgs_iterations: u32,
}

impl SolverArgs {
    pub fn settings(&self) -> SolverSettings {
        SolverSettings {
            substeps: self.substeps,
            iterations: self.iterations as usize,
            pgs_iterations: self.pgs_iterations as usize,
        }
    }
}
