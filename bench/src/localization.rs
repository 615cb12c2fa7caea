//! How well the robot localizes itself from the pattern while walking: single images and the
//! smoothed track, against ground truth, split into the error across the line of sight and the
//! error in distance (the paper reports 16 mm and 38 mm for single images from 0.6 to 2.6 m);
//! with the ERS-7's camera and, for comparison, the data sheet's exact pinhole.

use gaitfarm_protocol::WalkRequest;
use gaitfarm_protocol::client_to_robot::RobotConfig;
use gaitfarm_protocol::sensors::Pose2;
use gaitfarm_robot_sim::lens::CameraModel;
use gaitfarm_robot_sim::robot::SimRobot;
use gaitfarm_robot_sim::robot::default_config;
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::controller::gaze;
use gaitfarm_worker::localizer::Localizer;
use gaitfarm_worker::smoothing::{Gains, Smoother};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Seconds walked from each starting distance
    #[arg(long, default_value_t = 4.0)]
    pub seconds: f64,
}

#[derive(Default)]
struct Errors {
    across: Vec<f64>,
    distance: Vec<f64>,
    /// Perpendicular to the wall and along it: the paper's x and y.
    x: Vec<f64>,
    y: Vec<f64>,
}

impl Errors {
    fn add(&mut self, estimate: Pose2, truth: Pose2) {
        let range = truth.x_mm.hypot(truth.y_mm);
        let (ux, uy) = (truth.x_mm / range, truth.y_mm / range);
        let (ex, ey) = (estimate.x_mm - truth.x_mm, estimate.y_mm - truth.y_mm);
        self.distance.push((ex * ux + ey * uy).abs());
        self.across.push((-ex * uy + ey * ux).abs());
        self.x.push(ex.abs());
        self.y.push(ey.abs());
    }

    fn summary(&self) -> String {
        if self.x.is_empty() {
            return "no frame localized, no error to give".to_owned();
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        let median = |v: &[f64]| {
            let mut sorted = v.to_vec();
            sorted.sort_by(f64::total_cmp);
            sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN)
        };
        let show = |v: &[f64]| format!("{:5.1} ({:5.1})", mean(v), median(v));
        format!(
            "mean (median) |error| in mm: x {}  y {}  across {}  distance {}",
            show(&self.x),
            show(&self.y),
            show(&self.across),
            show(&self.distance)
        )
    }
}

/// How far the camera sits ahead of the body centre with the head straight.
const CAMERA_AHEAD_MM: f64 = 150.0;

pub fn run(args: Args) -> anyhow::Result<()> {
    println!(
        "walking sideways and turning a little in front of the pattern, gaze on its centre, known gait, {} s per start",
        args.seconds
    );
    let mut overall = Vec::new();
    for (name, camera) in [
        ("ERS-7 camera", CameraModel::ERS7),
        ("data-sheet pinhole (the camera before)", CameraModel::data_sheet_pinhole()),
    ] {
        println!("{name}:");
        overall.push((name, walk_past_the_pattern(camera, args.seconds)?));
    }
    println!("the paper: single images 16 mm / 38 mm (x / y) from 0.6 to 2.6 m");
    for (name, line) in overall {
        println!("{name}: {line}");
    }
    Ok(())
}

/// Walks in front of the pattern from each distance with `camera`, printing the errors per
/// distance; returns the overall single-image line.
fn walk_past_the_pattern(camera: CameraModel, seconds: f64) -> anyhow::Result<String> {
    // Distances of the camera from the wall; the body centre is about 150 mm further back.
    let starts = [600.0, 1000.0, 1400.0, 1800.0, 2200.0, 2600.0].map(|d: f64| d + CAMERA_AHEAD_MM);
    let (mut all_single, mut all_smooth) = (Errors::default(), Errors::default());
    let (mut frames, mut recognised) = (0usize, 0usize);
    for (i, distance) in starts.iter().enumerate() {
        let side = if i % 2 == 0 { 1.0 } else { -1.0 };
        let start = Pose2 { x_mm: -distance, y_mm: -side * 0.15 * distance, theta_rad: side * 0.1 };
        let config = RobotConfig { start, seed: i as u64, ..default_config() };
        let mut robot = SimRobot::with_camera(config, SolverSettings::PRODUCTION, camera)?;
        let mut smoother = Smoother::new(Gains::default());
        let mut localizer = Localizer::for_camera(&camera);
        let (mut single, mut smooth) = (Errors::default(), Errors::default());
        let walk = WalkRequest { forward_mm_s: 0.0, left_mm_s: side * 100.0, turn_rad_s: -side * 0.1 };
        let count = (seconds * 30.0).round() as usize;
        let mut seen_here = 0;
        for _ in 0..count {
            let believed = smoother.predict(robot.time_s()).unwrap_or(start);
            let frame = robot.step(walk, gaze(believed));
            let truth = frame.ground_truth.planar;
            let estimate = localizer.localize(&frame);
            smoother.update(frame.time_s, estimate);
            if let Some(pose) = estimate {
                seen_here += 1;
                single.add(pose, truth);
                all_single.add(pose, truth);
            }
            if let Some(pose) = smoother.predict(frame.time_s) {
                if frame.time_s > 0.5 {
                    smooth.add(pose, truth);
                    all_smooth.add(pose, truth);
                }
            }
        }
        frames += count;
        recognised += seen_here;
        println!(
            "  camera {:4.0} mm from the wall: pattern in {:3.0} % of frames",
            distance - CAMERA_AHEAD_MM,
            100.0 * seen_here as f64 / count as f64
        );
        println!("      single images: {}", single.summary());
        println!("      smoothed:      {}", smooth.summary());
    }
    println!("  overall, pattern recognised in {:.1} % of {frames} frames", 100.0 * recognised as f64 / frames as f64);
    println!("      single images: {}", all_single.summary());
    println!("      smoothed:      {}", all_smooth.summary());
    Ok(format!(
        "pattern in {:.1} % of frames; single images {}",
        100.0 * recognised as f64 / frames as f64,
        all_single.summary()
    ))
}
