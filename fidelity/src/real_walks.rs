//! `gaitfarm bench real-walks`: other teams' ERS-7 walks played on the simulated robot the way
//! their engines commanded the real one (`robot-sim/src/real_walks/`), each speed measured from
//! ground truth beside what the real robot walked. The simulated robot is faithful when these
//! agree: neither faster nor slower.

use super::body_args::BodyArgs;
use super::top_speeds::{Motion, measure};
use anyhow::Context;
use gaitfarm_cli::solver_args::SolverArgs;
use gaitfarm_protocol::HeadRequest;
use gaitfarm_protocol::client_to_robot::RobotConfig;
use gaitfarm_robot_sim::ers7::{CommandPipeline, Drive, JOINTS, ServoGains, full_duty_share};
use gaitfarm_robot_sim::motion::KNEE_HOUSINGS_MEET_MM;
use gaitfarm_robot_sim::real_walks::cmpack::{self, CmpackWalk, Velocity};
use gaitfarm_robot_sim::real_walks::normal_walk::{self, NormalWalk, Stroke};
use gaitfarm_robot_sim::real_walks::skelliptical::{self, Skelliptical, StepLengths};
use gaitfarm_robot_sim::real_walks::upenn::{self, UPennWalk, UpdateMotion};
use gaitfarm_robot_sim::robot::default_config;
use gaitfarm_robot_sim::robot::{LegMotion, SimRobot};
use gaitfarm_robot_sim::world::SolverSettings;
use rayon::prelude::*;
use serde::Serialize;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Simulated seconds of run-up before the timed stretch
    #[arg(long, default_value_t = 2.0)]
    pub run_up: f64,
    /// Simulated seconds of the timed stretch
    #[arg(long, default_value_t = 4.0)]
    pub timed: f64,
    /// Play every entry of rUNSWift's logs, not only the fastest of each
    #[arg(long)]
    pub curves: bool,
    /// Play rUNSWift's racing walk (FF) at every PG from 8 to 40 at its top command,
    /// everything else as learned, beside the PG their learner chose on real robots
    #[arg(long, conflicts_with = "curves")]
    pub period_sweep: bool,
    /// The robot's body, changed (to see the fit of the servo constants no source gives, and
    /// the ranges of robust evaluation)
    #[command(flatten)]
    pub body: BodyArgs,
    /// The physics settings
    #[command(flatten)]
    pub solver: SolverArgs,
    /// Print the speeds as JSON instead of a table
    #[arg(long)]
    pub json: bool,
}

/// Which way a walk is measured.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    Forward,
    Backward,
    Left,
    Right,
    TurnLeft,
    TurnRight,
}

impl Direction {
    /// The measured motion's speed this way (mm/s, or rad/s for the turns).
    fn speed(self, motion: &Motion) -> f64 {
        match self {
            Direction::Forward => motion.forward_mm_s,
            Direction::Backward => -motion.forward_mm_s,
            Direction::Left => motion.left_mm_s,
            Direction::Right => -motion.left_mm_s,
            Direction::TurnLeft => motion.turn_rad_s,
            Direction::TurnRight => -motion.turn_rad_s,
        }
    }

    fn unit(self) -> &'static str {
        if matches!(self, Direction::TurnLeft | Direction::TurnRight) { "rad/s" } else { "mm/s" }
    }
}

/// One real walk in one direction: how it is commanded and what the real robot did.
#[derive(Debug, Clone, Copy)]
pub struct RealWalk {
    pub walk: &'static str,
    pub direction: Direction,
    pub command: Command,
    /// The real robot's speed (mm/s or rad/s) and where the figure comes from.
    pub real: f64,
    pub source: &'static str,
}

#[derive(Debug, Clone, Copy)]
pub enum Command {
    Skelliptical(skelliptical::Parameters, StepLengths),
    Normal(normal_walk::Parameters, Stroke),
    UPenn(upenn::Parameters, UpdateMotion),
    /// (By reference: its calibration matrices make it ten times any other command.)
    Cmpack(&'static cmpack::Parameters, Velocity),
}

impl Command {
    fn describe(&self) -> String {
        match self {
            Command::Skelliptical(p, l) => {
                format!("PG {} raw {} cm / {} cm / {} deg", p.half_step_frames, l.forward_cm, l.left_cm, l.turn_ccw_deg)
            }
            Command::Normal(p, s) => {
                format!("PG {} raw {} / {} / {} mm", p.pg, s.forward_mm, s.left_mm, s.turn_mm)
            }
            Command::UPenn(_, m) => format!("{} mm / {} mm / {} rad per update", m.forward_mm, m.left_mm, m.turn_rad),
            Command::Cmpack(_, v) => {
                format!("asked {} mm/s / {} mm/s / {} rad/s", v.forward_mm_s, v.left_mm_s, v.turn_rad_s)
            }
        }
    }

