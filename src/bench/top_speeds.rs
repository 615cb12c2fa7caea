//! `gaitfarm bench speeds`: a parameter set's top speeds, from ground truth: straight in each of
//! the 8 walk directions and turning on the spot either way. Each is a request no ERS-7 walk
//! reaches (the walking engine limits it to what the set can step), a run-up, then a timed
//! stretch; beside them the real ERS-7's figures (UNSW 2005, shared/reference/ers7.md).

use anyhow::Context;
use gaitfarm_protocol::client_to_robot::RobotConfig;
use gaitfarm_protocol::sensors::wrap_angle;
use gaitfarm_protocol::walk::{MAX_LINEAR_SPEED_MM_S, MAX_TURN_SPEED_RAD_S};
use gaitfarm_protocol::{GaitParams, HeadRequest, WalkRequest};
use gaitfarm_robot_sim::robot::SimRobot;
use gaitfarm_robot_sim::server::default_config;
use gaitfarm_robot_sim::step_limits::steppable;
use gaitfarm_robot_sim::world::SolverSettings;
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
    /// Print the speeds as JSON instead of a table
    #[arg(long)]
    pub json: bool,
}

/// What the body did over the timed stretch, in the body frame at its start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Motion {
    pub forward_mm_s: f64,
    pub left_mm_s: f64,
    pub turn_rad_s: f64,
    pub fell: bool,
}

/// Walks `gait` with a constant request and measures the body's motion from ground truth after
/// `run_up_s`, over `timed_s`.
pub fn measure_motion(
    gait: GaitParams,
    settings: SolverSettings,
    request: WalkRequest,
    run_up_s: f64,
    timed_s: f64,
) -> anyhow::Result<Motion> {
    let config = RobotConfig { gait, ..default_config() };
    let mut robot = SimRobot::new(config, settings).context("the parameter set is out of bounds")?;
    let run_up = (run_up_s * 30.0).round() as usize;
    let timed = (timed_s * 30.0).round().max(1.0) as usize;
    let mut start = None;
    let mut turned = 0.0;
    let mut previous_theta = None;
    for i in 0..run_up + timed {
        let frame = robot.step(request, HeadRequest::default());
        if frame.ground_truth.fallen {
            return Ok(Motion { forward_mm_s: 0.0, left_mm_s: 0.0, turn_rad_s: 0.0, fell: true });
        }
        let pose = frame.ground_truth.planar;
        if i + 1 == run_up.max(1) {
            start = Some((frame.time_s, pose));
        } else if i + 1 > run_up {
            turned += wrap_angle(pose.theta_rad - previous_theta.unwrap_or(pose.theta_rad));
        }
        previous_theta = Some(pose.theta_rad);
        if i + 1 == run_up + timed {
            let (t0, p0) = start.context("no run-up frame")?;
            let seconds = frame.time_s - t0;
            let (s, c) = p0.theta_rad.sin_cos();
            let (dx, dy) = (pose.x_mm - p0.x_mm, pose.y_mm - p0.y_mm);
            return Ok(Motion {
                forward_mm_s: (c * dx + s * dy) / seconds,
                left_mm_s: (-s * dx + c * dy) / seconds,
                turn_rad_s: turned / seconds,
                fell: false,
            });
        }
    }
    anyhow::bail!("the timed stretch did not end")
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
    pub speeds: Vec<TopSpeed>,
}

/// The 8 walk directions (degrees, counter-clockwise from forward) and the two turns.
const DIRECTIONS: [f64; 8] = [0.0, 45.0, 90.0, 135.0, 180.0, -135.0, -90.0, -45.0];

pub fn envelope(name: &str, gait: GaitParams, run_up_s: f64, timed_s: f64) -> anyhow::Result<Envelope> {
    let mut speeds = Vec::new();
    for degrees in DIRECTIONS {
        let (s, c) = degrees.to_radians().sin_cos();
        let request = WalkRequest {
            forward_mm_s: c * MAX_LINEAR_SPEED_MM_S,
            left_mm_s: s * MAX_LINEAR_SPEED_MM_S,
            turn_rad_s: 0.0,
        };
        let measured = measure_motion(gait, SolverSettings::PRODUCTION, request, run_up_s, timed_s)?;
        let planned = steppable(&gait, request);
        speeds.push(TopSpeed {
            motion: format!("{degrees:.0} deg"),
            speed: c * measured.forward_mm_s + s * measured.left_mm_s,
            planned: planned.forward_mm_s.hypot(planned.left_mm_s),
            measured,
        });
    }
    for (motion, sign) in [("turn left", 1.0), ("turn right", -1.0)] {
        let request = WalkRequest { turn_rad_s: sign * MAX_TURN_SPEED_RAD_S, ..WalkRequest::STAND };
        let measured = measure_motion(gait, SolverSettings::PRODUCTION, request, run_up_s, timed_s)?;
        speeds.push(TopSpeed {
            motion: motion.to_owned(),
            speed: sign * measured.turn_rad_s,
            planned: sign * steppable(&gait, request).turn_rad_s,
            measured,
        });
    }
    Ok(Envelope { params: name.to_owned(), speeds })
}

/// The real ERS-7's figures to set beside each motion (UNSW 2005's competition walk).
fn real_ers7(motion: &str) -> &'static str {
    match motion {
        "0 deg" => "about 406 mm/s",
        "180 deg" => "about 290 mm/s",
        "90 deg" | "-90 deg" => "about 200 mm/s",
        "turn left" | "turn right" => "3.70 to 3.86 rad/s",
        _ => "",
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let mut envelopes = Vec::new();
    for source in &args.params {
        let gait = crate::eval::load_params(source)?;
        envelopes.push(envelope(source, gait, args.run_up, args.timed)?);
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&envelopes)?);
        return Ok(());
    }
    println!(
        "top speeds from ground truth: requests of {MAX_LINEAR_SPEED_MM_S:.0} mm/s or {MAX_TURN_SPEED_RAD_S:.0} rad/s, {} s run-up, {} s timed",
        args.run_up, args.timed
    );
    let mut header = format!("{:<12}", "motion");
    for envelope in &envelopes {
        header += &format!(" | {:>26}", shorten(&envelope.params));
    }
    println!("{header} | real ERS-7 (UNSW 2005)");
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
    Ok(())
}

fn shorten(name: &str) -> String {
    let tail: String = name.chars().rev().take(26).collect::<Vec<_>>().into_iter().rev().collect();
    tail
}
