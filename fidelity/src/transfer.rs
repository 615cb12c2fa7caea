//! `gaitfarm bench transfer`: how much of its speed a parameter set keeps on robots other than
//! the nominal one. Each set races the course on fresh sensor seeds, on the nominal robot and on
//! a robot at each end of the robust evaluation's ranges (one factor at a time,
//! `Robustness::ends`); the share of the nominal course xdot it keeps on each is printed, with
//! the mean and the worst. A gait fitted to what only the nominal body does keeps less.

use super::reevaluate::{best_sets, run_name, statistics};
use anyhow::Context;
use gaitfarm_coordinator::evolution::robustness::Robustness;
use gaitfarm_protocol::GaitParams;
use gaitfarm_protocol::body::BodyVariant;
use gaitfarm_protocol::client_to_robot::Surface;
use gaitfarm_protocol::evaluation::Job;
use gaitfarm_report::run_data::RunData;
use gaitfarm_robot_sim::world::SolverSettings;

use gaitfarm_worker::evaluation::Settings;
use gaitfarm_worker::in_process::evaluate_here;
use rayon::prelude::*;
use serde::Serialize;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Finished runs' directories: each run's best forward and backward sets
    pub runs: Vec<PathBuf>,
    /// Parameter sets (`default` for the known gait, or JSON files), each raced in both parts
    #[arg(long)]
    pub params: Vec<String>,
    /// Fresh sensor seeds per set and robot
    #[arg(long, default_value_t = 2)]
    pub seeds: usize,
    /// Print the results as JSON instead of a table
    #[arg(long)]
    pub json: bool,
}

/// Seeds no run uses (runs draw theirs from the run seed; these are far above).
const FIRST_SEED: u64 = 2_000_000_001;

/// One pair of sets to race.
struct Entry {
    name: String,
    forward: GaitParams,
    backward: GaitParams,
    surface: Surface,
    scoring: Settings,
}

