//! The same robot's physics in rapier3d (gaitfarm's) and in MuJoCo, timed in one command: the
//! ERS-7's body as gaitfarm builds it (torso, 4 legs of 3 servo joints, neck and head, paw
//! balls on a floor), written out as MJCF from `robot/src/ers7.rs`, both driven by the same
//! joint targets every 8 ms motor frame with the same time step (MuJoCo steps as often as
//! rapier's solver substeps). Physics only: no camera, no walking engine. Needs Python with
//! `pip install mujoco`; not part of CI.

use super::cpu_time::thread_cpu_time;
use anyhow::{Context, bail};
use gaitfarm_cli::solver_args::SolverArgs;
use gaitfarm_protocol::body::BodyVariant;
use gaitfarm_protocol::client_to_robot::Surface;
use gaitfarm_protocol::sensors::Pose2;
use gaitfarm_protocol::walk::{HEAD_PAN_RANGE, HEAD_TILT_RANGE, MOTOR_FRAME_SECONDS};
use gaitfarm_robot_sim::actuators::Actuators;
use gaitfarm_robot_sim::ers7::{self, CommandPipeline, Drive, Leg, ServoGains};
use gaitfarm_robot_sim::world::{SolverSettings, World, knee_anchor, leg_bodies, leg_vector, lower_leg_shell};
use std::fmt::Write;

const SCRIPT: &str = include_str!("../scripts/mujoco_ers7.py");

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Simulated seconds each engine runs
    #[arg(long, default_value_t = 20.0)]
    pub seconds: f64,
    /// rapier's settings; MuJoCo takes one step per rapier solver substep
    #[command(flatten)]
    pub solver: SolverArgs,
    /// The Python that has the `mujoco` package
    #[arg(long, default_value = "python3")]
    pub python: String,
    /// Also write the MJCF model here (with the first --armature), to look at or load in
    /// MuJoCo's viewer
    #[arg(long, value_name = "FILE")]
    pub write_model: Option<std::path::PathBuf>,
    /// Rotor inertia MuJoCo gets at every joint on top of the servos' own (which both engines
    /// have), kg m^2 (comma-separated, one run each): 0 is the same body on both sides; 0.001 is
    /// what this benchmark gave MuJoCo alone before the servos had one
    #[arg(long, value_delimiter = ',', default_value = "0,0.001")]
    pub armature: Vec<f64>,
    /// Rounds of rapier3d then MuJoCo, one after the other: this machine's speed can change
    /// by half within a minute, so each round's ratio is of two runs seconds apart, and the
    /// summary gives their median
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=50))]
    pub rounds: u32,
}

/// The 14 joint targets at `t`: a trot-like swing of every leg and a slow head pan. The same
/// formula as `bench/scripts/mujoco_ers7.py`'s `targets`.
fn targets(t: f64) -> [f64; ers7::JOINTS] {
    const STEP_S: f64 = 0.448;
    let mut out = [0.0; ers7::JOINTS];
    for (k, phase) in [0.0, 0.5, 0.5, 0.0].into_iter().enumerate() {
        let s = (2.0 * std::f64::consts::PI * (t / STEP_S + phase)).sin();
        out[3 * k..3 * k + 3].copy_from_slice(&[0.15 + 0.3 * s, 0.15, 0.7 + 0.35 * s.max(0.0)]);
    }
    out[ers7::HEAD_PAN] = 0.3 * (2.0 * std::f64::consts::PI * t / 2.0).sin();
    out
}

/// rapier3d: (CPU seconds, mean torso height in mm). The targets go straight to the servos, as
/// the MuJoCo script gives them.
fn run_rapier(seconds: f64, settings: SolverSettings) -> (f64, f64) {
    let drive = Drive { pipeline: CommandPipeline::DIRECT, ..Drive::paper() };
    let origin = Pose2 { x_mm: 0.0, y_mm: 0.0, theta_rad: 0.0 };
    let mut world = World::build(Surface::Carpet, origin, settings, &drive.servos, &BodyVariant::NOMINAL);
    let frames = (seconds / MOTOR_FRAME_SECONDS).round() as u64;
    let start = thread_cpu_time();
    let mut heights = 0.0;
    let mut servos = Actuators::new(world.joint_positions(), &drive);
    for frame in 0..frames {
        servos.frame(&targets(frame as f64 * MOTOR_FRAME_SECONDS));
        for _ in 0..settings.substeps {
            world.set_motors(&servos.settings(&world.joint_positions()));
            world.step();
        }
        heights += world.torso_pose().translation.z as f64;
    }
    ((thread_cpu_time() - start).as_secs_f64(), 1000.0 * heights / frames as f64)
}

