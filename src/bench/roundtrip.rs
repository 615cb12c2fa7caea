//! The lockstep round trip over zenoh on loopback: from sending a step request to holding the
//! sensor reply, less the simulation work the robot reports for that frame. The robot runs in a
//! robot-sim child process; this process holds the router and, in a session of its own, the
//! client.

use crate::children::{ChildProcess, Log};
use anyhow::{Context, bail};
use gaitfarm_protocol::connect::{ConnectArgs, Mode};
use gaitfarm_protocol::{ClientId, HeadRequest, RobotId, WalkRequest};
use gaitfarm_robot_sim::client::{Presence, RobotClient, wait_for_robot};
use std::time::{Duration, Instant};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Step requests to time
    #[arg(long, default_value_t = 3000)]
    pub steps: usize,
    /// zenoh settings as KEY:VALUE for every session of the benchmark, the robot-sim child's
    /// included (repeatable), e.g. transport/unicast/lowlatency:true
    #[arg(long = "cfg", value_name = "KEY:VALUE")]
    pub cfg: Vec<String>,
    /// Connect the client straight to the robot-sim process (peer to peer) instead of through
    /// the router
    #[arg(long)]
    pub direct: bool,
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    let free_port = || -> anyhow::Result<u16> { Ok(std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port()) };
    let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    let robot_endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    let router = ConnectArgs {
        mode: Some(Mode::Router),
        listen: vec![endpoint.clone()],
        cfg: args.cfg.clone(),
        ..ConnectArgs::default()
    }
    .open()
    .await?;
    let mut child_args: Vec<String> = vec![
        "robot-sim".into(),
        "--connect".into(),
        endpoint.clone(),
        "--listen".into(),
        robot_endpoint.clone(),
        "--name".into(),
        "rtt".into(),
    ];
    for entry in &args.cfg {
        child_args.extend(["--cfg".into(), entry.clone()]);
    }
    let _robot_sim = ChildProcess::spawn("robot-sim", &child_args, Log::Discard)?;
    let client_endpoint = if args.direct { robot_endpoint } else { endpoint };
    let session = ConnectArgs { cfg: args.cfg.clone(), ..ConnectArgs::connecting_to(client_endpoint) }.open().await?;
    let robot = RobotId::new("rtt-0")?;
    if !wait_for_robot(&session, &robot, Duration::from_secs(20)).await {
        bail!("robot {robot} did not appear");
    }
    let presence = Presence::declare(&session, ClientId::new("rtt-bench")?).await?;
    let mut client = RobotClient::connect(&session, &presence, robot, Duration::from_secs(20)).await?;
    client.claim().await.context("cannot claim the robot")?;
    let walk = WalkRequest { forward_mm_s: 200.0, ..WalkRequest::STAND };
    let mut overhead_us = Vec::with_capacity(args.steps);
    let mut work_us = Vec::with_capacity(args.steps);
    for i in 0..args.steps + 100 {
        let sent = Instant::now();
        let frame = client.step(walk, HeadRequest::default()).await?;
        let total = sent.elapsed().as_secs_f64() * 1e6;
        if i >= 100 {
            overhead_us.push(total - frame.work_us as f64);
            work_us.push(frame.work_us as f64);
        }
        if i % 600 == 599 {
            client.reset().await?;
        }
    }
    // The same path with a small reply and no simulation: what the transport alone costs.
    let mut describe_us = Vec::with_capacity(args.steps);
    for _ in 0..args.steps {
        let sent = Instant::now();
        client.describe().await?;
        describe_us.push(sent.elapsed().as_secs_f64() * 1e6);
    }
    describe_us.sort_by(f64::total_cmp);
    overhead_us.sort_by(f64::total_cmp);
    let quantile = |sorted: &[f64], q: f64| sorted[((sorted.len() - 1) as f64 * q).round() as usize];
    let at = |q: f64| quantile(&overhead_us, q);
    let mean_work = work_us.iter().sum::<f64>() / work_us.len() as f64;
    let path = if args.direct { "client connected straight to robot-sim" } else { "through a router" };
    println!("{} steps {path}, client and robot-sim in separate sessions on loopback", overhead_us.len());
    println!(
        "round trip less simulation work: median {:.0} us, p99 {:.0} us (goal: median under 100 us)",
        at(0.5),
        at(0.99)
    );
    println!("simulation work per frame (mean): {mean_work:.0} us; a sensor reply is about 34 KB");
    println!(
        "Describe (small reply, no simulation): median {:.0} us, p99 {:.0} us",
        quantile(&describe_us, 0.5),
        quantile(&describe_us, 0.99)
    );
    client.release().await?;
    drop(router);
    Ok(())
}
