//! `gaitfarm eval`: one evaluation run in this process, every fitness term printed.

use crate::input_file::{check, read_json};
use crate::solver_args::SolverArgs;
use anyhow::Context;
use gaitfarm_protocol::GaitParams;
use gaitfarm_protocol::known_gait::known_gait;
use gaitfarm_worker::evaluation::{Job, Outcome, Settings, TrajectoryRow, evaluate};
use gaitfarm_worker::fitness::Terms;
use gaitfarm_worker::link::InProcess;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Gait for the forward part: a JSON file of the Table 1 parameters, or `default` for the
    /// known gait
    #[arg(long, default_value = "default")]
    pub params: String,
    /// Gait for the backward part [default: the same as --params]
    #[arg(long)]
    pub backward_params: Option<String>,
    /// Seed of the robot's sensor noise
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Floor the robot walks on
    #[arg(long, value_enum, default_value_t = crate::surface_arg::SurfaceArg::Carpet)]
    pub surface: crate::surface_arg::SurfaceArg,
    /// Print the outcome as JSON instead of a table
    #[arg(long)]
    pub json: bool,
    /// Scoring settings as JSON (course, fitness weights, controller, part weights, abort);
    /// fields left out keep the paper's defaults. `--print-settings` shows them all
    #[arg(long, value_name = "FILE")]
    pub settings: Option<PathBuf>,
    /// Print the default settings as JSON and exit
    #[arg(long)]
    pub print_settings: bool,
    /// Write the trajectory (the controller's target, the path at the robot's progress, the
    /// estimate and ground truth per frame) as CSV
    #[arg(long, value_name = "FILE", default_value = "trajectory.csv")]
    pub trajectory: PathBuf,
    /// The physics' settings (expert: a farm's robots run the production ones; others show
    /// what the settings do to the fitness terms)
    #[command(flatten)]
    pub solver: SolverArgs,
}

/// Reads a parameter set: `default`, or a JSON file, validated against the bounds.
pub fn load_params(source: &str) -> anyhow::Result<GaitParams> {
    if source == "default" {
        return Ok(known_gait());
    }
    let path = Path::new(source);
    let hint = ": expected JSON with the fields of Table 1 (x_f, y_f, ... step_frames)";
    let params: GaitParams = read_json(path, "a parameter set", hint)?;
    check(path, params.validate())?;
    Ok(params)
}

/// Reads scoring settings from JSON, or the defaults.
pub fn load_settings(path: Option<&Path>) -> anyhow::Result<Settings> {
    let Some(path) = path else { return Ok(Settings::default()) };
    let settings: Settings = read_json(path, "a settings file", " (gaitfarm eval --print-settings shows one)")?;
    check(path, settings.validate())?;
    Ok(settings)
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    if args.print_settings {
        println!("{}", serde_json::to_string_pretty(&Settings::default())?);
        return Ok(());
    }
    let settings = load_settings(args.settings.as_deref())?;
    let forward_gait = load_params(&args.params)?;
    let backward_gait = match &args.backward_params {
        Some(source) => load_params(source)?,
        None => forward_gait,
    };
    let job =
        Job { forward_gait, backward_gait, seed: args.seed, surface: args.surface.into(), always_run_backward: false };
    let mut robot = InProcess::new(args.solver.settings());
    let mut rows = Vec::new();
    let cpu = crate::bench::thread_cpu_time();
    let outcome = evaluate(&mut robot, &job, &settings, Some(&mut rows)).await?;
    let cpu_s = (crate::bench::thread_cpu_time() - cpu).as_secs_f64();
    write_trajectory(&args.trajectory, &rows)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&outcome)?);
    } else {
        print_outcome(&outcome, cpu_s);
        println!("trajectory written to {}", args.trajectory.display());
    }
    Ok(())
}

fn print_outcome(outcome: &Outcome, cpu_s: f64) {
    println!(
        "{:<9} {:>10} {:>8} {:>9} {:>14} {:>8} {:>9}",
        "part", "xdot mm/s", "dy mm", "dphi rad", "zddot (mm/s2)2", "p_blind", "fitness"
    );
    let line = |name: &str, t: &Terms| {
        println!(
            "{name:<9} {:>10.1} {:>8.1} {:>9.3} {:>14.3e} {:>8.3} {:>9.1}",
            t.xdot_mm_s, t.dy_mm, t.dphi_rad, t.zddot, t.p_blind, t.fitness
        )
    };
    line("forward", &outcome.forward);
    if let Some(backward) = &outcome.backward {
        line("backward", backward);
    }
    println!("combined fitness {:.1}", outcome.combined);
    match &outcome.aborted {
        Some(abort) => println!("ABORTED in the {:?} part at {:.1} s: {}", abort.part, abort.at_s, abort.reason),
        None => println!("completed"),
    }
    println!(
        "{} frames, {:.1} simulated s in {:.2} s of wall time ({:.2} CPU s of this thread)",
        outcome.frames, outcome.simulated_s, outcome.wall_s, cpu_s
    );
}

fn write_trajectory(path: &Path, rows: &[TrajectoryRow]) -> anyhow::Result<()> {
    let file = std::fs::File::create(path).with_context(|| format!("cannot write {}", path.display()))?;
    let mut out = std::io::BufWriter::new(file);
    writeln!(
        out,
        "part,t_s,target_x_mm,target_y_mm,target_theta_rad,path_x_mm,path_y_mm,path_theta_rad,estimate_x_mm,estimate_y_mm,estimate_theta_rad,true_x_mm,true_y_mm,true_theta_rad"
    )?;
    for r in rows {
        let e = r
            .estimate
            .map(|p| format!("{:.1},{:.1},{:.4}", p.x_mm, p.y_mm, p.theta_rad))
            .unwrap_or_else(|| ",,".into());
        writeln!(
            out,
            "{:?},{:.4},{:.1},{:.1},{:.4},{:.1},{:.1},{:.4},{e},{:.1},{:.1},{:.4}",
            r.part,
            r.t_s,
            r.target.x_mm,
            r.target.y_mm,
            r.target.theta_rad,
            r.on_path.x_mm,
            r.on_path.y_mm,
            r.on_path.theta_rad,
            r.truth.x_mm,
            r.truth.y_mm,
            r.truth.theta_rad
        )?;
    }
    out.flush()?;
    Ok(())
}
