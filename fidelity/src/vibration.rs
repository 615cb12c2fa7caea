//! `gaitfarm bench vibration`: the paper's fitness under each reading of its z-ddot that its
//! constants admit (`scoring::fitness::Vibration`), for parameter sets raced on the course on
//! fresh seeds: how large the vibration term is beside the others, and whether the choice
//! would change which set is better.

use gaitfarm_protocol::client_to_robot::Surface;
use gaitfarm_protocol::evaluation::{Job, Outcome, Terms};
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::evaluation::Settings;
use gaitfarm_worker::fitness::{Vibration, Weights};
use gaitfarm_worker::in_process::evaluate_here;
use rayon::prelude::*;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Parameter sets to race: `default` for the known gait, or JSON files
    #[arg(long, default_value = "default")]
    pub params: Vec<String>,
    /// Sensor seeds to race each set on
    #[arg(long, default_value = "101,102,103")]
    pub seeds: String,
}

const MEASURES: [(Vibration, &str); 2] = [
    (Vibration::SampleDeviation, "sample deviation, 1e-6 m/s^2"),
    (Vibration::FrameMeanVariance, "frame-mean variance, (mm/s^2)^2"),
];

/// The mean of each part's terms over `seeds`, raced side by side.
fn race(gait: gaitfarm_protocol::GaitParams, seeds: &[u64], vibration: Vibration) -> anyhow::Result<[Terms; 2]> {
    let settings = Settings { weights: Weights { vibration, ..Weights::default() }, ..Settings::default() };
    let outcomes: Vec<Outcome> = seeds
        .par_iter()
        .map(|&seed| {
            let job = Job {
                forward_gait: gait,
                backward_gait: gait,
                seed,
                surface: Surface::Carpet,
                always_run_backward: true,
                body: gaitfarm_protocol::body::BodyVariant::NOMINAL,
            };
            evaluate_here(&job, SolverSettings::PRODUCTION, &settings)
        })
        .collect::<anyhow::Result<_>>()?;
    let mean = |part: fn(&Outcome) -> Option<Terms>| {
        let terms: Vec<Terms> = outcomes.iter().filter_map(part).collect();
        super::reevaluate::statistics(&terms).0
    };
    Ok([mean(|o| Some(o.forward)), mean(|o| o.backward)])
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let seeds: Vec<u64> = args
        .seeds
        .split(',')
        .map(|s| s.trim().parse().map_err(|_| anyhow::anyhow!("--seeds: {s:?} is not a seed")))
        .collect::<anyhow::Result<_>>()?;
    anyhow::ensure!(!seeds.is_empty(), "--seeds: give at least one seed");
    let w = Weights::default();
    println!(
        "the course on seeds {seeds:?}, mean per part: xdot, the other terms' cost, and z-ddot's under each measure"
    );
    for source in &args.params {
        let gait = gaitfarm_cli::input_file::load_params(source)?;
        for (vibration, name) in MEASURES {
            let parts = race(gait, &seeds, vibration)?;
            for (part, t) in ["forward", "backward"].iter().zip(parts) {
                let others = w.per_lateral_mm * t.dy_mm + w.per_heading_rad * t.dphi_rad + w.per_blind * t.p_blind;
                println!(
                    "{source:<28} {part:<8} {name:<32} xdot {:6.1}  dy+dphi+blind {:5.1}  zddot {:9.3e}  term {:7.1}  F {:6.1}",
                    t.xdot_mm_s,
                    others,
                    t.zddot,
                    w.per_vibration * t.zddot - w.vibration_offset,
                    t.fitness
                );
            }
        }
    }
    Ok(())
}
