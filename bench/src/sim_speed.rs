//! How fast one robot simulates: simulated seconds per CPU second, racing the evaluation's own
//! course with the known gait (both parts, in front of the pattern, as `gaitfarm eval` does)
//! with the camera rendering every frame, and the camera's share on its own; with the ERS-7's
//! camera and, for comparison, with the data sheet's exact pinhole.

use super::cpu_time::thread_cpu_time;
use gaitfarm_cli::solver_args::SolverArgs;
use gaitfarm_robot_sim::camera::{Camera, CameraPose, PoseHistory};
use gaitfarm_robot_sim::lens::CameraModel;
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::evaluation::{Settings, evaluate};
use gaitfarm_worker::in_process::InProcess;
use nalgebra::{Translation3, UnitQuaternion};
use rand::SeedableRng;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Evaluation runs of the course (seeds 0, 1, ...)
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..))]
    pub runs: u64,
    #[command(flatten)]
    pub solver: SolverArgs,
}

/// `runs` evaluation runs of the known gait with `camera`, in this thread: CPU seconds, frames
/// and the forward part's mean speed.
async fn course(settings: SolverSettings, camera: CameraModel, runs: u64) -> anyhow::Result<(f64, u64, f64)> {
    let mut robot = InProcess::with_camera(settings, camera);
    let scoring = Settings::default();
    let (mut frames, mut xdot) = (0, 0.0);
    let start = thread_cpu_time();
    for seed in 0..runs {
        let job = super::known_gait_job(seed);
        // InProcess never waits: the run is this thread's work alone.
        let outcome = evaluate(&mut robot, &job, &scoring, None).await?;
        frames += outcome.frames;
        xdot += outcome.forward.xdot_mm_s / runs as f64;
    }
    Ok(((thread_cpu_time() - start).as_secs_f64(), frames, xdot))
}

/// CPU seconds per rendered frame of `camera` looking at the pattern from 1.2 m while the head
/// turns (so that every row has its own pose to interpolate).
fn render_cost(camera: CameraModel, renders: usize) -> f64 {
    let mut camera = Camera::new(camera, 100.0);
    let mut history = PoseHistory::new(0.1);
    for k in 0..=20 {
        let t = 1.0 - 0.04 + 0.002 * k as f64;
        let yaw = 0.5 * (t - 1.0);
        history.push(
            t,
            CameraPose::from_parts(
                Translation3::new(-1200.0, 0.0, 250.0),
                UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
            ),
        );
    }
    let mut noise = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let start = thread_cpu_time();
    for _ in 0..renders {
        std::hint::black_box(camera.render(&history, &mut noise));
    }
    (thread_cpu_time() - start).as_secs_f64() / renders as f64
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    let settings = args.solver.settings();
    println!("settings: {settings}");
    for (name, camera) in
        [("ERS-7 camera", CameraModel::ERS7), ("data-sheet pinhole", CameraModel::data_sheet_pinhole())]
    {
        let (cpu, frames, xdot) = course(settings, camera, args.runs).await?;
        let simulated = frames as f64 / 30.0;
        let per_render = render_cost(camera, 300);
        println!(
            "{name}: {} runs of the course, {frames} camera frames ({simulated:.1} simulated s), forward xdot {xdot:.0} mm/s",
            args.runs
        );
        println!("    CPU time {cpu:.3} s: {:.1} simulated seconds per CPU second", simulated / cpu);
        println!(
            "    camera alone: {:.0} us per 208 x 160 frame from 1.2 m ({:.0} % of the total)",
            per_render * 1e6,
            100.0 * per_render * frames as f64 / cpu
        );
    }
    Ok(())
}
