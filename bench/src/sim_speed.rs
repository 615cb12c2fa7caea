//! How fast one robot simulates: simulated seconds per CPU second, walking the known gait with
//! the camera rendering every frame, and the camera's share on its own; with the ERS-7's
//! camera and, for comparison, with the data sheet's exact pinhole.

use super::cpu_time::thread_cpu_time;
use gaitfarm_cli::solver_args::SolverArgs;
use gaitfarm_protocol::{HeadRequest, WalkRequest};
use gaitfarm_robot_sim::camera::{Camera, CameraPose, PoseHistory};
use gaitfarm_robot_sim::lens::CameraModel;
use gaitfarm_robot_sim::robot::SimRobot;
use gaitfarm_robot_sim::robot::default_config;
use gaitfarm_robot_sim::world::SolverSettings;
use nalgebra::{Translation3, UnitQuaternion};
use rand::SeedableRng;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Simulated seconds to walk
    #[arg(long, default_value_t = 20.0)]
    pub seconds: f64,
    #[command(flatten)]
    pub solver: SolverArgs,
}

/// One robot walking with `camera`: simulated seconds per CPU second and how far it walked.
fn walk(settings: SolverSettings, camera: CameraModel, seconds: f64) -> anyhow::Result<(f64, f64, u64)> {
    let mut robot = SimRobot::with_camera(default_config(), settings, camera)?;
    let walk = WalkRequest { forward_mm_s: 250.0, ..WalkRequest::STAND };
    let frames = (seconds * 30.0).round() as u64;
    let start = thread_cpu_time();
    let mut last = None;
    for _ in 0..frames {
        last = Some(robot.step(walk, HeadRequest::default()));
    }
    let cpu = (thread_cpu_time() - start).as_secs_f64();
    let walked = last.map(|f| f.ground_truth.planar.x_mm - default_config().start.x_mm).unwrap_or(0.0);
    Ok((cpu, walked, frames))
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

pub fn run(args: Args) -> anyhow::Result<()> {
    let settings = args.solver.settings();
    println!("settings: {settings}");
    let simulated = (args.seconds * 30.0).round() / 30.0;
    for (name, camera) in
        [("ERS-7 camera", CameraModel::ERS7), ("data-sheet pinhole", CameraModel::data_sheet_pinhole())]
    {
        let (cpu, walked, frames) = walk(settings, camera, args.seconds)?;
        let per_render = render_cost(camera, 300);
        println!("{name}: walked {walked:.0} mm forward in {simulated:.1} simulated s, {frames} camera frames");
        println!("    CPU time {cpu:.3} s: {:.1} simulated seconds per CPU second", simulated / cpu);
        println!(
            "    camera alone: {:.0} us per 208 x 160 frame ({:.0} % of the total)",
            per_render * 1e6,
            100.0 * per_render * frames as f64 / cpu
        );
    }
    Ok(())
}
