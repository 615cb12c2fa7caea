use gaitfarm_protocol::client_to_robot::{RobotConfig, Surface};
use gaitfarm_protocol::sensors::Pose2;
use gaitfarm_protocol::{HeadRequest, WalkRequest};
use gaitfarm_robot_sim::known_gait::known_gait;
use gaitfarm_robot_sim::robot::SimRobot;
use gaitfarm_robot_sim::world::SolverSettings;

fn main() {
    let args: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let (fwd, left, turn, substeps, iters, secs) = (args[0], args[1], args[2], args[3] as u32, args[4] as usize, args[5]);
    let mut genes = known_gait().genes();
    if let Ok(spec) = std::env::var("GENES") { for kv in spec.split(',') { let (k, v) = kv.split_once('=').unwrap(); let i = gaitfarm_protocol::gait_params::GENE_NAMES.iter().position(|n| *n == k).unwrap(); genes[i] = v.parse().unwrap(); } }
    let gait = gaitfarm_protocol::GaitParams::from_genes(&genes).unwrap();
    let config = RobotConfig { gait, surface: Surface::Carpet, seed: 1, start: Pose2 { x_mm: -1500.0, y_mm: 0.0, theta_rad: 0.0 } };
    let mut robot = SimRobot::new(config, SolverSettings { substeps, iterations: iters }).unwrap();
    let t0 = std::time::Instant::now();
    let frames = (secs * 30.0) as usize;
    let mut last = None;
    for i in 0..frames {
        let f = robot.step(WalkRequest { forward_mm_s: fwd, left_mm_s: left, turn_rad_s: turn }, HeadRequest::default());
        if (std::env::var("QUIET").is_err() && i % 30 == 0) || i == frames - 1 {
            let g = f.ground_truth;
            println!("t={:.2} x={:.0} y={:.0} th={:.2} z={:.0} fallen={} contacts={:?} odo=({:.0},{:.0},{:.2}) clamps={} j={:?}", f.time_s, g.planar.x_mm, g.planar.y_mm, g.planar.theta_rad, g.body.position_mm[2], g.fallen, f.paw_contact, f.odometry.x_mm, f.odometry.y_mm, f.odometry.theta_rad, f.ik_clamps, f.joints.legs[0]);
        }
        last = Some(f);
    }
    let el = t0.elapsed().as_secs_f64();
    println!("sim {secs}s in {el:.3}s wall: {:.1}x realtime", secs / el);
    let _ = last;
}
