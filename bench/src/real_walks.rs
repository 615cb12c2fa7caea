//! `gaitfarm bench real-walks`: other teams' ERS-7 walks played on the simulated robot the way
//! their engines commanded the real one (`robot-sim/src/real_walks/`), each speed measured from
//! ground truth beside what the real robot walked. The simulated robot is faithful when these
//! agree: neither faster nor slower.

use super::top_speeds::{Motion, measure};
use anyhow::Context;
use gaitfarm_cli::solver_args::SolverArgs;
use gaitfarm_protocol::HeadRequest;
use gaitfarm_robot_sim::ers7::{JOINTS, ServoGains, full_duty_share};
use gaitfarm_robot_sim::real_walks::skelliptical::{self, Skelliptical, StepLengths};
use gaitfarm_robot_sim::real_walks::upenn::{self, UPennWalk, UpdateMotion};
use gaitfarm_robot_sim::robot::default_config;
use gaitfarm_robot_sim::robot::{LegMotion, SimRobot};
use gaitfarm_robot_sim::world::SolverSettings;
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
    /// The leg servos' no-load speed (rad/s) instead of the robot's, to see the fit of
    /// `ers7::LEG_NO_LOAD_SPEED`: repeat for several
    #[arg(long, value_name = "RAD_S")]
    pub no_load_speed: Vec<f64>,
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
    UPenn(upenn::Parameters, UpdateMotion),
}

impl Command {
    fn describe(&self) -> String {
        match self {
            Command::Skelliptical(_, l) => {
                format!("raw {} cm / {} cm / {} deg", l.forward_cm, l.left_cm, l.turn_ccw_deg)
            }
            Command::UPenn(_, m) => format!("{} mm / {} mm / {} rad per update", m.forward_mm, m.left_mm, m.turn_rad),
        }
    }

    /// The walk's engine, and the servo gains its team ran it on.
    fn engine(&self) -> (Box<dyn LegMotion>, ServoGains) {
        match *self {
            Command::Skelliptical(params, lengths) => (Box::new(Skelliptical::new(params, lengths)), ServoGains::Weak),
            Command::UPenn(params, motion) => (Box::new(UPennWalk::new(params, motion)), ServoGains::Standard),
        }
    }
}

const RUNSWIFT_LOGS: &str = "rUNSWift 2005 calibration logs, base/walkBase/data/1000";

/// One of rUNSWift's calibration logs of June 2005 (one robot, "1000"): each raw command (cm,
/// or degrees for the turns) and the speed the real robot walked (cm/s, or deg/s).
struct Log {
    name: &'static str,
    params: skelliptical::Parameters,
    direction: Direction,
    entries: &'static [(f64, f64)],
}

