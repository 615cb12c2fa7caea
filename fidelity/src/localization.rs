//! How well the robot localizes itself from the pattern while walking: single images and the
//! smoothed track against ground truth, by distance from 0.6 to 2.6 m, on the paper's axes:
//! x perpendicular to the pattern's wall, y along it (the paper's x = -c sin(delta),
//! y = -a + c cos(delta); it reports 16 and 38 mm for single images). The robot's eye is the
//! farm's typical one (protocol::eye), the calibration itself for comparison, and robots drawn
//! across the eye's ranges.

use gaitfarm_protocol::WalkRequest;
use gaitfarm_protocol::body::BodyVariant;
use gaitfarm_protocol::client_to_robot::RobotConfig;
use gaitfarm_protocol::eye::EyeVariant;
use gaitfarm_protocol::sensors::{IMAGE_HEIGHT, IMAGE_WIDTH, Pose2, Pose3, SensorFrame};
use gaitfarm_robot_sim::camera::project;
use gaitfarm_robot_sim::lens::{CameraModel, Lens};
use gaitfarm_robot_sim::pattern::{BOARD_Z_MM, LANDMARKS_MM};
use gaitfarm_robot_sim::robot::SimRobot;
use gaitfarm_robot_sim::robot::default_config;
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::controller::gaze;
use gaitfarm_worker::localizer::Localizer;
use gaitfarm_worker::smoothing::{Gains, Smoother};
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion};
use rand::{Rng, SeedableRng};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Seconds walked from each starting distance
    #[arg(long, default_value_t = 4.0)]
    pub seconds: f64,
    /// Robots with eyes drawn across the eye's ranges, besides the typical and the calibrated one
    #[arg(long, default_value_t = 6)]
    pub robots: u32,
}

/// Distances of the camera from the wall (mm); the body centre is about 150 mm further back.
const DISTANCES_MM: [f64; 6] = [600.0, 1000.0, 1400.0, 1800.0, 2200.0, 2600.0];
const CAMERA_AHEAD_MM: f64 = 150.0;
/// The smoothed track is scored from this time on, once it has settled.
const SMOOTHED_FROM_S: f64 = 0.5;

#[derive(Default, Clone)]
struct Errors {
    x: Vec<f64>,
    y: Vec<f64>,
}

impl Errors {
    fn add(&mut self, estimate: Pose2, truth: Pose2) {
        self.x.push((estimate.x_mm - truth.x_mm).abs());
        self.y.push((estimate.y_mm - truth.y_mm).abs());
    }

    fn extend(&mut self, other: &Errors) {
        self.x.extend(&other.x);
        self.y.extend(&other.y);
    }

    fn mean(v: &[f64]) -> f64 {
        v.iter().sum::<f64>() / v.len().max(1) as f64
    }

    fn show(&self) -> String {
        if self.x.is_empty() {
            return format!("{:>13}", "none");
        }
        format!("{:5.1} / {:5.1}", Self::mean(&self.x), Self::mean(&self.y))
    }
}

/// What one distance (or all of them) gave.
#[derive(Default, Clone)]
struct Tally {
    frames: usize,
    in_view: usize,
    recognised_in_view: usize,
    recognised: usize,
    single: Errors,
    smoothed: Errors,
}

impl Tally {
    fn extend(&mut self, other: &Tally) {
        self.frames += other.frames;
        self.in_view += other.in_view;
        self.recognised_in_view += other.recognised_in_view;
        self.recognised += other.recognised;
        self.single.extend(&other.single);
        self.smoothed.extend(&other.smoothed);
    }

