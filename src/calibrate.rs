//! `gaitfarm calibrate`: the odometry calibration of a parameter set on a surface, with live
//! progress. Its measurements run in parallel on simulated robots in this process (one thread
//! each), or with `--farm` as jobs leased to worker processes; every measurement is stored as
//! it comes in, so that `--resume` continues a stopped calibration; writes the table as JSON.

use crate::children::{ChildProcess, Log};
use crate::input_file::{check, read_json};
use crate::surface_arg::SurfaceArg;
use anyhow::Context;
use gaitfarm_coordinator::calibration_board::CalibrationBoard;
use gaitfarm_coordinator::calibration_run::{CalibrationPlan, CalibrationRun, MeasureId, Phase};
use gaitfarm_coordinator::calibration_store::CalibrationStore;
use gaitfarm_coordinator::service::{Ending, ServiceOptions, serve};
use gaitfarm_protocol::GaitParams;
use gaitfarm_protocol::calibration::CalibrationTable;
use gaitfarm_protocol::client_to_robot::Surface;
use gaitfarm_protocol::connect::{ConnectArgs, DEFAULT_ROUTER, Mode};
use gaitfarm_protocol::walk_polar::DIRECTIONS;
use gaitfarm_protocol::{RunId, keys};
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::arc_measurement::{ArcJob, ArcMeasurement, MeasureError, MeasureSettings, measure_arc};
use gaitfarm_worker::link::InProcess;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::Path;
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

/// Runs one phase's jobs on `threads` robots, handing each measurement to `take` (on this
/// thread) as it comes in.
fn run_phase(
    jobs: Vec<(MeasureId, ArcJob)>,
    threads: usize,
    bar: &ProgressBar,
    mut take: impl FnMut(MeasureId, Option<ArcMeasurement>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let queue = Mutex::new(jobs);
    let settings = MeasureSettings::default();
    let (results, inbox) = std::sync::mpsc::channel();
    std::thread::scope(|scope| -> anyhow::Result<()> {
        let mut handles = Vec::new();
        for _ in 0..threads {
            let results = results.clone();
            let queue = &queue;
            handles.push(scope.spawn(move || -> anyhow::Result<()> {
                let runtime = tokio::runtime::Builder::new_current_thread().build()?;
                let mut robot = InProcess::new(SolverSettings::PRODUCTION);
                loop {
                    let next = queue.lock().map_err(|_| anyhow::anyhow!("a measuring thread panicked"))?.pop();
                    let Some((id, job)) = next else { return Ok(()) };
                    let measured = match runtime.block_on(measure_arc(&mut robot, &job, &settings)) {
                        Ok(measured) => Some(measured),
                        Err(MeasureError::Blind(end)) => {
                            tracing::warn!(?id, end, "the pattern was out of sight; measurement left out");
                            None
                        }
                        Err(error) => return Err(error).with_context(|| format!("measuring {id:?}")),
                    };
                    if results.send((id, measured)).is_err() {
                        return Ok(());
                    }
                }
            }));
        }
        drop(results);
        for (id, measured) in inbox {
            take(id, measured)?;
            bar.inc(1);
        }
        for handle in handles {
            handle.join().map_err(|_| anyhow::anyhow!("a measuring thread panicked"))??;
        }
        Ok(())
    })
}

/// Runs the remaining phases on threads of this process.
fn in_process(args: &Args, store: &CalibrationStore, calibration: &mut CalibrationRun) -> anyhow::Result<()> {
    while calibration.phase() != Phase::Done {
        let phase = calibration.phase();
        let jobs = calibration.open_jobs();
        let bar = ProgressBar::new(calibration.jobs().len() as u64);
        bar.set_position((calibration.jobs().len() - jobs.len()) as u64);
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
        run_phase(jobs, args.threads as usize, &bar, |id, measured| {
            store.record(&id, measured.as_ref())?;
            calibration.submit(id, measured);
            Ok(())
        })?;
        bar.finish_and_clear();
        if let (Phase::Round(k), Some(error), Some(missed)) =
            (phase, calibration.errors().last(), calibration.unmeasured().last())
        {
            println!(
                "round {k}: mean speed error {error:.4} (normalised: 1 = 400 mm/s or 3 rad/s), {missed} points not measurable"
            );
        }
    }
    Ok(())
}

/// Runs the remaining phases on a farm of this process (coordinator and router), a robot-sim
/// process and worker processes; returns when the calibration is done.
async fn on_farm(args: &Args, dir: &Path, board: CalibrationBoard) -> anyhow::Result<CalibrationBoard> {
    let router = ConnectArgs { mode: Some(Mode::Router), listen: vec![args.listen.clone()], ..ConnectArgs::default() };
    let session =
        router.open().await.with_context(|| format!("cannot listen on {}: is a farm running there?", args.listen))?;
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let log = |name: &str| logs.join(format!("{name}.log"));
    let connect = |role: &str| vec![role.to_owned(), "--connect".into(), args.listen.clone()];
    let mut children = Vec::new();
    let mut robot_sim = connect("robot-sim");
    robot_sim.extend(["--name".into(), "calib".into(), "--robots".into(), args.workers.to_string()]);
    children.push(ChildProcess::spawn("robot-sim", &robot_sim, Log::File(&log("robot-sim")))?);
    for i in 0..args.workers {
        let mut worker = connect("worker");
        worker.extend(["--run".into(), args.run.to_string(), "--name".into(), format!("calib-w{i}")]);
        worker.extend(["--robot".into(), format!("calib-{i}")]);
        children.push(ChildProcess::spawn(&format!("worker-{i}"), &worker, Log::File(&log(&format!("worker-{i}"))))?);
    }
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("{msg:<28} {bar:30} {pos}/{len} measurements, {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let statuses = session
        .declare_subscriber(keys::run_status(&args.run))
        .await
        .map_err(|e| anyhow::anyhow!("cannot follow the calibration: {e}"))?;
    let progress = bar.clone();
    let follow = tokio::spawn(async move {
        while let Ok(sample) = statuses.recv_async().await {
            let Ok(status) = serde_json::from_slice::<serde_json::Value>(&sample.payload().to_bytes()) else {
                continue;
            };
            progress.set_length(status["phase_jobs"].as_u64().unwrap_or(0));
            progress.set_position(status["phase_done"].as_u64().unwrap_or(0));
            progress.set_message(format!("phase {}", status["phase"]));
        }
    });
    let options = ServiceOptions::new(args.run.clone());
    let served = serve(&session, board, &options, crate::robot_sim::wait_for_stop_signal()).await?;
    follow.abort();
    bar.finish_and_clear();
    drop(children);
    let _ = tokio::time::timeout(std::time::Duration::from_secs(3), session.close()).await;
    if served.ending == Ending::Stopped {
        anyhow::bail!("stopped; continue with gaitfarm calibrate --farm --resume --run-dir {}", dir.display());
    }
    Ok(served.board)
}

/// What a calibration starts from, kept in its store so that `--resume` starts it again.
#[derive(serde::Serialize, serde::Deserialize)]
pub(crate) struct Setup {
    plan: CalibrationPlan,
    start: CalibrationTable,
    gait: GaitParams,
    surface: Surface,
    seed: u64,
}

impl Setup {
    fn from_args(args: &Args) -> anyhow::Result<Self> {
        let mut plan = match &args.plan {
            Some(path) => read_json(path, "a calibration plan", "")?,
            None => CalibrationPlan::default(),
        };
        if let Some(iterations) = args.iterations {
            plan.iterations = iterations;
        }
        let gait = crate::eval::load_params(&args.params)?;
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
                    Some(path) => Some(crate::eval::load_params(path)?),
                    None => None,
                };
                let backward = args.backward_set.as_deref().map(crate::eval::load_params).transpose()?;
                let start = CalibrationTable::uncalibrated(plan.normalisation).with_specialised(turning, backward);
                start.validate(&gait).context("the specialised sets cannot be interpolated with --params")?;
                start
            }
        };
        Ok(Self { plan, start, gait, surface: args.surface.into(), seed: args.seed })
    }

    pub(crate) fn calibration(&self) -> CalibrationRun {
        CalibrationRun::new(self.plan.clone(), self.start.clone(), self.gait, self.surface, self.seed)
    }
}