/// The forward log of their racing set ("FF", rawFFForward.dat), and the logs of their
/// all-round PG 22 set in every direction (rawForward, rawBackward, rawLeft, rawRight,
/// rawTurnCCW, rawTurnCW: their calibration in SkellipticalWalk.cc has the same maxima).
#[allow(clippy::approx_constant)] // -3.14 cm/s is a measured speed, not pi
const LOGS: [Log; 7] = [
    Log {
        name: "rUNSWift FF",
        params: skelliptical::FAST_FORWARD,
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
        params: skelliptical::PG22,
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
        params: skelliptical::PG22,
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
        params: skelliptical::PG22,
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
        params: skelliptical::PG22,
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
        params: skelliptical::PG22,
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
        params: skelliptical::PG22,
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
];

impl Log {
    /// Every entry of the log as a walk to play, in the speed units the benchmark reports.
    fn walks(&self) -> impl Iterator<Item = RealWalk> + '_ {
        self.entries.iter().map(|&(raw, real)| {
            let lengths = match self.direction {
                Direction::Forward | Direction::Backward => {
                    StepLengths { forward_cm: raw, left_cm: 0.0, turn_ccw_deg: 0.0 }
                }
                Direction::Left | Direction::Right => StepLengths { forward_cm: 0.0, left_cm: raw, turn_ccw_deg: 0.0 },
                Direction::TurnLeft | Direction::TurnRight => {
                    StepLengths { forward_cm: 0.0, left_cm: 0.0, turn_ccw_deg: raw }
                }
            };
            let real = match self.direction {
                Direction::TurnLeft | Direction::TurnRight => real.abs().to_radians(),
                _ => real.abs() * 10.0,
            };
            RealWalk {
                walk: self.name,
                direction: self.direction,
                command: Command::Skelliptical(self.params, lengths),
                real,
                source: RUNSWIFT_LOGS,
            }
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

/// The fastest walk of every log, and UPenn's.
pub fn walks() -> Vec<RealWalk> {
    LOGS.iter().map(Log::fastest).chain([upenn()]).collect()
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
    pub source: &'static str,
}

/// Plays one real walk and measures it, with the leg servos' no-load speed changed where given.
pub fn play(
    walk: &RealWalk,
    settings: SolverSettings,
    no_load_speed: Option<f64>,
    run_up_s: f64,
    timed_s: f64,
) -> anyhow::Result<Played> {
    let (mut engine, gains) = walk.command.engine();
    let mut servos = gains.servos();
    if let Some(speed) = no_load_speed {
        for servo in &mut servos[..3 * 4] {
            servo.no_load_speed = speed;
        }
    }
    let mut robot = SimRobot::with_servos(default_config(), settings, servos).context("the robot's configuration")?;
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
        source: walk.source,
    })
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let settings = args.solver.settings();
    if let Some(bad) = args.no_load_speed.iter().find(|s| !(s.is_finite() && **s > 0.0 && **s <= 100.0)) {
        anyhow::bail!("--no-load-speed {bad}: give a speed in (0, 100] rad/s");
    }
    if !args.no_load_speed.is_empty() {
        println!("the leg servos' no-load speed against the real walks' ratios (simulated / real), {settings}");
        let walks = walks();
        let names: Vec<String> = walks.iter().map(|w| format!("{} {:?}", w.walk, w.direction)).collect();
        println!("{:>8}  {}", "rad/s", names.join(" | "));
        for &speed in &args.no_load_speed {
            let ratios = walks
                .iter()
                .map(|walk| play(walk, settings, Some(speed), args.run_up, args.timed).map(|p| p.ratio))
                .collect::<anyhow::Result<Vec<_>>>()?;
            println!("{speed:>8.1}  {}", ratios.iter().map(|r| format!("{r:.2}")).collect::<Vec<_>>().join(" | "));
        }
        return Ok(());
    }
    let play_all = |walks: &[RealWalk]| -> anyhow::Result<Vec<Played>> {
        walks.iter().map(|walk| play(walk, settings, None, args.run_up, args.timed)).collect()
    };
    if args.curves {
        let curves = LOGS
            .iter()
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
        return Ok(());
    }
    let played = play_all(&walks())?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&played)?);
        return Ok(());
    }
    println!(
        "real ERS-7 walks on the simulated robot ({settings}): {} s run-up, {} s timed, from ground truth",
        args.run_up, args.timed
    );
    println!(
        "{:<14} {:<10} {:<34} {:>10} {:>10} {:>6} {:<5} {:>9}",
        "walk", "direction", "command", "simulated", "real", "ratio", "unit", "full duty"
    );
    for p in &played {
        let simulated = if p.fell { "fell".to_owned() } else { format!("{:.2}", p.simulated) };
        println!(
            "{:<14} {:<10} {:<34} {:>10} {:>10.2} {:>6.2} {:<5} {:>7.0} %",
            p.walk,
            format!("{:?}", p.direction),
            p.command,
            simulated,
            p.real,
            p.ratio,
            p.direction.unit(),
            100.0 * p.servo_saturation
        );
    }
    println!("full duty: the share of the {JOINTS} joints' motor frames in which a servo was at full duty");
    println!("real figures: the fastest entry of each of the {RUNSWIFT_LOGS}; UPenn's design speed");
    Ok(())
}

/// From the benchmark's units to the curves' (degrees for turns).
fn scale(direction: Direction) -> f64 {
    if matches!(direction, Direction::TurnLeft | Direction::TurnRight) { 180.0 / std::f64::consts::PI } else { 1.0 }
}