/// A sphere's inertia, as `world.rs` gives its links.
fn sphere_inertia(kg: f64, radius_m: f64) -> f64 {
    0.4 * kg * radius_m * radius_m
}

/// A joint's rotor inertia and gear friction as MJCF attributes, with `extra` kg m^2 of rotor
/// inertia on top of the servo's.
fn joint_dynamics(servo: ers7::Servo, extra: f64) -> String {
    format!(
        r#"armature="{}" damping="{}" frictionloss="{}""#,
        servo.armature + extra,
        servo.viscous_friction,
        servo.dry_friction
    )
}

/// The ERS-7's body as MJCF, in metres, with position servos of the ERS-7's gains and torques,
/// each joint with its servo's rotor inertia and gear friction, and `armature` kg m^2 more rotor
/// inertia at every joint than rapier3d's robot has.
fn mjcf(armature: f64) -> String {
    let drive = Drive::paper();
    let dynamics = |joint: usize| joint_dynamics(drive.servos[joint], armature);
    let m = |mm: f64| mm / 1000.0;
    let [hx, hy, hz] = ers7::TORSO_HALF.map(m);
    let height = m(ers7::KNEE.along + ers7::PAW_HIND.along + ers7::PAW_RADIUS) + 0.005;
    let torso_inertia = [hy * hy + hz * hz, hx * hx + hz * hz, hx * hx + hy * hy].map(|v| v * ers7::TORSO_MASS / 3.0);
    let range = |(low, high): (f64, f64)| format!("{low} {high}");
    let mut xml = String::new();
    let _ = write!(
        xml,
        r#"<mujoco model="ers7">
  <compiler angle="radian" autolimits="true"/>
  <default><joint limited="true"/></default>
  <option timestep="0.004" gravity="0 0 -9.81" integrator="implicitfast"/>
  <worldbody>
    <geom type="plane" size="20 20 0.1" friction="0.9 0.005 0.0001"/>
    <body name="torso" pos="0 0 {height}">
      <freejoint/>
      <inertial pos="0 0 0" mass="{}" diaginertia="{} {} {}"/>
      <geom type="box" size="{hx} {hy} {hz}" mass="0" friction="0.5 0.005 0.0001"/>
"#,
        ers7::TORSO_MASS,
        torso_inertia[0],
        torso_inertia[1],
        torso_inertia[2]
    );
    let mut actuators = String::new();
    for leg in Leg::ALL {
        let [sx, sy, sz] = leg.shoulder().map(m);
        let xyz = |v: [f32; 3]| format!("{} {} {}", v[0], v[1], v[2]);
        let (knee, paw) = (knee_anchor(leg), leg_vector(leg, leg.paw()));
        // As in rapier's world: the paws and shells meet everything (contype and conaffinity
        // 3), the legs' bodies only the other legs (2; MuJoCo leaves out a body's parent).
        let shell: String = lower_leg_shell(leg)
            .into_iter()
            .map(|(a, b, r)| {
                format!(
                    "            <geom type=\"capsule\" fromto=\"{} {}\" size=\"{r}\" mass=\"0\" contype=\"3\" conaffinity=\"3\" friction=\"1 0.005 0.0001\"/>\n",
                    xyz(a.into()),
                    xyz(b.into())
                )
            })
            .collect();
        let [thigh, shank] = leg_bodies(leg).map(|(a, b, r)| {
            format!(
                "<geom type=\"capsule\" fromto=\"{} {}\" size=\"{r}\" mass=\"0\" contype=\"2\" conaffinity=\"2\" friction=\"0.5 0.005 0.0001\"/>",
                xyz(a.into()),
                xyz(b.into())
            )
        });
        let name = format!("{leg:?}");
        let _ = write!(
            xml,
            r#"      <body name="hip_{name}" pos="{sx} {sy} {sz}">
        <joint name="j1_{name}" type="hinge" axis="0 -1 0" range="{}" {j1}/>
        <inertial pos="0 0 0" mass="{}" diaginertia="{i} {i} {i}"/>
        <body name="upper_{name}">
          <joint name="j2_{name}" type="hinge" axis="{} 0 0" range="{}" {j2}/>
          <inertial pos="{}" mass="{}" diaginertia="{u} {u} {u}"/>
          {thigh}
          <body name="shank_{name}" pos="{}">
            <joint name="j3_{name}" type="hinge" axis="0 {} 0" range="{}" {j3}/>
            <inertial pos="{}" mass="{}" diaginertia="{u2} {u2} {u2}"/>
            <geom type="sphere" size="{}" pos="{}" mass="0" contype="3" conaffinity="3" friction="1 0.005 0.0001"/>
            {shank}
{shell}          </body>
        </body>
      </body>
"#,
            range(ers7::J1_LIMITS),
            ers7::HIP_MASS,
            leg.side(),
            range(ers7::J2_LIMITS),
            xyz((knee * 0.5).into()),
            ers7::UPPER_LEG_MASS,
            xyz(knee.into()),
            -leg.knee_sign(),
            range(ers7::J3_LIMITS),
            xyz((paw * 0.6).into()),
            ers7::LOWER_LEG_MASS,
            m(ers7::PAW_RADIUS),
            xyz(paw.into()),
            i = sphere_inertia(ers7::HIP_MASS, 0.01),
            u = sphere_inertia(ers7::UPPER_LEG_MASS, 0.02),
            u2 = sphere_inertia(ers7::LOWER_LEG_MASS, 0.02),
            j1 = dynamics(3 * leg.index()),
            j2 = dynamics(3 * leg.index() + 1),
            j3 = dynamics(3 * leg.index() + 2),
        );
        for (joint, servo) in ["j1", "j2", "j3"].into_iter().zip(ServoGains::Standard.servos()) {
            let _ = writeln!(actuators, "{}", position_actuator(&format!("{joint}_{name}"), servo));
        }
    }
    let [nx, ny, nz] = ers7::NECK_BASE.map(m);
    let neck = m(ers7::NECK_LENGTH);
    let _ = write!(
        xml,
        r#"      <body name="neck" pos="{nx} {ny} {nz}">
        <joint name="neck_tilt" type="hinge" axis="0 -1 0" range="{}" {tilt}/>
        <inertial pos="0 0 {}" mass="{}" diaginertia="{n} {n} {n}"/>
        <body name="head" pos="0 0 {neck}">
          <joint name="head_pan" type="hinge" axis="0 0 1" range="{}" {pan}/>
          <inertial pos="0.04 0 0.01" mass="{}" diaginertia="{h} {h} {h}"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
{actuators}"#,
        range(HEAD_TILT_RANGE),
        neck / 2.0,
        ers7::NECK_MASS,
        range(HEAD_PAN_RANGE),
        ers7::HEAD_MASS,
        n = sphere_inertia(ers7::NECK_MASS, 0.02),
        h = sphere_inertia(ers7::HEAD_MASS, 0.03),
        tilt = dynamics(ers7::NECK_TILT),
        pan = dynamics(ers7::HEAD_PAN),
    );
    let servos = ServoGains::Standard.servos();
    for (joint, servo) in [("neck_tilt", servos[ers7::NECK_TILT]), ("head_pan", servos[ers7::HEAD_PAN])] {
        let _ = writeln!(xml, "{}", position_actuator(joint, servo));
    }
    xml.push_str("  </actuator>\n</mujoco>\n");
    xml
}

