//! `gaitfarm calibrate`: the odometry calibration of a parameter set on a surface, on threads
//! of this process or with `--farm` on a local farm; `--resume` continues a stopped one. Writes
//! the table as JSON and prints the paper's figure 6a.

use anyhow::Context;
use gaitfarm_cli::input_file::{check, load_params, read_json};
use gaitfarm_cli::surface_arg::SurfaceArg;
use gaitfarm_coordinator::calibration::board::CalibrationBoard;
use gaitfarm_coordinator::calibration::run::CalibrationPlan;
use gaitfarm_coordinator::calibration::setup::Setup;
use gaitfarm_coordinator::evolution::run_dir::timestamped_run_dir;
use gaitfarm_farm::calibration::{self, CalibrationFarm};
use gaitfarm_net::connect::DEFAULT_ROUTER;
use gaitfarm_protocol::RunId;
use gaitfarm_protocol::calibration::CalibrationTable;
use gaitfarm_protocol::walk_polar::DIRECTIONS;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The parameter set to calibrate: a JSON file of Table 1's parameters, or `default`
    #[arg(long, default_value = "default")]
    pub params: String,
    /// Floor the robot walks on (each surface needs its own calibration)
    #[arg(long, value_enum, default_value_t = SurfaceArg::Carpet)]
    pub surface: SurfaceArg,
    /// Seed of the robots' sensor noise
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Second-pass adjustments [default: the plan's, 3]
    #[arg(long)]
    pub iterations: Option<u32>,
    /// The plan as JSON (speeds of the first pass, iterations, headings); `--print-plan`
    /// shows the default
    #[arg(long, value_name = "FILE")]
    pub plan: Option<PathBuf>,
    /// Print the default plan as JSON and exit
    #[arg(long)]
    pub print_plan: bool,
    /// Continue from this calibration table (no first pass); with `--iterations 0`, only
    /// measure how well it does, e.g. on another surface
    #[arg(long, value_name = "TABLE")]
    pub from: Option<PathBuf>,
    /// A specialised set for turning on the spot: a JSON parameter file, or `auto` to derive it
    /// from --params with the front and hind feet 12 mm closer together
    #[arg(long, value_name = "FILE|auto", conflicts_with = "from")]
    pub turning_set: Option<String>,
    /// A specialised set for walking straight backward (the evolved backward set fits): a
    /// JSON parameter file
    #[arg(long, value_name = "FILE", conflicts_with = "from")]
    pub backward_set: Option<String>,
    /// Run the measurements as jobs on a local farm: this process is the coordinator (with the
    /// farm's zenoh router), with a robot-sim process and --workers worker processes
    #[arg(long)]
    pub farm: bool,
    /// Workers of the farm
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u16).range(1..=64), requires = "farm")]
    pub workers: u16,
    /// Where the farm's router listens
    #[arg(long, default_value = DEFAULT_ROUTER, requires = "farm")]
    pub listen: String,
    /// The calibration's name on the network
    #[arg(long, default_value = "calibration")]
    pub run: RunId,
    /// Simulated robots measuring at once (without --farm)
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u16).range(1..=64))]
    pub threads: u16,
    /// Directory of the calibration: its store (calibration.sqlite, every measurement) and the
    /// table [default: runs/calibration-TIME]
    #[arg(long, value_name = "DIR")]
    pub run_dir: Option<PathBuf>,
    /// Continue the calibration stored in --run-dir where it stopped
    #[arg(long, requires = "run_dir", conflicts_with_all = ["plan", "from", "turning_set", "backward_set", "iterations"])]
    pub resume: bool,
    /// Where to write the calibration table [default: calibration.json in the run directory]
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// What the calibration starts from, as the arguments say.
fn setup_from_args(args: &Args) -> anyhow::Result<Setup> {
    let mut plan = match &args.plan {
        Some(path) => read_json(path, "a calibration plan", "")?,
        None => CalibrationPlan::default(),
    };
    if let Some(iterations) = args.iterations {
        plan.iterations = iterations;
    }
    let gait = load_params(&args.params)?;
    let start = match &args.from {
        Some(path) => {
            let table: CalibrationTable = read_json(path, "a calibration table", "")?;
            check(path, table.validate(&gait).map_err(|e| format!("does not fit this parameter set: {e}")))?;
            plan = plan.continuing(&table);
            table
        }
        None => {
            let turning = match args.turning_set.as_deref() {
                Some("auto") => Some(gaitfarm_robot_sim::special_gaits::fast_turning(&gait, 12.0)),
                Some(path) => Some(load_params(path)?),
                None => None,
            };
            let backward = args.backward_set.as_deref().map(load_params).transpose()?;
            let start = CalibrationTable::uncalibrated(plan.normalisation).with_specialised(turning, backward);
            start.validate(&gait).context("the specialised sets cannot be interpolated with --params")?;
            start
        }
    };
    Ok(Setup { plan, start, gait, surface: args.surface.into(), seed: args.seed })
}