    fn line(&self, label: &str) -> String {
        let share = |part: usize, whole: usize| 100.0 * part as f64 / whole.max(1) as f64;
        format!(
            "{label:>9}  {:5.0} %  {:7.0} %  {:5.0} %   {}   {}",
            share(self.in_view, self.frames),
            share(self.recognised_in_view, self.in_view),
            share(self.recognised, self.frames),
            self.single.show(),
            self.smoothed.show()
        )
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    println!(
        "walking sideways and turning a little in front of the pattern, gaze on its centre, known gait, {} s from each distance",
        args.seconds
    );
    println!("x: perpendicular to the wall, y: along it; mean |error| in mm");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(43);
    let mut eyes = vec![
        ("typical eye (the farm's robot)".to_owned(), EyeVariant::TYPICAL),
        ("calibrated eye (what the localization assumes)".to_owned(), EyeVariant::CALIBRATED),
    ];
    for k in 0..args.robots {
        let eye = EyeVariant::within_range(std::array::from_fn(|_| rng.random_range(-1.0..=1.0)));
        eyes.push((format!("robot {} ({eye})", k + 1), eye));
    }
    let mut overall = Vec::new();
    for (name, eye) in &eyes {
        println!("{name}:");
        println!("{:>9}  in view  found in view  found   single x / y    smoothed x / y", "camera at");
        let mut all = Tally::default();
        for (i, distance) in DISTANCES_MM.iter().enumerate() {
            let tally = walk_in_front_of_the_pattern(*eye, i, distance + CAMERA_AHEAD_MM, args.seconds)?;
            println!("{}", tally.line(&format!("{distance:.0} mm")));
            all.extend(&tally);
        }
        println!("{}", all.line("all"));
        overall.push((name.clone(), all));
    }
    println!("the paper: single images 16 / 38 mm (x / y) from 0.6 to 2.6 m");
    for (name, tally) in overall.iter().take(2) {
        println!("{name}: single {}, smoothed {}", tally.single.show(), tally.smoothed.show());
    }
    let drawn: Vec<&Tally> = overall.iter().skip(2).map(|(_, t)| t).collect();
    if !drawn.is_empty() {
        let range = |of: fn(&Tally) -> &Vec<f64>| {
            let means: Vec<f64> = drawn.iter().map(|t| Errors::mean(of(t))).collect();
            let low = means.iter().copied().fold(f64::INFINITY, f64::min);
            let high = means.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            format!("{low:.1} to {high:.1}")
        };
        println!("{} drawn robots: single x {} / y {} mm", drawn.len(), range(|t| &t.single.x), range(|t| &t.single.y));
    }
    Ok(())
}

/// Walks sideways in front of the pattern with the camera `distance` mm from the wall.
fn walk_in_front_of_the_pattern(eye: EyeVariant, i: usize, distance: f64, seconds: f64) -> anyhow::Result<Tally> {
    let side = if i % 2 == 0 { 1.0 } else { -1.0 };
    let start = Pose2 { x_mm: -distance, y_mm: -side * 0.15 * distance, theta_rad: side * 0.1 };
    let body = BodyVariant { eye, ..BodyVariant::NOMINAL };
    let config = RobotConfig { start, seed: i as u64, body, ..default_config() };
    let mut robot = SimRobot::new(config, SolverSettings::PRODUCTION)?;
    let own_lens = CameraModel::ERS7.lens.varied(&eye);
    let mut smoother = Smoother::new(Gains::default());
    let mut localizer = Localizer::new();
    let walk = WalkRequest { forward_mm_s: 0.0, left_mm_s: side * 100.0, turn_rad_s: -side * 0.1 };
    let mut tally = Tally::default();
    for _ in 0..(seconds * 30.0).round() as usize {
        let believed = smoother.predict(robot.time_s()).unwrap_or(start);
        let frame = robot.step(walk, gaze(believed));
        let truth = frame.ground_truth.planar;
        let estimate = localizer.localize(&frame);
        smoother.update(frame.time_s, estimate);
        let in_view = landmarks_in_view(&own_lens, &frame);
        tally.frames += 1;
        tally.in_view += in_view as usize;
        if let Some(pose) = estimate {
            tally.recognised += 1;
            tally.recognised_in_view += in_view as usize;
            tally.single.add(pose, truth);
        }
        if let Some(pose) = smoother.predict(frame.time_s).filter(|_| frame.time_s > SMOOTHED_FROM_S) {
            tally.smoothed.add(pose, truth);
        }
    }
    Ok(tally)
}

/// Whether all three landmarks, at the board's mid-height, lie inside the image the robot's
/// own lens made from where its camera truly was.
fn landmarks_in_view(lens: &Lens, frame: &SensorFrame) -> bool {
    let camera = isometry(&frame.ground_truth.camera);
    let height = 0.5 * (BOARD_Z_MM.0 + BOARD_Z_MM.1);
    LANDMARKS_MM.iter().all(|y| {
        project(lens, &camera, Point3::new(0.0, *y, height)).is_some_and(|(column, row)| {
            (0.0..IMAGE_WIDTH as f64).contains(&column) && (0.0..IMAGE_HEIGHT as f64).contains(&row)
        })
    })
}

fn isometry(pose: &Pose3) -> Isometry3<f64> {
    let [w, i, j, k] = pose.rotation_wxyz;
    let [x, y, z] = pose.position_mm;
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_quaternion(Quaternion::new(w, i, j, k)))
}
