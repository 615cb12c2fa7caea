//! A calibration's measurements, run here: on threads of this process, each with a simulated
//! robot of its own, or as jobs on a local farm of supervised processes that this process
//! coordinates. Either way every measurement is stored as it comes in.

use crate::farm::{Farm, Simulation};
use anyhow::Context;
use gaitfarm_cli::stop_signal::wait_for_stop_signal;
use gaitfarm_coordinator::calibration::board::{CalibrationBoard, CalibrationStatus};
use gaitfarm_coordinator::calibration::run::{CalibrationRun, MeasureId, Phase};
use gaitfarm_coordinator::calibration::setup::{STORE_FILE, Setup};
use gaitfarm_coordinator::calibration::store::CalibrationStore;
use gaitfarm_coordinator::service::{Ending, ServiceOptions, serve};
use gaitfarm_net::connect::{ConnectArgs, Mode};
use gaitfarm_protocol::{RunId, keys};
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::arc_measurement::{ArcJob, ArcMeasurement, MeasureError, MeasureSettings, measure_arc};
use gaitfarm_worker::in_process::InProcess;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::Path;
use std::sync::Mutex;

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

/// Runs the remaining phases on `threads` threads of this process, each with its robot.
pub fn in_process(threads: u16, store: &CalibrationStore, calibration: &mut CalibrationRun) -> anyhow::Result<()> {
    while calibration.phase() != Phase::Done {
        let phase = calibration.phase();
        let jobs = calibration.open_jobs();
        let bar = measurement_bar(calibration.jobs().len() as u64);
        bar.set_position((calibration.jobs().len() - jobs.len()) as u64);
        bar.set_message(phase_name(phase));
        run_phase(jobs, threads as usize, &bar, |id, measured| {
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

/// A local farm for a calibration: this process is its coordinator and router.
#[derive(Debug, Clone)]
pub struct CalibrationFarm {
    /// Where this process listens as the farm's router.
    pub listen: String,
    pub workers: u16,
    /// The calibration's name on the network.
    pub run: RunId,
}

/// Runs the remaining phases on a farm of this process (coordinator and router), a robot-sim
/// process and worker processes, all supervised as `gaitfarm farm`'s are; returns when the
/// calibration is done.
pub async fn on_farm(farm: &CalibrationFarm, dir: &Path, board: CalibrationBoard) -> anyhow::Result<CalibrationBoard> {
    let router = ConnectArgs { mode: Some(Mode::Router), listen: vec![farm.listen.clone()], ..ConnectArgs::default() };
    let session =
        router.open().await.with_context(|| format!("cannot listen on {}: is a farm running there?", farm.listen))?;
    let mut children = Farm::new(&farm.listen, &dir.join("logs"))?;
    children.start_workers(&["--run".into(), farm.run.to_string()], "calib", farm.workers, Simulation::RobotSim)?;
    let bar = measurement_bar(0);
    let statuses = session
        .declare_subscriber(keys::run_status(&farm.run))
        .await
        .map_err(|e| anyhow::anyhow!("cannot follow the calibration: {e}"))?;
    let progress = bar.clone();
    let follow = tokio::spawn(async move {
        while let Ok(sample) = statuses.recv_async().await {
            let Ok(status) = serde_json::from_slice::<CalibrationStatus>(&sample.payload().to_bytes()) else {
                continue;
            };
            progress.set_length(status.phase_jobs as u64);
            progress.set_position(status.phase_done as u64);
            match &status.paused {
                Some(reason) => progress.set_message(format!("{}; PAUSED: {reason}", phase_name(status.phase))),
                None => progress.set_message(phase_name(status.phase)),
            }
        }
    });
    let options = ServiceOptions::new(farm.run.clone());
    let served = tokio::select! {
        served = serve(&session, board, &options, wait_for_stop_signal()) => served?,
        error = children.supervise() => {
            follow.abort();
            return Err(error.context("the calibration's farm failed"));
        }
    };
    follow.abort();
    bar.finish_and_clear();
    if !children.restarts().is_empty() {
        println!("children restarted: {}", children.restarts_line());
    }
    drop(children);
    let _ = tokio::time::timeout(std::time::Duration::from_secs(3), session.close()).await;
    if served.ending == Ending::Stopped {
        anyhow::bail!("stopped; continue with gaitfarm calibrate --farm --resume --run-dir {}", dir.display());
    }
    Ok(served.board)
}

/// The calibration's progress bar, over `len` measurements.
fn measurement_bar(len: u64) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{msg:<28} {bar:30} {pos}/{len} measurements, {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// A phase as the progress bar names it.
pub fn phase_name(phase: Phase) -> String {
    match phase {
        Phase::FirstPass => "first pass (speed sweeps)".to_owned(),
        Phase::Round(0) => "round 0 (before calibration)".to_owned(),
        Phase::Round(k) => format!("round {k} (after adjustment {k})"),
        Phase::Done => "done".to_owned(),
    }
}

/// Opens the calibration in `dir`: a new one of `setup`, or, without one, the stored one with
/// its measurements replayed (a calibration is deterministic given its measurements).
pub fn open(dir: &Path, setup: Option<Setup>) -> anyhow::Result<(Setup, CalibrationStore, CalibrationRun)> {
    let path = dir.join(STORE_FILE);
    let Some(setup) = setup else {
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
        return Ok((setup, store, calibration));
    };
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let store = CalibrationStore::create(&path, &serde_json::to_value(&setup)?)
        .with_context(|| format!("cannot start a calibration in {}", dir.display()))?;
    let calibration = setup.calibration();
    Ok((setup, store, calibration))
}
