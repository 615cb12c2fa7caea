//! `gaitfarm bench speeds`: a parameter set's top speeds, from ground truth: straight in each of
//! the 8 walk directions and turning on the spot either way. Each is a request no ERS-7 walk
//! reaches (the walking engine limits it to what the set can step), a run-up, then a timed
//! stretch; beside them the real ERS-7's figures (rUNSWift 2005's logs, shared/reference/ers7.md).

use super::body_args::BodyArgs;
use anyhow::Context;
use gaitfarm_cli::solver_args::SolverArgs;
use gaitfarm_protocol::client_to_robot::RobotConfig;
use gaitfarm_protocol::walk::{MAX_LINEAR_SPEED_MM_S, MAX_TURN_SPEED_RAD_S};
use gaitfarm_protocol::{GaitParams, HeadRequest, WalkRequest};
use gaitfarm_robot_sim::ers7::Drive;
pub use gaitfarm_robot_sim::motion::{
    CLOSEST_REAL_KNEE_GAP_MM, KNEE_HOUSINGS_MEET_MM, Motion, measure, measure_motion,
};
use gaitfarm_robot_sim::robot::SimRobot;
use gaitfarm_robot_sim::robot::default_config;
use gaitfarm_robot_sim::step_limits::steppable;
use gaitfarm_robot_sim::world::SolverSettings;
use rayon::prelude::*;
use serde::Serialize;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Parameter sets to measure: `default` for the known gait, or JSON files; repeat to
    /// compare several side by side
    #[arg(long, default_value = "default")]
    pub params: Vec<String>,
    /// Simulated seconds of run-up before the timed stretch
    #[arg(long, default_value_t = 2.0)]
    pub run_up: f64,
    /// Simulated seconds of the timed stretch
    #[arg(long, default_value_t = 3.0)]
    pub timed: f64,
    /// Each set at every step period from 10 to 125 frames (80 ms to 1 s), everything else
    /// as it is, forward, backward, sideways and turning, beside the fastest real ERS-7s
    #[arg(long)]
    pub period_sweep: bool,
    /// The robot's body, changed
    #[command(flatten)]
    pub body: BodyArgs,
    /// The physics solver, changed (to check a set under the fine reference)
    #[command(flatten)]
    pub solver: SolverArgs,
    /// Print the speeds as JSON instead of a table
    #[arg(long)]
    pub json: bool,
}

/// A robot walking `gait` whose body is changed as `body` says.
pub fn robot_with(gait: GaitParams, settings: SolverSettings, body: &BodyArgs) -> anyhow::Result<SimRobot> {
    let config = RobotConfig { gait, body: body.body(), ..default_config() };
    SimRobot::with_drive(config, settings, body.apply(Drive::paper())).context("the parameter set is out of bounds")
}

/// [`measure_motion`] on a robot whose body is changed as `body` says.
pub fn measure_motion_with(
    gait: GaitParams,
    settings: SolverSettings,
    body: &BodyArgs,
    request: WalkRequest,
    run_up_s: f64,
    timed_s: f64,
) -> anyhow::Result<Motion> {
    let mut robot = robot_with(gait, settings, body)?;
    Ok(measure(&mut robot, |robot| robot.step(request, HeadRequest::default()), run_up_s, timed_s)?)
}

/// One measured direction or turn of one parameter set.
#[derive(Debug, Clone, Serialize)]
pub struct TopSpeed {
    /// "0 deg" (forward) to "-45 deg", "turn left", "turn right".
    pub motion: String,
    /// The speed in the requested direction (mm/s), or the turning rate (rad/s).
    pub speed: f64,
    /// What the walking engine planned to step for the request (same units).
    pub planned: f64,
    pub measured: Motion,
}

#[derive(Debug, Clone, Serialize)]
pub struct Envelope {
    pub params: String,
    /// The set's step period (motor frames).
    pub step_frames: f64,
    pub speeds: Vec<TopSpeed>,
}

/// The 8 walk directions (degrees, counter-clockwise from forward) and the two turns.
const DIRECTIONS: [f64; 8] = [0.0, 45.0, 90.0, 135.0, 180.0, -135.0, -90.0, -45.0];