    /// The walk's engine, and the servo gains and OPEN-R buffers its team ran it on (UPenn's
    /// walk as Tekkotsu, which carries it, buffers).
    fn engine(&self) -> (Box<dyn LegMotion>, Drive) {
        match *self {
            Command::Skelliptical(params, lengths) => (
                Box::new(Skelliptical::new(params, lengths)),
                Drive::new(ServoGains::Weak, CommandPipeline::RUNSWIFT_2005),
            ),
            Command::Normal(params, stroke) => (
                Box::new(NormalWalk::new(params, stroke)),
                Drive::new(ServoGains::Weak, CommandPipeline::RUNSWIFT_2005),
            ),
            Command::UPenn(params, motion) => {
                (Box::new(UPennWalk::new(params, motion)), Drive::new(ServoGains::Standard, CommandPipeline::TEKKOTSU))
            }
            Command::Cmpack(params, request) => (
                Box::new(CmpackWalk::new(*params, request)),
                Drive::new(ServoGains::Standard, CommandPipeline::TEKKOTSU),
            ),
        }
    }
}

const RUNSWIFT_LOGS: &str = "rUNSWift 2005 calibration logs, base/walkBase/data/1000";
const NORMAL_WALK_LOGS: &str = "rUNSWift 2005 NormalWalk logs, base/walkBase/data/4d35";

/// Which engine a log's raw commands were given to.
#[derive(Debug, Clone, Copy)]
enum Engine {
    /// The skelliptical walk: raw commands in cm, or degrees for the turns.
    Skelliptical(skelliptical::Parameters),
    /// NormalWalk: raw commands are half strokes in mm.
    Normal(normal_walk::Parameters),
}

/// One of rUNSWift's calibration logs: each raw command and the speed the real robot walked
/// (cm/s, or deg/s).
struct Log {
    name: &'static str,
    engine: Engine,
    direction: Direction,
    entries: &'static [(f64, f64)],
    source: &'static str,
}

/// The forward log of their racing set ("FF", rawFFForward.dat), and the logs of their
/// all-round PG 22 set in every direction (rawForward, rawBackward, rawLeft, rawRight,
/// rawTurnCCW, rawTurnCW: their calibration in SkellipticalWalk.cc has the same maxima), all on
/// robot "1000" in June 2005; then NormalWalk's logs on robot "4d35" in May 2005, at PG 40 (each
/// entry's actual step over the 640 ms it took).
#[allow(clippy::approx_constant)] // -3.14 cm/s is a measured speed, not pi
const LOGS: [Log; 12] = [
    Log {
        name: "rUNSWift FF",
        engine: Engine::Skelliptical(skelliptical::FAST_FORWARD),
        source: RUNSWIFT_LOGS,
        direction: Direction::Forward,
        entries: &[
            (8.2, 41.01),
            (8.0, 39.73),
            (7.0, 39.19),
            (6.0, 36.54),
            (5.0, 32.32),
            (4.0, 25.25),
            (3.0, 18.12),
            (2.0, 12.28),
            (1.0, 4.36),
        ],
    },
    Log {
        name: "rUNSWift PG22",
        engine: Engine::Skelliptical(skelliptical::PG22),
        source: RUNSWIFT_LOGS,
        direction: Direction::Forward,
        entries: &[
            (5.0, 31.18),
            (4.5, 29.43),
            (4.0, 25.3),
            (3.5, 20.91),
            (3.0, 16.56),
            (2.5, 14.87),
            (2.0, 10.01),
            (1.5, 7.36),
            (1.0, 4.25),
        ],
    },
    Log {
        name: "rUNSWift PG22",
        engine: Engine::Skelliptical(skelliptical::PG22),
        source: RUNSWIFT_LOGS,
        direction: Direction::Backward,
        entries: &[
            (-4.5, -20.58),
            (-4.0, -19.16),
            (-3.5, -16.28),
            (-3.0, -13.48),
            (-2.5, -10.58),
            (-2.0, -7.94),
            (-1.5, -5.53),
            (-1.0, -3.14),
        ],
    },
    Log {
        name: "rUNSWift PG22",
        engine: Engine::Skelliptical(skelliptical::PG22),
        source: RUNSWIFT_LOGS,
        direction: Direction::Left,
        entries: &[
            (8.0, 24.62),
            (7.0, 24.19),
            (6.0, 22.61),
            (5.0, 19.98),
            (4.0, 18.10),
            (3.0, 15.29),
            (2.0, 9.86),
            (1.0, 5.88),
        ],
    },
    Log {
        name: "rUNSWift PG22",
        engine: Engine::Skelliptical(skelliptical::PG22),
        source: RUNSWIFT_LOGS,
        direction: Direction::Right,
        entries: &[
            (-8.0, -23.26),
            (-7.0, -23.13),
            (-6.0, -22.66),
            (-5.0, -20.91),
            (-4.0, -18.88),
            (-3.0, -15.22),
            (-2.0, -9.17),
            (-1.0, -3.88),
        ],
    },
    Log {
        name: "rUNSWift PG22",
        engine: Engine::Skelliptical(skelliptical::PG22),
        source: RUNSWIFT_LOGS,
        direction: Direction::TurnLeft,
        entries: &[
            (60.0, 184.325),
            (55.0, 194.88),
            (50.0, 181.708),
            (45.0, 182.56),
            (40.0, 174.77),
            (35.0, 160.66),
            (30.0, 145.89),
            (25.0, 126.68),
            (20.0, 101.27),
            (15.0, 70.80),
            (10.0, 38.89),
            (5.0, 10.74),
        ],
    },
    Log {
        name: "rUNSWift PG22",
        engine: Engine::Skelliptical(skelliptical::PG22),
        source: RUNSWIFT_LOGS,
        direction: Direction::TurnRight,
        entries: &[
            (-60.0, -180.39),
            (-55.0, -186.56),
            (-50.0, -182.332),
            (-45.0, -183.34),
            (-40.0, -159.384),
            (-35.0, -152.201),
            (-30.0, -140.98),
            (-25.0, -121.26),
            (-20.0, -94.71),
            (-15.0, -64.88),
            (-10.0, -35.72),
            (-5.0, -10.25),
        ],
    },
    Log {
        name: "rUNSWift Normal",
        engine: Engine::Normal(normal_walk::NORMAL),
        source: NORMAL_WALK_LOGS,
        direction: Direction::Forward,
        entries: &[
            (50.0, 30.70),
            (45.0, 30.41),
            (40.0, 28.10),
            (35.0, 24.49),
            (30.0, 21.80),
            (25.0, 18.19),
            (20.0, 14.07),
            (15.0, 10.41),
            (10.0, 6.54),
            (5.0, 3.03),
        ],
    },
    Log {
        name: "rUNSWift Normal",
        engine: Engine::Normal(normal_walk::NORMAL),
        source: NORMAL_WALK_LOGS,
        direction: Direction::Left,
        entries: &[
            (35.0, 17.76),
            (30.0, 16.63),
            (25.0, 15.13),
            (20.0, 13.19),
            (15.0, 10.58),
            (10.0, 7.12),
            (5.0, 3.16),
        ],
    },
    Log {
        name: "rUNSWift Normal",
        engine: Engine::Normal(normal_walk::NORMAL),
        source: NORMAL_WALK_LOGS,
        direction: Direction::Right,
        entries: &[
            (-35.0, -17.82),
            (-30.0, -17.35),
            (-25.0, -16.99),
            (-20.0, -14.42),
            (-15.0, -10.94),
            (-10.0, -7.67),
            (-5.0, -3.98),
        ],
    },
    Log {
        name: "rUNSWift Normal",
        engine: Engine::Normal(normal_walk::NORMAL),
        source: NORMAL_WALK_LOGS,
        direction: Direction::TurnLeft,
        entries: &[
            (35.0, 129.26),
            (30.0, 116.61),
            (25.0, 99.99),
            (20.0, 79.83),
            (15.0, 60.48),
            (10.0, 36.80),
            (5.0, 12.35),
        ],
    },
    Log {
        name: "rUNSWift Normal",
        engine: Engine::Normal(normal_walk::NORMAL),
        source: NORMAL_WALK_LOGS,
        direction: Direction::TurnRight,
        entries: &[
            (-35.0, -120.09),
            (-30.0, -110.65),
            (-25.0, -94.96),
            (-20.0, -74.98),
            (-15.0, -56.43),
            (-10.0, -35.90),
            (-5.0, -13.60),
        ],
    },
];

impl Log {
    /// Every entry of the log as a walk to play, in the speed units the benchmark reports.
    fn walks(&self) -> impl Iterator<Item = RealWalk> + '_ {
        self.entries.iter().map(|&(raw, real)| {
            let (forward, left, turn) = match self.direction {
                Direction::Forward | Direction::Backward => (raw, 0.0, 0.0),
                Direction::Left | Direction::Right => (0.0, raw, 0.0),
                Direction::TurnLeft | Direction::TurnRight => (0.0, 0.0, raw),
            };
            let command = match self.engine {
                Engine::Skelliptical(params) => Command::Skelliptical(
                    params,
                    StepLengths { forward_cm: forward, left_cm: left, turn_ccw_deg: turn },
                ),
                Engine::Normal(params) => {
                    Command::Normal(params, Stroke { forward_mm: forward, left_mm: left, turn_mm: turn })
                }
            };
            let real = match self.direction {
                Direction::TurnLeft | Direction::TurnRight => real.abs().to_radians(),
                _ => real.abs() * 10.0,
            };
            RealWalk { walk: self.name, direction: self.direction, command, real, source: self.source }
        })
    }