/// MuJoCo's nearest to gaitfarm's servo: a spring of the servo's stiffness, its back-EMF's
/// damping, the torque clamped at the stall torque (gaitfarm's lets the back-EMF, not a clamp,
/// bound the torque beyond the band).
fn position_actuator(joint: &str, servo: ers7::Servo) -> String {
    format!(
        r#"    <position joint="{joint}" kp="{}" kv="{}" forcelimited="true" forcerange="-{} {}"/>"#,
        servo.stiffness(),
        servo.damping(),
        servo.stall_torque,
        servo.stall_torque
    )
}

#[derive(serde::Deserialize)]
struct MujocoRun {
    mujoco: String,
    simulated_s: f64,
    cpu_s: f64,
    mean_torso_height_mm: f64,
}

fn run_mujoco(args: &Args, armature: f64) -> anyhow::Result<MujocoRun> {
    let dir = tempfile::tempdir()?;
    let (model, script) = (dir.path().join("ers7.xml"), dir.path().join("mujoco_ers7.py"));
    std::fs::write(&model, mjcf(armature))?;
    std::fs::write(&script, SCRIPT)?;
    let output = std::process::Command::new(&args.python)
        .arg(&script)
        .arg(&model)
        .arg(args.seconds.to_string())
        .arg(mujoco_steps_per_frame(&args.solver.settings()).to_string())
        .output()
        .with_context(|| format!("cannot run {}", args.python))?;
    if !output.status.success() {
        bail!(
            "the MuJoCo run failed (is it installed? `{} -m pip install mujoco`):\n{}",
            args.python,
            String::from_utf8_lossy(&output.stderr)
        );
    }
    serde_json::from_slice(&output.stdout).context("the MuJoCo script printed no result")
}