/// `gait`'s top speeds on a robot whose body is changed as `body` says, under `settings`: each
/// motion a robot of its own, all of them side by side on the cores.
pub fn envelope(
    name: &str,
    gait: GaitParams,
    settings: SolverSettings,
    body: &BodyArgs,
    run_up_s: f64,
    timed_s: f64,
) -> anyhow::Result<Envelope> {
    // Each motion's request, and how its speed is read: along the heading, or as a turn.
    let straight = DIRECTIONS.map(|degrees| {
        let (s, c) = degrees.to_radians().sin_cos();
        let request = WalkRequest {
            forward_mm_s: c * MAX_LINEAR_SPEED_MM_S,
            left_mm_s: s * MAX_LINEAR_SPEED_MM_S,
            turn_rad_s: 0.0,
        };
        (format!("{degrees:.0} deg"), request, Some((c, s)))
    });
    let turns = [("turn left", 1.0), ("turn right", -1.0)].map(|(motion, sign)| {
        (motion.to_owned(), WalkRequest { turn_rad_s: sign * MAX_TURN_SPEED_RAD_S, ..WalkRequest::STAND }, None)
    });
    let motions: Vec<_> = straight.into_iter().chain(turns).collect();
    let speeds = motions
        .into_par_iter()
        .map(|(motion, request, heading)| {
            let measured = measure_motion_with(gait, settings, body, request, run_up_s, timed_s)?;
            let planned = steppable(&gait, request);
            let (speed, planned) = match heading {
                Some((c, s)) => {
                    (c * measured.forward_mm_s + s * measured.left_mm_s, planned.forward_mm_s.hypot(planned.left_mm_s))
                }
                None => {
                    let sign = request.turn_rad_s.signum();
                    (sign * measured.turn_rad_s, sign * planned.turn_rad_s)
                }
            };
            Ok(TopSpeed { motion, speed, planned, measured })
        })
        .collect::<anyhow::Result<_>>()?;
    Ok(Envelope { params: name.to_owned(), step_frames: gait.step_frames, speeds })
}

/// The real ERS-7's figures to set beside each motion: rUNSWift 2005's calibration logs
/// (`bench real-walks`), and what UNSW's step sizes planned where it is more.
fn real_ers7(motion: &str) -> &'static str {
    match motion {
        "0 deg" => "410 mm/s (FF log)",
        "180 deg" => "206 mm/s (PG22 log), 290 planned",
        "90 deg" => "246 mm/s (PG22 log)",
        "-90 deg" => "233 mm/s (PG22 log)",
        "turn left" => "3.40 rad/s (PG22 log)",
        "turn right" => "3.26 rad/s (PG22 log)",
        _ => "",
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    args.body.validate()?;
    debug_assert!(!args.period_sweep, "lib.rs hands --period-sweep to period_sweep");
    let settings = args.solver.settings();
    let gaits = args.params.iter().map(|source| gaitfarm_cli::input_file::load_params(source));
    let gaits = gaits.collect::<anyhow::Result<Vec<_>>>()?;
    let envelopes = (args.params.par_iter().zip(&gaits))
        .map(|(source, &gait)| envelope(source, gait, settings, &args.body, args.run_up, args.timed))
        .collect::<anyhow::Result<Vec<_>>>()?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&envelopes)?);
        return Ok(());
    }
    println!(
        "top speeds from ground truth ({}; {settings}): requests of {MAX_LINEAR_SPEED_MM_S:.0} mm/s or {MAX_TURN_SPEED_RAD_S:.0} rad/s, {} s run-up, {} s timed",
        args.body.describe(),
        args.run_up,
        args.timed
    );
    let mut header = format!("{:<12}", "motion");
    for envelope in &envelopes {
        header += &format!(" | {:>26}", shorten(&envelope.params));
    }
    println!("{header} | real ERS-7 (rUNSWift 2005)");
    let mut periods = format!("{:<12}", "step period");
    for envelope in &envelopes {
        let step_ms = envelope.step_frames * gaitfarm_protocol::walk::MOTOR_FRAME_SECONDS * 1e3;
        periods += &format!(" | {:>26}", format!("T {:.1} ({step_ms:.0} ms)", envelope.step_frames));
    }
    println!("{periods} |");
    println!("{:<12}{}", "", " |   measured (planned) units".repeat(envelopes.len()));
    for (i, first) in envelopes[0].speeds.iter().enumerate() {
        let unit = if first.motion.starts_with("turn") { "rad/s" } else { "mm/s" };
        let mut line = format!("{:<12}", first.motion);
        for envelope in &envelopes {
            let s = &envelope.speeds[i];
            let value = if s.measured.fell { "fell".to_owned() } else { format!("{:.2}", s.speed) };
            line += &format!(" | {value:>10} ({:>7.2}) {unit:<5}", s.planned);
        }
        println!("{line} | {}", real_ers7(&first.motion));
    }
    let mut gaps = format!("{:<12}", "knee gap");
    for envelope in &envelopes {
        gaps += &format!(" | {:>26}", format!("{:.0} mm", envelope.knee_gap_mm()));
    }
    println!("{gaps} | {CLOSEST_REAL_KNEE_GAP_MM:.1} mm (NormalWalk forward)");
    println!(
        "knee gap: the least distance between one side's front and hind knee axes in any of the motions; the knees' housings meet at {KNEE_HOUSINGS_MEET_MM:.0} mm, so a set under the closest real walk's knocks them together harder than any real walk was seen to"
    );
    Ok(())
}

impl Envelope {
    /// The least knee gap over every measured motion.
    pub fn knee_gap_mm(&self) -> f64 {
        self.speeds.iter().map(|s| s.measured.knee_gap_mm).fold(f64::INFINITY, f64::min)
    }
}

fn shorten(name: &str) -> String {
    let tail: String = name.chars().rev().take(26).collect::<Vec<_>>().into_iter().rev().collect();
    tail
}