    /// The entry of the fastest walk the robot did.
    fn fastest(&self) -> RealWalk {
        self.walks().max_by(|a, b| a.real.total_cmp(&b.real)).unwrap_or_else(|| unreachable!("a log has entries"))
    }
}

/// UPenn's walk at its largest step, beside its design speed.
fn upenn() -> RealWalk {
    RealWalk {
        walk: "UPenn 2004",
        direction: Direction::Forward,
        command: Command::UPenn(upenn::PAULS_WALK, UpdateMotion { forward_mm: 13.0, left_mm: 0.0, turn_rad: 0.0 }),
        real: 390.0,
        source: "its design speed (Tekkotsu's UPennWalkMC.cc); no measurement published",
    }
}

/// rUNSWift's grab-dribble walk at its calibrated top step, the quickest step of any real
/// walk found: raw 9.27 cm is what their calibration (`SkellipticalWalk.cc`, PG 18) gives
/// its largest step, 9.57 cm a 288 ms step.
fn grab_dribble() -> RealWalk {
    RealWalk {
        walk: "rUNSWift GD",
        direction: Direction::Forward,
        command: Command::Skelliptical(
            skelliptical::GRAB_DRIBBLE,
            StepLengths { forward_cm: 9.27, left_cm: 0.0, turn_ccw_deg: 0.0 },
        ),
        real: 95.7 / 0.288,
        source: "rUNSWift 2005's calibrated top step, robot/PyCode/Action.py (no log; the ball it held is left out)",
    }
}

