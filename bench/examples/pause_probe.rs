//! Does pausing between frames make the simulation dearer? In lockstep over zenoh the robot
//! thread sleeps while the worker thinks and the reply travels; this measures the same 600
//! frames with and without a 0.5 ms sleep after each, in thread CPU time.
//!
//! `cargo run --release -p gaitfarm-bench --example pause_probe`

use gaitfarm_protocol::{HeadRequest, WalkRequest};
use gaitfarm_robot_sim::robot::SimRobot;
use gaitfarm_robot_sim::robot::default_config;
use gaitfarm_robot_sim::world::SolverSettings;
use std::time::Duration;

fn thread_cpu_s() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes only into the timespec we pass.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

fn main() -> anyhow::Result<()> {
    for pause_us in [0u64, 500, 0, 500] {
        let mut robot = SimRobot::new(default_config(), SolverSettings::PRODUCTION)?;
        let walk = WalkRequest { forward_mm_s: 250.0, ..WalkRequest::STAND };
        let start = thread_cpu_s();
        for _ in 0..600 {
            std::hint::black_box(robot.step(walk, HeadRequest::default()));
            if pause_us > 0 {
                std::thread::sleep(Duration::from_micros(pause_us));
            }
        }
        println!("pause {pause_us:>3} us after each frame: {:.3} CPU s for 600 frames", thread_cpu_s() - start);
    }
    Ok(())
}