/// MuJoCo's steps per motor frame: as many as rapier's solver substeps, for the same time step.
fn mujoco_steps_per_frame(settings: &SolverSettings) -> usize {
    settings.substeps as usize * settings.iterations
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if !(args.seconds > 0.0 && args.seconds <= 600.0) {
        bail!("--seconds must be in (0, 600]");
    }
    if args.armature.iter().any(|a| !(0.0..=1.0).contains(a)) {
        bail!("--armature must be in [0, 1] kg m^2");
    }
    let settings = args.solver.settings();
    let steps = mujoco_steps_per_frame(&settings);
    println!("the ERS-7's body, {} simulated s, joint targets every 8 ms frame", args.seconds);
    println!("rapier3d: {settings}");
    println!("MuJoCo: {steps} step(s) of {:.2} ms per frame", MOTOR_FRAME_SECONDS * 1000.0 / steps as f64);
    if let Some(path) = &args.write_model {
        let armature = args.armature.first().copied().unwrap_or(0.0);
        std::fs::write(path, mjcf(armature)).with_context(|| format!("cannot write {}", path.display()))?;
    }
    // Each armature's ratios (MuJoCo's rate over rapier's), round by round.
    let mut ratios: Vec<Vec<f64>> = vec![Vec::new(); args.armature.len()];
    for round in 1..=args.rounds {
        if args.rounds > 1 {
            println!("round {round} of {}", args.rounds);
        }
        let (rapier_cpu, rapier_height) = run_rapier(args.seconds, settings);
        let rapier_rate = args.seconds / rapier_cpu;
        println!(
            "rapier3d (gaitfarm's):   {rapier_rate:7.1} simulated s per CPU s ({rapier_cpu:.3} CPU s), mean torso height {rapier_height:.0} mm"
        );
        for (&armature, ratios) in args.armature.iter().zip(&mut ratios) {
            let mujoco = run_mujoco(&args, armature)?;
            let mujoco_rate = mujoco.simulated_s / mujoco.cpu_s;
            let body = if armature == 0.0 { "the same body" } else { "more rotor inertia than rapier3d's robot" };
            let label = format!("MuJoCo {}, armature {armature} kg m^2 ({body})", mujoco.mujoco);
            // The torso stands about 140 mm high; far from that the simulation blew up.
            if !(50.0..=300.0).contains(&mujoco.mean_torso_height_mm) {
                println!(
                    "{label}: unstable (mean torso height {:.0} mm); a smaller step may hold it: --iterations 4 gives 2 ms in both",
                    mujoco.mean_torso_height_mm
                );
                continue;
            }
            println!(
                "{label}: {mujoco_rate:7.1} simulated s per CPU s ({:.3} CPU s), mean torso height {:.0} mm: {:.2} times as fast",
                mujoco.cpu_s,
                mujoco.mean_torso_height_mm,
                mujoco_rate / rapier_rate
            );
            ratios.push(mujoco_rate / rapier_rate);
        }
    }
    if args.rounds > 1 {
        for (armature, ratios) in args.armature.iter().zip(&mut ratios) {
            ratios.sort_by(f64::total_cmp);
            let (Some(lowest), Some(highest)) = (ratios.first(), ratios.last()) else {
                println!("armature {armature} kg m^2: MuJoCo was unstable in every round");
                continue;
            };
            println!(
                "armature {armature} kg m^2, over {} rounds: MuJoCo {:.2} times as fast as rapier3d (median; from {lowest:.2} to {highest:.2})",
                ratios.len(),
                ratios[ratios.len() / 2]
            );
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_model_has_every_joint_servo_and_paw_of_the_robot() {
        let model = mjcf(0.0);
        assert_eq!(model.matches("<position ").count(), ers7::JOINTS);
        assert_eq!(model.matches("type=\"hinge\"").count(), ers7::JOINTS);
        assert_eq!(model.matches("type=\"sphere\"").count(), 4);
        assert_eq!(model.matches("<freejoint/>").count(), 1);
    }

    #[test]
    fn the_targets_stay_within_the_joints_limits() {
        for k in 0..1000 {
            let t = targets(k as f64 * 0.004);
            for leg in 0..4 {
                let limits = [ers7::J1_LIMITS, ers7::J2_LIMITS, ers7::J3_LIMITS];
                for (angle, (low, high)) in t[3 * leg..3 * leg + 3].iter().zip(limits) {
                    assert!((low..=high).contains(angle), "{angle} outside {low}..{high}");
                }
            }
            assert!((HEAD_PAN_RANGE.0..=HEAD_PAN_RANGE.1).contains(&t[ers7::HEAD_PAN]));
        }
    }
}
