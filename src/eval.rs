//! `gaitfarm eval`: one evaluation run in this process, every fitness term printed.

use gaitfarm_bench::thread_cpu_time;
use gaitfarm_cli::input_file::{load_params, load_settings};
use gaitfarm_cli::solver_args::SolverArgs;
use gaitfarm_cli::surface_arg::SurfaceArg;
use gaitfarm_fidelity::body_args::BodyArgs;
use gaitfarm_robot_sim::ers7::JOINTS;
use gaitfarm_worker::evaluation::{Job, Outcome, Settings, TrajectoryRow, evaluate, servo_saturations};
use gaitfarm_worker::fitness::Terms;
use gaitfarm_worker::in_process::InProcess;
use std::path::PathBuf;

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
    #[arg(long, value_enum, default_value_t = SurfaceArg::Carpet)]
    pub surface: SurfaceArg,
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
    /// The robot's body, changed (as robust evaluation changes a job's robot)
    #[command(flatten)]
    pub body: BodyArgs,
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
    let job = Job {
        forward_gait,
        backward_gait,
        seed: args.seed,
        surface: args.surface.into(),
        always_run_backward: false,
        body: args.body.variant()?,
    };
    let mut robot = InProcess::new(args.solver.settings());
    let mut rows = Vec::new();
    let cpu = thread_cpu_time();
    let outcome = evaluate(&mut robot, &job, &settings, Some(&mut rows)).await?;
    let cpu_s = (thread_cpu_time() - cpu).as_secs_f64();
    gaitfarm_report::trajectory_csv::write(&args.trajectory, &rows)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&outcome)?);
    } else {
        if !job.body.is_nominal() {
            println!("robot: {}", args.body.describe());
        }
        print_outcome(&outcome, cpu_s);
        print_servo_saturations(&rows);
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

/// How hard each part drove the servos: the joint-frames in which a servo was at full duty
/// (asked to turn faster than its motor can), and their share of the part's joint-frames.
fn print_servo_saturations(rows: &[TrajectoryRow]) {
    let parts: Vec<String> = servo_saturations(rows)
        .iter()
        .map(|(part, count, share)| format!("{} {count} ({:.2} %)", format!("{part:?}").to_lowercase(), 100.0 * share))
        .collect();
    println!("servo-frames at full duty (share of {JOINTS} joints x motor frames): {}", parts.join(", "));
}
