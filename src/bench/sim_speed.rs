//! How fast one robot simulates: simulated seconds per CPU second, walking the known gait with
//! the camera rendering every frame, and the camera's share on its own.

use super::cpu_time::thread_cpu_time;
use gaitfarm_protocol::{HeadRequest, WalkRequest};
use gaitfarm_robot_sim::camera::{Camera, CameraPose};
use gaitfarm_robot_sim::robot::SimRobot;
use gaitfarm_robot_sim::server::default_config;
use gaitfarm_robot_sim::world::SolverSettings;
use nalgebra::{Translation3, UnitQuaternion};
use rand::SeedableRng;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Simulated seconds to walk
    #[arg(long, default_value_t = 20.0)]
    pub seconds: f64,
    #[arg(long, default_value_t = SolverSettings::PRODUCTION.substeps)]
    pub substeps: u32,
    #[arg(long, default_value_t = SolverSettings::PRODUCTION.iterations)]
    pub iterations: usize,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let settings = SolverSettings { substeps: args.substeps, iterations: args.iterations };
    let mut robot = SimRobot::new(default_config(), settings)?;
    let walk = WalkRequest { forward_mm_s: 250.0, ..WalkRequest::STAND };
    let frames = (args.seconds * 30.0).round() as u64;
    let start = thread_cpu_time();
    let mut last = None;
    for _ in 0..frames {
        last = Some(robot.step(walk, HeadRequest::default()));
    }
    let cpu = (thread_cpu_time() - start).as_secs_f64();
    let simulated = frames as f64 / 30.0;
    let walked = last.map(|f| f.ground_truth.planar.x_mm - default_config().start.x_mm).unwrap_or(0.0);

    let mut camera = Camera::new(100.0);
    let pose = CameraPose::from_parts(Translation3::new(-1200.0, 0.0, 250.0), UnitQuaternion::identity());
    let mut noise = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let renders = 300;
    let camera_start = thread_cpu_time();
    for _ in 0..renders {
        std::hint::black_box(camera.render(&pose, &pose, &mut noise));
    }
    let per_render = (thread_cpu_time() - camera_start).as_secs_f64() / renders as f64;

    println!(
        "settings: {} substeps per 8 ms frame (dt {:.1} ms), {} solver iteration(s)",
        settings.substeps,
        settings.dt() * 1000.0,
        settings.iterations
    );
    println!("walked {walked:.0} mm forward in {simulated:.1} simulated s, {frames} camera frames");
    println!("CPU time {cpu:.3} s: {:.1} simulated seconds per CPU second", simulated / cpu);
    println!(
        "camera alone: {:.0} us per 208 x 160 frame ({:.0} % of the total)",
        per_render * 1e6,
        100.0 * per_render * frames as f64 / cpu
    );
    Ok(())
}
