//! `gaitfarm`: one command, a subcommand per role. Only argument parsing and glue live here;
//! the work is in the library crates.

mod bench;
mod children;
mod demo;
mod eval;
mod logging;
mod robot_sim;
mod snapshot;
mod surface_arg;
mod worker;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Debug, Parser)]
#[command(
    name = "gaitfarm",
    version,
    about = "Evolves walking gaits for a simulated Sony Aibo ERS-7 on a farm of zenoh processes"
)]
struct Cli {
    #[command(subcommand)]
    command: Role,
}

#[derive(Debug, Subcommand)]
enum Role {
    /// Serve simulated ERS-7 robots over zenoh until interrupted
    RobotSim(robot_sim::Args),
    /// Claim a robot over zenoh, run an evaluation job on it and publish the outcome
    Worker(worker::Args),
    /// Start a local robot-sim process and walk one robot through a short script, printing what it does
    Demo(demo::Args),
    /// Run one evaluation of a gait on the course in this process and print every fitness term
    Eval(eval::Args),
    /// Measure the simulator: speed, fidelity against a fine reference, zenoh round trip
    Bench(bench::Args),
}

fn main() -> ExitCode {
    logging::init();
    let cli = Cli::parse();
    let runtime = match tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build() {
        Ok(runtime) => runtime,
        Err(error) => {
            eprintln!("error: cannot start the async runtime: {error}");
            return ExitCode::from(2);
        }
    };
    let result = runtime.block_on(async {
        match cli.command {
            Role::RobotSim(args) => robot_sim::run(args).await,
            Role::Demo(args) => demo::run(args).await,
            Role::Bench(args) => bench::run(args).await,
            Role::Eval(args) => eval::run(args).await,
            Role::Worker(args) => worker::run(args).await,
        }
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}
