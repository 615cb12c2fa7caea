//! The step-period sweep: the one check of quick steps a real robot gives. rUNSWift learned
//! their racing walk on real ERS-7s with the half-step period free from PG 5 to 50 (80 to
//! 800 ms a step) and the learner settled at PG 22.5 on one robot and 21.8 on another: shorter
//! steps did not pay there. `bench real-walks --period-sweep` plays that walk at every PG
//! with everything else as learned, so the simulated robot can be seen to agree (or not);
//! `bench speeds --period-sweep` does the same for a parameter set of the paper's engine,
//! beside the fastest real ERS-7 figures that no set may beat by more than a quarter.

use super::body_args::BodyArgs;
use super::real_walks::{Command, Direction, Played, RealWalk, play};
use super::top_speeds::robot_with;
use gaitfarm_protocol::walk::{MAX_LINEAR_SPEED_MM_S, MOTOR_FRAME_SECONDS};
use gaitfarm_protocol::{GaitParams, WalkRequest};
use gaitfarm_robot_sim::motion::{ALLOWANCE, REAL_TOPS, top_speeds};
use gaitfarm_robot_sim::real_walks::skelliptical::{self, StepLengths};
use gaitfarm_robot_sim::step_limits::steppable;
use gaitfarm_robot_sim::world::SolverSettings;
use rayon::prelude::*;
use serde::Serialize;

/// The PGs the racing walk is played at (rUNSWift's engine rounds its PG to whole frames).
pub const PGS: std::ops::RangeInclusive<u32> = 8..=40;
/// Where rUNSWift's learner settled on two real robots (`SkellipticalWalkWT_Fast_Forward.prm`
/// and `SkellipticalWalkWTBest20050629_new_dog.prm`).
pub const LEARNED_PGS: [f64; 2] = [22.5, 21.8];
/// The racing walk's learned forward command (raw cm), which its log's fastest entry plays.
const FF_TOP_COMMAND_CM: f64 = 8.2;

/// The step periods (motor frames) a parameter set is swept over: the gene's whole range.
pub const STEP_FRAMES: [f64; 22] = [
    10.0, 12.0, 14.0, 16.0, 18.0, 20.0, 22.0, 25.0, 28.0, 32.0, 36.0, 40.0, 44.0, 50.0, 56.0, 64.0, 72.0, 80.0, 90.0,
    100.0, 112.0, 125.0,
];

/// One PG of the racing walk.
#[derive(Debug, Clone, Serialize)]
pub struct WalkPoint {
    pub pg: u32,
    pub step_ms: f64,
    pub played: Played,
}

/// rUNSWift's racing walk at every PG of [`PGS`], its body changed as `body` says (the PGs side
/// by side on the cores).
pub fn racing_walk(
    settings: SolverSettings,
    body: &BodyArgs,
    run_up_s: f64,
    timed_s: f64,
) -> anyhow::Result<Vec<WalkPoint>> {
    PGS.into_par_iter()
        .map(|pg| {
            let params = skelliptical::Parameters { half_step_frames: pg as f64, ..skelliptical::FAST_FORWARD };
            let walk = RealWalk {
                walk: "rUNSWift FF",
                direction: Direction::Forward,
                command: Command::Skelliptical(
                    params,
                    StepLengths { forward_cm: FF_TOP_COMMAND_CM, left_cm: 0.0, turn_ccw_deg: 0.0 },
                ),
                real: f64::NAN,
                source: "no real figure at other PGs; the learner's choice is the check",
            };
            let played = play(&walk, settings, body, run_up_s, timed_s)?;
            Ok(WalkPoint { pg, step_ms: 2.0 * pg as f64 * MOTOR_FRAME_SECONDS * 1e3, played })
        })
        .collect()
}

/// The PG at which the racing walk went fastest.
pub fn fastest(points: &[WalkPoint]) -> Option<&WalkPoint> {
    points.iter().filter(|p| !p.played.fell).max_by(|a, b| a.played.simulated.total_cmp(&b.played.simulated))
}

pub fn print_racing_walk(points: &[WalkPoint], settings: SolverSettings) {
    println!(
        "rUNSWift's racing walk (FF, raw {FF_TOP_COMMAND_CM} cm forward, weak gains) at every PG, everything else as learned ({settings})"
    );
    println!("{:>4} {:>9} {:>12} {:>10}", "PG", "step ms", "forward mm/s", "full duty");
    let best = fastest(points).map(|p| p.pg);
    for p in points {
        let speed = if p.played.fell { "fell".to_owned() } else { format!("{:.0}", p.played.simulated) };
        let mark = if Some(p.pg) == best { "  <- fastest" } else { "" };
        println!("{:>4} {:>9.0} {:>12} {:>8.0} %{mark}", p.pg, p.step_ms, speed, 100.0 * p.played.servo_saturation);
    }
    println!(
        "rUNSWift's learner, PG free from 5 to 50 on real ERS-7s, settled at PG {} and {}; the real FF walk at PG 22: 410 mm/s",
        LEARNED_PGS[0], LEARNED_PGS[1]
    );
}