#[derive(Debug, Clone, Serialize)]
pub struct OnRobot {
    pub body: String,
    pub forward_xdot_mm_s: f64,
    pub backward_xdot_mm_s: f64,
    /// The share of the nominal robot's xdot kept, each part.
    pub forward_kept: f64,
    pub backward_kept: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Transfer {
    pub set: String,
    pub forward_step_frames: f64,
    pub backward_step_frames: f64,
    pub robots: Vec<OnRobot>,
    /// Mean and least share kept over the other robots, each part.
    pub forward_kept_mean: f64,
    pub forward_kept_least: f64,
    pub backward_kept_mean: f64,
    pub backward_kept_least: f64,
}

/// The set's mean course xdot in each part on `body`, over `seeds` fresh seeds raced side by side.
fn race(entry: &Entry, body: BodyVariant, seeds: usize) -> anyhow::Result<(f64, f64)> {
    let seeds: Vec<u64> = (FIRST_SEED..).take(seeds).collect();
    let outcomes = seeds
        .into_par_iter()
        .map(|seed| {
            let job = Job {
                forward_gait: entry.forward,
                backward_gait: entry.backward,
                seed,
                surface: entry.surface,
                always_run_backward: true,
                body,
            };
            evaluate_here(&job, SolverSettings::PRODUCTION, &entry.scoring)
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let forward: Vec<_> = outcomes.iter().map(|o| o.forward).collect();
    let backward: Vec<_> = outcomes.iter().filter_map(|o| o.backward).collect();
    Ok((statistics(&forward).0.xdot_mm_s, statistics(&backward).0.xdot_mm_s))
}

/// The set on the nominal robot and on each of `robots`, all of them side by side.
fn transfer(entry: &Entry, robots: &[BodyVariant], seeds: usize) -> anyhow::Result<Transfer> {
    let bodies: Vec<BodyVariant> = std::iter::once(BodyVariant::NOMINAL).chain(robots.iter().copied()).collect();
    let raced = bodies.par_iter().map(|&body| race(entry, body, seeds)).collect::<anyhow::Result<Vec<_>>>()?;
    let (nominal_forward, nominal_backward) = raced[0];
    // The nominal robot keeps all of its own speed, whatever that is.
    let share = |i: usize, xdot: f64, nominal: f64| match i {
        0 => 1.0,
        _ if nominal > 0.0 => xdot / nominal,
        _ => f64::NAN,
    };
    let on: Vec<OnRobot> = bodies
        .iter()
        .zip(&raced)
        .enumerate()
        .map(|(i, (body, &(forward, backward)))| OnRobot {
            body: body.to_string(),
            forward_xdot_mm_s: forward,
            backward_xdot_mm_s: backward,
            forward_kept: share(i, forward, nominal_forward),
            backward_kept: share(i, backward, nominal_backward),
        })
        .collect();
    let others = &on[1..];
    let mean = |f: fn(&OnRobot) -> f64| others.iter().map(f).sum::<f64>() / others.len().max(1) as f64;
    let least = |f: fn(&OnRobot) -> f64| others.iter().map(f).fold(f64::INFINITY, f64::min);
    Ok(Transfer {
        set: entry.name.clone(),
        forward_step_frames: entry.forward.step_frames,
        backward_step_frames: entry.backward.step_frames,
        forward_kept_mean: mean(|r| r.forward_kept),
        forward_kept_least: least(|r| r.forward_kept),
        backward_kept_mean: mean(|r| r.backward_kept),
        backward_kept_least: least(|r| r.backward_kept),
        robots: on,
    })
}

fn entries(args: &Args) -> anyhow::Result<Vec<Entry>> {
    let mut entries = Vec::new();
    for dir in &args.runs {
        let data = RunData::load(&dir.join(gaitfarm_coordinator::evolution::run_dir::STORE_FILE))
            .with_context(|| dir.display().to_string())?;
        let (forward, backward) = best_sets(dir, &data)?;
        entries.push(Entry {
            name: run_name(dir),
            forward,
            backward,
            surface: data.config.surface,
            scoring: data.config.scoring.clone(),
        });
    }
    for source in &args.params {
        let gait = gaitfarm_cli::input_file::load_params(source)?;
        entries.push(Entry {
            name: source.clone(),
            forward: gait,
            backward: gait,
            surface: Surface::Carpet,
            scoring: Settings::default(),
        });
    }
    anyhow::ensure!(!entries.is_empty(), "give run directories or --params to race");
    Ok(entries)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!((1..=100).contains(&args.seeds), "--seeds must be 1 to 100");
    let robots = Robustness::default().ends();
    let mut results = Vec::new();
    for entry in entries(&args)? {
        eprintln!("{}: racing on {} robots, {} seeds each", entry.name, robots.len() + 1, args.seeds);
        results.push(transfer(&entry, &robots, args.seeds)?);
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&results)?);
        return Ok(());
    }
    println!(
        "Course xdot on the nominal robot and the share of it kept at each end of the robust evaluation's ranges ({} fresh seeds each)\n",
        args.seeds
    );
    for r in &results {
        println!("{} (T {:.1} forward, {:.1} backward)", r.set, r.forward_step_frames, r.backward_step_frames);
        for robot in &r.robots {
            println!(
                "  {:<28} forward {:>4.0} mm/s ({:>4.0} %)   backward {:>4.0} mm/s ({:>4.0} %)",
                robot.body,
                robot.forward_xdot_mm_s,
                100.0 * robot.forward_kept,
                robot.backward_xdot_mm_s,
                100.0 * robot.backward_kept
            );
        }
    }
    println!("\n| set | forward xdot | kept, mean | kept, least | backward xdot | kept, mean | kept, least |");
    println!("|---|---|---|---|---|---|---|");
    for r in &results {
        let nominal = &r.robots[0];
        println!(
            "| {} | {:.0} | {:.0} % | {:.0} % | {:.0} | {:.0} % | {:.0} % |",
            r.set,
            nominal.forward_xdot_mm_s,
            100.0 * r.forward_kept_mean,
            100.0 * r.forward_kept_least,
            nominal.backward_xdot_mm_s,
            100.0 * r.backward_kept_mean,
            100.0 * r.backward_kept_least
        );
    }
    Ok(())
}