/// The paper's figure 6a for this table: small, medium and maximum speed in the eight walk
/// directions without turning.
fn print_speed_ranges(table: &CalibrationTable) {
    println!("speeds without turning (mm/s):   direction  small  medium    max");
    for (direction, alpha) in DIRECTIONS.iter().enumerate() {
        let heading = direction * 5 + 2;
        let [small, medium, max] = table.headings[heading].map(|b| b.r * table.normalisation.linear_mm_s);
        println!("{:>42.0} deg {small:>6.0} {medium:>7.0} {max:>6.0}", alpha.to_degrees());
    }
    for (name, heading) in [("turning left", 40), ("turning right", 41)] {
        let [small, medium, max] = table.headings[heading].map(|b| b.r * table.normalisation.turn_rad_s);
        println!("{name:>30} (rad/s)    {small:>6.2} {medium:>7.2} {max:>6.2}");
    }
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    if args.print_plan {
        println!("{}", serde_json::to_string_pretty(&CalibrationPlan::default())?);
        return Ok(());
    }
    let dir = args.run_dir.clone().unwrap_or_else(|| timestamped_run_dir("calibration"));
    let setup = if args.resume { None } else { Some(setup_from_args(&args)?) };
    let (setup, store, mut calibration) = calibration::open(&dir, setup)?;
    let started = std::time::Instant::now();
    let calibration = if args.farm {
        let farm = CalibrationFarm { listen: args.listen.clone(), workers: args.workers, run: args.run.clone() };
        let board = calibration::on_farm(&farm, &dir, CalibrationBoard::new(calibration, store)?).await?;
        let calibration = board.into_calibration();
        for (k, (error, missed)) in calibration.errors().iter().zip(calibration.unmeasured()).enumerate() {
            println!("round {k}: mean speed error {error:.4} (normalised), {missed} points not measurable");
        }
        calibration
    } else {
        calibration::in_process(args.threads, &store, &mut calibration)?;
        calibration
    };
    let table = calibration.table();
    table.validate(&setup.gait).context("the calibration produced an invalid table")?;
    print_speed_ranges(table);
    let out = args.out.clone().unwrap_or_else(|| dir.join("calibration.json"));
    std::fs::write(&out, serde_json::to_string_pretty(table)? + "\n")
        .with_context(|| format!("cannot write {}", out.display()))?;
    let errors = calibration.errors();
    if let (Some(first), Some(last)) = (errors.first(), errors.last()) {
        println!(
            "calibrated in {:.0} s: mean speed error {first:.4} -> {last:.4} ({:.1} times smaller); table written to {}",
            started.elapsed().as_secs_f64(),
            first / last.max(1e-12),
            out.display()
        );
    }
    if let Some(page) = gaitfarm_report::write_at_end(&dir).await {
        println!("report: {}", page.display());
    }
    Ok(())
}
