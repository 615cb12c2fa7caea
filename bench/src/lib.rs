//! `gaitfarm bench NAME`: how fast gaitfarm runs (this crate), how closely its robot matches a
//! real ERS-7 (`gaitfarm_fidelity`), and the run under random faults (`gaitfarm_chaos`).
//!
//! Each prints its figures with the settings it ran under; `examples/` and `scripts/` beside
//! it measure too. docs/benchmarks.md has the figures.

mod campaign_throughput;
mod coordinator_cost;
mod cpu_time;
mod eval_cost;
mod farm_throughput;
mod mujoco;
mod placement;
mod proc_counters;
mod robot_sim_child;
mod roundtrip;
mod sim_speed;
mod transport;

use gaitfarm_chaos as chaos;
use gaitfarm_fidelity::{
    fidelity, localization, period_sweep, real_walks, rectangle, reevaluate, top_speeds, transfer, vibration,
};

pub use cpu_time::thread_cpu_time;

/// A full evaluation run of the known gait with `seed`, on carpet, both parts always run: what
/// the speed benchmarks time.
fn known_gait_job(seed: u64) -> gaitfarm_worker::evaluation::Job {
    let gait = gaitfarm_protocol::known_gait::known_gait();
    gaitfarm_worker::evaluation::Job {
        forward_gait: gait,
        backward_gait: gait,
        seed,
        surface: gaitfarm_protocol::client_to_robot::Surface::Carpet,
        always_run_backward: true,
        body: gaitfarm_protocol::body::BodyVariant::NOMINAL,
    }
}

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub which: Which,
}

#[derive(Debug, clap::Subcommand)]
pub enum Which {
    /// Simulated seconds per CPU second for one robot racing the course with its camera
    Sim(sim_speed::Args),
    /// The production solver settings against a fine reference: forward speeds and their ranks
    Fidelity(fidelity::Args),
    /// CPU cost of one evaluation run, in this process and through a robot-sim process, with
    /// both processes on one CPU and spread over all
    Eval(eval_cost::Args),
    /// Localization from the pattern while walking, against ground truth, from 0.6 to 2.6 m
    Localization(localization::Args),
    /// Lockstep step to sensor frame over zenoh on loopback: with the frame ready, and step after step
    Roundtrip(roundtrip::Args),
    /// The coordinator's cost per job with 1, 10 and 100 worker sessions (synthetic jobs)
    Coordinator(coordinator_cost::Args),
    /// A whole farm's throughput against twice one core's in-process rate and against its own jobs on two threads
    Farm(farm_throughput::Args),
    /// A campaign on one farm against the farm's ideal and, with --alone, against its runs made one farm after the other
    Campaign(campaign_throughput::Args),
    /// Walking a rectangle on odometry alone, uncalibrated and with a calibration table
    Rectangle(rectangle::Args),
    /// A parameter set's top speeds in the 8 walk directions and turning, beside a real ERS-7's
    Speeds(top_speeds::Args),
    /// Other teams' ERS-7 walks, commanded as their engines commanded them, beside the real
    /// robot's speeds
    RealWalks(real_walks::Args),
    /// The robot's physics in rapier3d and in MuJoCo (pip's `mujoco`), timed side by side
    Mujoco(mujoco::Args),
    /// The fitness's vibration term under each reading of z-ddot, on the course
    Vibration(vibration::Args),
    /// An hour of random faults over three hosts (network namespaces; needs root): the run
    /// must end as the same run undisturbed
    Chaos(chaos::Args),
    /// Runs' best sets and the known gait raced again on fresh seeds: the evolution's result
    /// without the winner's curse
    Reevaluate(reevaluate::Args),
    /// Parameter sets raced on robots at the ends of the robust evaluation's ranges: how much
    /// of their speed they keep off the nominal body
    Transfer(transfer::Args),
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    match args.which {
        Which::Sim(args) => sim_speed::run(args).await,
        Which::Fidelity(args) => fidelity::run(args),
        Which::Roundtrip(args) => roundtrip::run(args).await,
        Which::Localization(args) => localization::run(args),
        Which::Eval(args) => eval_cost::run(args).await,
        Which::Coordinator(args) => coordinator_cost::run(args).await,
        Which::Farm(args) => farm_throughput::run(args).await,
        Which::Campaign(args) => campaign_throughput::run(args).await,
        Which::Rectangle(args) => rectangle::run(args),
        Which::Speeds(args) if args.period_sweep => period_sweep::run_parameter_sets(args),
        Which::Speeds(args) => top_speeds::run(args),
        Which::RealWalks(args) if args.period_sweep => period_sweep::run_racing_walk(args),
        Which::RealWalks(args) => real_walks::run(args),
        Which::Mujoco(args) => mujoco::run(args),
        Which::Vibration(args) => vibration::run(args),
        Which::Reevaluate(args) => reevaluate::run(args),
        Which::Transfer(args) => transfer::run(args),
        Which::Chaos(args) => chaos::run(args).await,
    }
}
