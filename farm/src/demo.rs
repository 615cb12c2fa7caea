//! The demo: a router in this process, one robot-sim child process, and a short walk
//! through the robot's repertoire, printed as it happens. Everything crosses real zenoh
//! sessions and a real process boundary.

use crate::children::{ChildProcess, Log};
use anyhow::{Context, bail};
use gaitfarm_net::connect::{ConnectArgs, Mode};
use gaitfarm_protocol::client_to_robot::{RobotConfig, Surface};
use gaitfarm_protocol::sensors::SensorFrame;
use gaitfarm_protocol::{ClientId, HeadRequest, RobotId, WalkRequest};
use gaitfarm_robot_sim::client::{Presence, RobotClient, wait_for_robot};
use gaitfarm_robot_sim::robot::default_config;
use std::time::{Duration, Instant};

/// What the demo walks, and where.
#[derive(Debug, Clone)]
pub struct Demo {
    /// Where this process listens as the router.
    pub listen: String,
    pub seed: u64,
    pub surface: Surface,
    /// Where to save the camera's image at the end of each part.
    pub snapshots: Option<std::path::PathBuf>,
}

/// The script: what to ask for, and for how long.
fn script() -> Vec<(&'static str, WalkRequest, f64)> {
    let walk = |forward_mm_s, left_mm_s, turn_rad_s| WalkRequest { forward_mm_s, left_mm_s, turn_rad_s };
    vec![
        ("stand", WalkRequest::STAND, 1.0),
        ("forward 250 mm/s", walk(250.0, 0.0, 0.0), 4.0),
        ("sideways left 120 mm/s", walk(0.0, 120.0, 0.0), 3.0),
        ("turn left 1 rad/s", walk(0.0, 0.0, 1.0), 3.0),
        ("arc: 200 mm/s turning right 0.5 rad/s", walk(200.0, 0.0, -0.5), 3.0),
        ("backward 150 mm/s", walk(-150.0, 0.0, 0.0), 3.0),
    ]
}

pub async fn run(args: Demo) -> anyhow::Result<()> {
    tokio::select! {
        result = run_script(args) => result,
        () = gaitfarm_cli::stop_signal::wait_for_stop_signal() => {
            println!("interrupted; stopping robot-sim");
            Ok(())
        }
    }
}

async fn run_script(args: Demo) -> anyhow::Result<()> {
    let router = ConnectArgs { mode: Some(Mode::Router), listen: vec![args.listen.clone()], ..ConnectArgs::default() };
    let session = router.open().await.with_context(|| {
        format!("cannot listen on {}: is another farm or demo running there? try --listen tcp/127.0.0.1:0", args.listen)
    })?;
    let endpoint = args.listen.clone();
    let _robot_sim = ChildProcess::spawn(
        "robot-sim",
        &["robot-sim".into(), "--connect".into(), endpoint, "--name".into(), "demo".into()],
        Log::Inherit,
    )?;
    let robot = RobotId::new("demo-0")?;
    if !wait_for_robot(&session, &robot, Duration::from_secs(20)).await {
        bail!("robot {robot} did not appear within 20 s");
    }
    let presence = Presence::declare(&session, ClientId::new(format!("demo-{}", std::process::id()))?).await?;
    let mut client = RobotClient::connect(&session, &presence, robot.clone(), Duration::from_secs(20)).await?;
    client.claim().await?;
    let _keeper = client.keep_claimed();
    let config = RobotConfig { seed: args.seed, surface: args.surface, ..default_config() };
    client.configure(config).await?;
    println!(
        "robot {robot} on {:?}, known gait, seed {}; world frame: pattern centre at the origin, robot starts at x = -1500 mm facing it",
        args.surface, args.seed
    );
    println!(
        "{:>6}  {:<40} {:>24} {:>24} {:>10}  paws",
        "t (s)", "request", "true pose (mm, deg)", "odometry (mm, deg)", "speed"
    );
    let started = Instant::now();
    let mut frames = 0u64;
    let mut previous: Option<SensorFrame> = None;
    if let Some(dir) = &args.snapshots {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    for (part, (label, walk, seconds)) in script().into_iter().enumerate() {
        let count = (seconds * 30.0).round() as u64;
        for i in 0..count {
            let frame = client.step(walk, HeadRequest::default()).await?;
            frames += 1;
            if (i + 1) % 30 == 0 {
                print_line(label, &frame, previous.as_ref());
                previous = Some(frame.clone());
            }
            if frame.ground_truth.fallen {
                bail!("the robot fell at t = {:.2} s", frame.time_s);
            }
            if let (Some(dir), true) = (&args.snapshots, i + 1 == count) {
                let name: String = label.chars().map(|c| if c.is_ascii_alphanumeric() { c } else { '-' }).collect();
                let path = dir.join(format!("{part:02}-{name}.png"));
                gaitfarm_report::snapshot::save_png(&frame.image, &path)?;
                println!("        camera image saved to {}", path.display());
            }
        }
    }
    let elapsed = started.elapsed().as_secs_f64();
    println!(
        "{frames} frames ({:.1} simulated seconds) in {elapsed:.2} s of wall time: {:.1} times real time, through zenoh",
        frames as f64 / 30.0,
        frames as f64 / 30.0 / elapsed
    );
    client.release().await?;
    Ok(())
}

fn print_line(label: &str, frame: &SensorFrame, previous: Option<&SensorFrame>) {
    let truth = frame.ground_truth.planar;
    let odometry = frame.odometry;
    let speed = previous.map(|p| {
        let q = p.ground_truth.planar;
        (truth.x_mm - q.x_mm).hypot(truth.y_mm - q.y_mm) / (frame.time_s - p.time_s)
    });
    let paws: String = frame.paw_contact.iter().map(|&down| if down { '#' } else { '.' }).collect();
    println!(
        "{:>6.2}  {:<40} {:>24} {:>24} {:>10}  {paws}",
        frame.time_s,
        label,
        format!("({:.0}, {:.0}, {:.0})", truth.x_mm, truth.y_mm, truth.theta_rad.to_degrees()),
        format!("({:.0}, {:.0}, {:.0})", odometry.x_mm, odometry.y_mm, odometry.theta_rad.to_degrees()),
        speed.map(|s| format!("{s:.0} mm/s")).unwrap_or_default(),
    );
}