/// The store's file name inside a calibration's directory.
pub(crate) const STORE_FILE: &str = "calibration.sqlite";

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
    let dir = args.run_dir.clone().unwrap_or_else(|| crate::coordinator::timestamped_run_dir("calibration"));
    let path = dir.join(STORE_FILE);
    let (setup, store, mut calibration) = if args.resume {
        let store = CalibrationStore::open(&path)
            .with_context(|| format!("cannot resume the calibration in {}", dir.display()))?;
        let setup: Setup =
            serde_json::from_value(store.setup()?).context("the stored calibration setup cannot be read")?;
        let mut calibration = setup.calibration();
        let done = store.measurements()?;
        println!("resuming {}: {} measurements already made", dir.display(), done.len());
        for (id, measured) in done {
            calibration.submit(id, measured);
        }
        (setup, store, calibration)
    } else {
        let setup = Setup::from_args(&args)?;
        std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let store = CalibrationStore::create(&path, &serde_json::to_value(&setup)?)
            .with_context(|| format!("cannot start a calibration in {}", dir.display()))?;
        let calibration = setup.calibration();
        (setup, store, calibration)
    };
    let started = std::time::Instant::now();
    let calibration = if args.farm {
        let board = on_farm(&args, &dir, CalibrationBoard::new(calibration, store)?).await?;
        let calibration = board.into_calibration();
        for (k, (error, missed)) in calibration.errors().iter().zip(calibration.unmeasured()).enumerate() {
            println!("round {k}: mean speed error {error:.4} (normalised), {missed} points not measurable");
        }
        calibration
    } else {
        in_process(&args, &store, &mut calibration)?;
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
    if let Some(page) = crate::report::write_at_end(&dir).await {
        println!("report: {}", page.display());
    }
    Ok(())
}
