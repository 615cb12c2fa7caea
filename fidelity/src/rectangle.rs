//! The paper's precision test: walking a rectangle on odometry alone. The robot walks each
//! side until its own odometry says the side is done, then turns until its odometry says a
//! quarter turn is done; the closing error is how far from its start the robot really ends,
//! as a share of the perimeter. Run uncalibrated, and with a calibration table.

use gaitfarm_protocol::calibration::CalibrationTable;
use gaitfarm_protocol::client_to_robot::RobotConfig;
use gaitfarm_protocol::sensors::{Pose2, wrap_angle};
use gaitfarm_protocol::{HeadRequest, WalkRequest};
use gaitfarm_robot_sim::robot::SimRobot;
use gaitfarm_robot_sim::robot::default_config;
use gaitfarm_robot_sim::world::SolverSettings;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The calibration table to compare with the uncalibrated walk (`gaitfarm calibrate`
    /// writes it as calibration.json in its run directory)
    #[arg(long, value_name = "FILE")]
    pub table: PathBuf,
    /// The rectangle's sides, mm
    #[arg(long, default_value_t = 1000.0)]
    pub length_mm: f64,
    #[arg(long, default_value_t = 600.0)]
    pub width_mm: f64,
    /// Walking and turning speed
    #[arg(long, default_value_t = 200.0)]
    pub speed_mm_s: f64,
    #[arg(long, default_value_t = 1.0)]
    pub turn_rad_s: f64,
    /// Floor the robot walks on (use the table's)
    #[arg(long, value_enum, default_value_t = gaitfarm_cli::surface_arg::SurfaceArg::Carpet)]
    pub surface: gaitfarm_cli::surface_arg::SurfaceArg,
}

/// Walks the rectangle; returns the true start and end and the corners' true positions.
fn walk(args: &Args, calibration: Option<Box<CalibrationTable>>) -> anyhow::Result<(Pose2, Vec<Pose2>)> {
    let config = RobotConfig { surface: args.surface.into(), calibration, ..default_config() };
    let mut robot = SimRobot::new(config, SolverSettings::PRODUCTION)?;
    let stand = robot.step(WalkRequest::STAND, HeadRequest::default());
    let start = stand.ground_truth.planar;
    let mut odometry = stand.odometry;
    let mut corners = Vec::new();
    for side in [args.length_mm, args.width_mm, args.length_mm, args.width_mm] {
        let from = odometry;
        let forward = WalkRequest { forward_mm_s: args.speed_mm_s, ..WalkRequest::STAND };
        while (odometry.x_mm - from.x_mm).hypot(odometry.y_mm - from.y_mm) < side {
            odometry = robot.step(forward, HeadRequest::default()).odometry;
        }
        let heading = odometry.theta_rad;
        let turn = WalkRequest { turn_rad_s: args.turn_rad_s, ..WalkRequest::STAND };
        while odometry.theta_rad - heading < std::f64::consts::FRAC_PI_2 {
            odometry = robot.step(turn, HeadRequest::default()).odometry;
        }
        let mut frame = robot.step(WalkRequest::STAND, HeadRequest::default());
        for _ in 0..15 {
            frame = robot.step(WalkRequest::STAND, HeadRequest::default());
        }
        odometry = frame.odometry;
        corners.push(frame.ground_truth.planar);
    }
    Ok((start, corners))
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let hint = " (make one with gaitfarm calibrate)";
    let table: CalibrationTable = gaitfarm_cli::input_file::read_json(&args.table, "a calibration table", hint)?;
    gaitfarm_cli::input_file::check(&args.table, table.validate(&default_config().gait))?;
    let perimeter = 2.0 * (args.length_mm + args.width_mm);
    println!(
        "a {:.0} x {:.0} mm rectangle on odometry alone, {:.0} mm/s and {:.1} rad/s, perimeter {perimeter:.0} mm",
        args.length_mm, args.width_mm, args.speed_mm_s, args.turn_rad_s
    );
    for (name, calibration) in [("uncalibrated", None), ("calibrated", Some(Box::new(table)))] {
        let (start, corners) = walk(&args, calibration)?;
        let end = corners.last().copied().unwrap_or(start);
        let error = (end.x_mm - start.x_mm).hypot(end.y_mm - start.y_mm);
        let turned: Vec<String> = std::iter::once(start)
            .chain(corners.iter().copied())
            .collect::<Vec<_>>()
            .windows(2)
            .map(|w| format!("{:.0}", wrap_angle(w[1].theta_rad - w[0].theta_rad).to_degrees()))
            .collect();
        println!(
            "{name:>13}: closing error {error:.0} mm = {:.1} % of the perimeter; true turn at each corner (deg): {}",
            100.0 * error / perimeter,
            turned.join(", ")
        );
    }
    Ok(())
}