/// Tekkotsu's default walk asked for its calibrated top speed in every direction: the speeds
/// its calibration was measured to on a real robot.
fn tekkotsu() -> impl Iterator<Item = RealWalk> {
    let params: &'static cmpack::Parameters = &cmpack::DEFAULT_WALK;
    let [forward, backward, sideways, turning] = params.calibrated_top;
    [
        (Direction::Forward, forward, 0.0, 0.0, forward),
        (Direction::Backward, -backward, 0.0, 0.0, backward),
        (Direction::Left, 0.0, sideways, 0.0, sideways),
        (Direction::Right, 0.0, -sideways, 0.0, sideways),
        (Direction::TurnLeft, 0.0, 0.0, turning, turning),
        (Direction::TurnRight, 0.0, 0.0, -turning, turning),
    ]
    .into_iter()
    .map(move |(direction, forward_mm_s, left_mm_s, turn_rad_s, real)| RealWalk {
        walk: "Tekkotsu WalkMC",
        direction,
        command: Command::Cmpack(params, Velocity { forward_mm_s, left_mm_s, turn_rad_s }),
        real,
        source: "Tekkotsu's calibration of its default walk (project/ms/data/motion/aibo/walk.prm, its top speeds)",
    })
}

/// The fastest walk of every log, the grab-dribble walk's top step, UPenn's, and Tekkotsu's
/// default walk at its calibrated top speeds.
pub fn walks() -> Vec<RealWalk> {
    LOGS.iter().map(Log::fastest).chain([grab_dribble(), upenn()]).chain(tekkotsu()).collect()
}