/// One step period of a parameter set: its top speeds in four motions.
#[derive(Debug, Clone, Serialize)]
pub struct GaitPoint {
    pub step_frames: f64,
    pub step_ms: f64,
    pub forward_mm_s: Option<f64>,
    pub backward_mm_s: Option<f64>,
    pub left_mm_s: Option<f64>,
    pub turn_rad_s: Option<f64>,
    /// What the walking engine planned forward for the request.
    pub planned_forward_mm_s: f64,
    /// Which of the four beat the real figures by more than [`ALLOWANCE`].
    pub beyond_real: Vec<&'static str>,
}

/// `gait` at every step period of [`STEP_FRAMES`] (and its own), everything else as it is,
/// under `settings` (the periods side by side on the cores).
pub fn parameter_set(
    gait: GaitParams,
    settings: SolverSettings,
    body: &BodyArgs,
    run_up_s: f64,
    timed_s: f64,
) -> anyhow::Result<Vec<GaitPoint>> {
    let mut periods = STEP_FRAMES.to_vec();
    if !periods.contains(&gait.step_frames) {
        periods.push(gait.step_frames);
        periods.sort_by(f64::total_cmp);
    }
    periods
        .into_par_iter()
        .map(|step_frames| {
            let gait = GaitParams { step_frames, ..gait };
            let speeds = top_speeds(|| robot_with(gait, settings, body), run_up_s, timed_s)?;
            let straight_ahead = WalkRequest { forward_mm_s: MAX_LINEAR_SPEED_MM_S, ..WalkRequest::STAND };
            Ok(GaitPoint {
                step_frames,
                step_ms: step_frames * MOTOR_FRAME_SECONDS * 1e3,
                forward_mm_s: speeds.forward_mm_s,
                backward_mm_s: speeds.backward_mm_s,
                left_mm_s: speeds.left_mm_s,
                turn_rad_s: speeds.turn_rad_s,
                planned_forward_mm_s: steppable(&gait, straight_ahead).forward_mm_s,
                beyond_real: speeds.beyond_real(),
            })
        })
        .collect()
}

pub fn print_parameter_set(name: &str, own_step_frames: f64, points: &[GaitPoint]) {
    println!("{name} at every step period, everything else as it is (ground truth; fell: the body fell)");
    println!(
        "{:>6} {:>8} {:>8} {:>9} {:>9} {:>8} {:>8}  beyond the real ERS-7 by more than {:.0} %",
        "T",
        "step ms",
        "forward",
        "backward",
        "sideways",
        "turning",
        "planned",
        100.0 * (ALLOWANCE - 1.0)
    );
    let show = |v: Option<f64>, digits: usize| v.map_or_else(|| "fell".to_owned(), |v| format!("{v:.digits$}"));
    for p in points {
        let own = if p.step_frames == own_step_frames { " (its own)" } else { "" };
        println!(
            "{:>6} {:>8.0} {:>8} {:>9} {:>9} {:>8} {:>8.0}  {}{own}",
            p.step_frames,
            p.step_ms,
            show(p.forward_mm_s, 0),
            show(p.backward_mm_s, 0),
            show(p.left_mm_s, 0),
            show(p.turn_rad_s, 2),
            p.planned_forward_mm_s,
            p.beyond_real.join(", ")
        );
    }
    let t = REAL_TOPS;
    println!(
        "fastest real ERS-7s: {:.0} mm/s forward, {:.0} backward, {:.0} sideways, {:.2} rad/s turning; with {:.0} % more: {:.0}, {:.0}, {:.0}, {:.2}",
        t.forward_mm_s,
        t.backward_mm_s,
        t.sideways_mm_s,
        t.turn_rad_s,
        100.0 * (ALLOWANCE - 1.0),
        ALLOWANCE * t.forward_mm_s,
        ALLOWANCE * t.backward_mm_s,
        ALLOWANCE * t.sideways_mm_s,
        ALLOWANCE * t.turn_rad_s
    );
}

/// `gaitfarm bench real-walks --period-sweep`.
pub fn run_racing_walk(args: super::real_walks::Args) -> anyhow::Result<()> {
    let settings = args.solver.settings();
    args.body.validate()?;
    let points = racing_walk(settings, &args.body, args.run_up, args.timed)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&points)?);
    } else {
        println!("{}", args.body.describe());
        print_racing_walk(&points, settings);
    }
    Ok(())
}

/// `gaitfarm bench speeds --period-sweep`.
pub fn run_parameter_sets(args: super::top_speeds::Args) -> anyhow::Result<()> {
    args.body.validate()?;
    let settings = args.solver.settings();
    let mut sweeps = Vec::new();
    for source in &args.params {
        let gait = gaitfarm_cli::input_file::load_params(source)?;
        let points = parameter_set(gait, settings, &args.body, args.run_up, args.timed)?;
        if !args.json {
            println!("{}; {settings}", args.body.describe());
            print_parameter_set(source, gait.step_frames, &points);
        }
        sweeps.push(serde_json::json!({ "params": source, "own_step_frames": gait.step_frames, "periods": points }));
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&sweeps)?);
    }
    Ok(())
}
