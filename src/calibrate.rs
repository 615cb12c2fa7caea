//! `gaitfarm calibrate`: the odometry calibration of a parameter set on a surface, its
//! measurements run in parallel on simulated robots in this process (one thread each), with
//! live progress; writes the calibration table as JSON.

use crate::surface_arg::SurfaceArg;
use anyhow::Context;
use gaitfarm_coordinator::calibration_run::{CalibrationPlan, CalibrationRun, MeasureId, Phase};
use gaitfarm_protocol::calibration::CalibrationTable;
use gaitfarm_protocol::walk_polar::DIRECTIONS;
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::arc_measurement::{ArcJob, ArcMeasurement, MeasureError, MeasureSettings, measure_arc};
use gaitfarm_worker::link::InProcess;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::sync::Mutex;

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
    /// Simulated robots measuring at once
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u16).range(1..=64))]
    pub threads: u16,
    /// Where to write the calibration table
    #[arg(long, default_value = "calibration.json")]
    pub out: PathBuf,
}

/// Runs one phase's jobs on `threads` robots and returns the measurements.
fn run_phase(
    jobs: &[(MeasureId, ArcJob)],
    threads: usize,
    bar: &ProgressBar,
) -> anyhow::Result<Vec<(MeasureId, Option<ArcMeasurement>)>> {
    let queue = Mutex::new(jobs.iter().collect::<Vec<_>>());
    let results = Mutex::new(Vec::with_capacity(jobs.len()));
    let settings = MeasureSettings::default();
    std::thread::scope(|scope| -> anyhow::Result<()> {
        let mut handles = Vec::new();
        for _ in 0..threads {
            handles.push(scope.spawn(|| -> anyhow::Result<()> {
                let runtime = tokio::runtime::Builder::new_current_thread().build()?;
                let mut robot = InProcess::new(SolverSettings::PRODUCTION);
                loop {
                    let next = queue.lock().map_err(|_| anyhow::anyhow!("a measuring thread panicked"))?.pop();
                    let Some((id, job)) = next else { return Ok(()) };
                    let measured = match runtime.block_on(measure_arc(&mut robot, job, &settings)) {
                        Ok(measured) => Some(measured),
                        Err(MeasureError::Blind(end)) => {
                            tracing::warn!(?id, end, "the pattern was out of sight; measurement left out");
                            None
                        }
                        Err(error) => return Err(error).with_context(|| format!("measuring {id:?}")),
                    };
                    results.lock().map_err(|_| anyhow::anyhow!("a measuring thread panicked"))?.push((*id, measured));
                    bar.inc(1);
                }
            }));
        }
        for handle in handles {
            handle.join().map_err(|_| anyhow::anyhow!("a measuring thread panicked"))??;
        }
        Ok(())
    })?;
    results.into_inner().map_err(|_| anyhow::anyhow!("a measuring thread panicked"))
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

pub fn run(args: Args) -> anyhow::Result<()> {
    if args.print_plan {
        println!("{}", serde_json::to_string_pretty(&CalibrationPlan::default())?);
        return Ok(());
    }
    let mut plan = match &args.plan {
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
            serde_json::from_str(&text).with_context(|| format!("{} is not a calibration plan", path.display()))?
        }
        None => CalibrationPlan::default(),
    };
    if let Some(iterations) = args.iterations {
        plan.iterations = iterations;
    }
    let gait = crate::eval::load_params(&args.params)?;
    let mut calibration = match &args.from {
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
            let table: CalibrationTable = serde_json::from_str(&text)
                .with_context(|| format!("{} is not a calibration table", path.display()))?;
            table.validate(&gait).with_context(|| format!("{} does not fit this parameter set", path.display()))?;
            CalibrationRun::continuing(plan, table, gait, args.surface.into(), args.seed)
        }
        None => {
            let turning = match args.turning_set.as_deref() {
                Some("auto") => Some(gaitfarm_robot_sim::special_gaits::fast_turning(&gait, 12.0)),
                Some(path) => Some(crate::eval::load_params(path)?),
                None => None,
            };
            let backward = args.backward_set.as_deref().map(crate::eval::load_params).transpose()?;
            let start = CalibrationTable::uncalibrated(plan.normalisation).with_specialised(turning, backward);
            start.validate(&gait).context("the specialised sets cannot be interpolated with --params")?;
            CalibrationRun::new(plan, start, gait, args.surface.into(), args.seed)
        }
    };
    let started = std::time::Instant::now();
    while calibration.phase() != Phase::Done {
        let phase = calibration.phase();
        let jobs = calibration.jobs().to_vec();
        let bar = ProgressBar::new(jobs.len() as u64);
        bar.set_style(
            ProgressStyle::with_template("{msg:<28} {bar:30} {pos}/{len} measurements, {elapsed}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar.set_message(match phase {
            Phase::FirstPass => "first pass (speed sweeps)".to_owned(),
            Phase::Round(0) => "round 0 (before calibration)".to_owned(),
            Phase::Round(k) => format!("round {k} (after adjustment {k})"),
            Phase::Done => String::new(),
        });
        let results = run_phase(&jobs, args.threads as usize, &bar)?;
        bar.finish_and_clear();
        for (id, measured) in results {
            calibration.submit(id, measured);
        }
        if let (Phase::Round(k), Some(error), Some(missed)) =
            (phase, calibration.errors().last(), calibration.unmeasured().last())
        {
            println!(
                "round {k}: mean speed error {error:.4} (normalised: 1 = 400 mm/s or 3 rad/s), {missed} points not measurable"
            );
        }
    }
    let table = calibration.table();
    table.validate(&gait).context("the calibration produced an invalid table")?;
    print_speed_ranges(table);
    std::fs::write(&args.out, serde_json::to_string_pretty(table)? + "\n")
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    let errors = calibration.errors();
    if let (Some(first), Some(last)) = (errors.first(), errors.last()) {
        println!(
            "calibrated in {:.0} s: mean speed error {first:.4} -> {last:.4} ({:.1} times smaller); table written to {}",
            started.elapsed().as_secs_f64(),
            first / last.max(1e-12),
            args.out.display()
        );
    }
    Ok(())
}