#[derive(Debug, Clone, Serialize)]
pub struct Played {
    pub walk: &'static str,
    pub direction: Direction,
    pub command: String,
    pub simulated: f64,
    pub real: f64,
    pub ratio: f64,
    pub fell: bool,
    /// Share of the joints' motor frames, run-up and timed span together, in which a servo was
    /// at full duty (`SensorFrame::speed_clamps`).
    pub servo_saturation: f64,
    /// The least distance between one side's knee axes (`Motion::knee_gap_mm`).
    pub knee_gap_mm: f64,
    pub source: &'static str,
}

/// Plays one real walk and measures it, with the robot's body changed as `body` says.
pub fn play(
    walk: &RealWalk,
    settings: SolverSettings,
    body: &BodyArgs,
    run_up_s: f64,
    timed_s: f64,
) -> anyhow::Result<Played> {
    let (mut engine, drive) = walk.command.engine();
    let drive = body.apply(drive);
    let config = RobotConfig { body: body.body(), ..default_config() };
    let mut robot = SimRobot::with_drive(config, settings, drive).context("the robot's configuration")?;
    let mut last = (0, 0.0);
    let step = |robot: &mut SimRobot| {
        let frame = robot.step_with(engine.as_mut(), HeadRequest::default());
        last = (frame.speed_clamps, frame.time_s);
        frame
    };
    let motion = measure(&mut robot, step, run_up_s, timed_s)?;
    let servo_saturation = full_duty_share(last.0, last.1);
    let simulated = walk.direction.speed(&motion);
    Ok(Played {
        walk: walk.walk,
        direction: walk.direction,
        command: walk.command.describe(),
        simulated,
        real: walk.real,
        ratio: simulated / walk.real,
        fell: motion.fell,
        servo_saturation,
        knee_gap_mm: motion.knee_gap_mm,
        source: walk.source,
    })
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let settings = args.solver.settings();
    args.body.validate()?;
    debug_assert!(!args.period_sweep, "lib.rs hands --period-sweep to period_sweep");
    let play_all = |walks: &[RealWalk]| -> anyhow::Result<Vec<Played>> {
        walks.par_iter().map(|walk| play(walk, settings, &args.body, args.run_up, args.timed)).collect()
    };
    if args.curves {
        let curves = LOGS
            .par_iter()
            .map(|log| Ok((log, play_all(&log.walks().collect::<Vec<_>>())?)))
            .collect::<anyhow::Result<Vec<_>>>()?;
        if args.json {
            println!("{}", serde_json::to_string_pretty(&curves.iter().flat_map(|(_, p)| p).collect::<Vec<_>>())?);
            return Ok(());
        }
        println!("every entry of rUNSWift's logs on the simulated robot ({settings}): simulated / real");
        for (log, played) in &curves {
            let line: Vec<String> = log
                .entries
                .iter()
                .zip(played)
                .map(|((raw, _), p)| {
                    let simulated =
                        if p.fell { "fell".to_owned() } else { format!("{:.0}", p.simulated * scale(p.direction)) };
                    format!("{raw}: {simulated}/{:.0}", p.real * scale(p.direction))
                })
                .collect();
            println!(
                "{} {:?} ({}): {}",
                log.name,
                log.direction,
                if matches!(log.direction, Direction::TurnLeft | Direction::TurnRight) { "deg/s" } else { "mm/s" },
                line.join(", ")
            );
        }
        let (error, entries) = curve_error(curves.iter().map(|(_, played)| played.as_slice()));
        println!(
            "the curves' error: the root mean square of ln(simulated / real) over the {entries} entries at {:.0} % or more of their log's fastest, {error:.3} (a factor of {:.2})",
            100.0 * CURVE_ERROR_FLOOR,
            error.exp()
        );
        return Ok(());
    }
    let played = play_all(&walks())?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&played)?);
        return Ok(());
    }
    println!(
        "real ERS-7 walks on the simulated robot ({settings}), {}: {} s run-up, {} s timed, from ground truth",
        args.body.describe(),
        args.run_up,
        args.timed
    );
    println!(
        "{:<16} {:<10} {:<34} {:>10} {:>10} {:>6} {:<5} {:>9} {:>8}",
        "walk", "direction", "command", "simulated", "real", "ratio", "unit", "full duty", "knee gap"
    );
    for p in &played {
        let simulated = if p.fell { "fell".to_owned() } else { format!("{:.2}", p.simulated) };
        println!(
            "{:<16} {:<10} {:<34} {:>10} {:>10.2} {:>6.2} {:<5} {:>7.0} % {:>5.0} mm",
            p.walk,
            format!("{:?}", p.direction),
            p.command,
            simulated,
            p.real,
            p.ratio,
            p.direction.unit(),
            100.0 * p.servo_saturation,
            p.knee_gap_mm
        );
    }
    println!("full duty: the share of the {JOINTS} joints' motor frames in which a servo was at full duty");
    println!(
        "knee gap: the least distance between one side's front and hind knee axes (their housings meet at {KNEE_HOUSINGS_MEET_MM:.0} mm)"
    );
    println!(
        "real figures: the fastest entry of each of the {RUNSWIFT_LOGS} and the {NORMAL_WALK_LOGS}; the grab-dribble walk's calibrated top step; UPenn's design speed; Tekkotsu's calibration of its default walk"
    );
    Ok(())
}

/// The entries of a log slower than this share of its fastest are left out of the curves'
/// error: at a walk's slowest commands a few mm/s make a large ratio.
const CURVE_ERROR_FLOOR: f64 = 0.3;

/// How far the simulated curves are from the logs as one figure, whatever the servo
/// constants are: the root mean square of ln(simulated / real) over each log's entries at
/// [`CURVE_ERROR_FLOOR`] or more of its fastest (a fallen walk counts as the floor's ratio),
/// and how many entries that is.
fn curve_error<'a>(curves: impl Iterator<Item = &'a [Played]>) -> (f64, usize) {
    let mut squares = Vec::new();
    for played in curves {
        let fastest = played.iter().map(|p| p.real).fold(0.0, f64::max);
        for p in played.iter().filter(|p| p.real >= CURVE_ERROR_FLOOR * fastest) {
            let ratio = if p.fell { CURVE_ERROR_FLOOR } else { p.ratio.max(CURVE_ERROR_FLOOR) };
            squares.push(ratio.ln().powi(2));
        }
    }
    let error = (squares.iter().sum::<f64>() / squares.len().max(1) as f64).sqrt();
    (error, squares.len())
}

/// From the benchmark's units to the curves' (degrees for turns).
fn scale(direction: Direction) -> f64 {
    if matches!(direction, Direction::TurnLeft | Direction::TurnRight) { 180.0 / std::f64::consts::PI } else { 1.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn played(simulated: f64, real: f64) -> Played {
        Played {
            walk: "test",
            direction: Direction::Forward,
            command: String::new(),
            simulated,
            real,
            ratio: simulated / real,
            fell: false,
            servo_saturation: 0.0,
            knee_gap_mm: 100.0,
            source: "",
        }
    }

    #[test]
    fn the_curves_error_counts_each_logs_faster_entries_and_a_fall_as_far_off() {
        // The slowest entry (under 30 % of the fastest) is left out, however far off it is.
        let log = [played(400.0, 400.0), played(400.0, 200.0), played(100.0, 10.0)];
        let (error, entries) = curve_error([&log[..]].into_iter());
        assert_eq!(entries, 2);
        assert!((error - (2f64.ln().powi(2) / 2.0).sqrt()).abs() < 1e-12, "{error}");
        let fallen = [Played { fell: true, ..played(0.0, 100.0) }];
        let (error, entries) = curve_error([&fallen[..]].into_iter());
        assert_eq!(entries, 1);
        assert!((error - CURVE_ERROR_FLOOR.ln().abs()).abs() < 1e-12);
    }
}
