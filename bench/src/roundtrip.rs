//! The lockstep round trip over zenoh on loopback: from putting a step to holding its sensor
//! frame, once with the frame already simulated (the robot simulates the next frame after each
//! answer, so a step that comes after a pause finds it ready: that is the transport's own
//! round trip, encoding included), and once step after step, as a worker that thinks no time
//! sees it. The robot runs in a robot-sim child process; this process holds the router and, in
//! a session of its own, the client.

use super::robot_sim_child::router_and_robot_sim;
use super::transport::{Link, Transport};
use anyhow::{Context, bail};
use gaitfarm_net::connect::{ConnectArgs, Mode};
use gaitfarm_protocol::{ClientId, HeadRequest, RobotId, WalkRequest};
use gaitfarm_robot_sim::client::{Presence, RobotClient, wait_for_robot};
use std::time::{Duration, Instant};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Steps of each kind (frame ready, right after another) to time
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
    /// The link between the sessions: tcp, or tls with certificates made for the run
    #[arg(long, value_enum, default_value_t = Transport::Tcp)]
    pub transport: Transport,
    /// Run the client and robot-sim as zenoh clients of the router, as deploy/ runs a farm
    /// over hosts (everything through the router), instead of as peers
    #[arg(long, conflicts_with = "direct")]
    pub clients: bool,
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    let link = Link::new(args.transport)?;
    let cfg: Vec<String> = args.cfg.iter().chain(&link.cfg).cloned().collect();
    let endpoint = link.endpoint()?;
    let robot_endpoint = link.endpoint()?;
    let robot_sim_args: &[&str] = if args.clients {
        &["--mode", "client", "--name", "rtt"]
    } else {
        &["--listen", &robot_endpoint, "--name", "rtt"]
    };
    let (router, _robot_sim) = router_and_robot_sim(&endpoint, &cfg, robot_sim_args).await?;
    let client_endpoint = if args.direct { robot_endpoint } else { endpoint };
    let mode = args.clients.then_some(Mode::Client);
    let session = ConnectArgs { mode, cfg, ..ConnectArgs::connecting_to(client_endpoint) }.open().await?;
    let robot = RobotId::new("rtt-0")?;
    if !wait_for_robot(&session, &robot, Duration::from_secs(20)).await {
        bail!("robot {robot} did not appear");
    }
    let presence = Presence::declare(&session, ClientId::new("rtt-bench")?).await?;
    let mut client = RobotClient::connect(&session, &presence, robot, Duration::from_secs(20)).await?;
    client.claim().await.context("cannot claim the robot")?;
    let walk = WalkRequest { forward_mm_s: 200.0, ..WalkRequest::STAND };
    let mut ready_us = Vec::with_capacity(args.steps);
    let mut back_to_back_us = Vec::with_capacity(args.steps);
    let mut work_us = Vec::with_capacity(args.steps);
    for i in 0..2 * args.steps + 100 {
        // Every other step waits for the frame in progress to be simulated first.
        let ready = i % 2 == 1;
        if ready {
            tokio::time::sleep(Duration::from_millis(6)).await;
        }
        let sent = Instant::now();
        let frame = client.step(walk, HeadRequest::default()).await?;
        let total = sent.elapsed().as_secs_f64() * 1e6;
        if i >= 100 {
            if ready { &mut ready_us } else { &mut back_to_back_us }.push(total);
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
    for times in [&mut describe_us, &mut ready_us, &mut back_to_back_us] {
        times.sort_by(f64::total_cmp);
    }
    let quantile = |sorted: &[f64], q: f64| sorted[((sorted.len() - 1) as f64 * q).round() as usize];
    let mean_work = work_us.iter().sum::<f64>() / work_us.len() as f64;
    let path = match (args.direct, args.clients) {
        (true, _) => "client connected straight to robot-sim",
        (false, true) => "through a router, both zenoh clients of it",
        (false, false) => "through a router",
    };
    println!(
        "{} steps of each kind {path} over {:?}, client and robot-sim in separate sessions on loopback",
        ready_us.len(),
        args.transport
    );
    println!(
        "step with its frame ready: median {:.0} us, p99 {:.0} us (goal: median under 100 us)",
        quantile(&ready_us, 0.5),
        quantile(&ready_us, 0.99)
    );
    println!(
        "step right after step: median {:.0} us, p99 {:.0} us; simulation work per frame (mean) {mean_work:.0} us; a sensor frame is about 34 KB",
        quantile(&back_to_back_us, 0.5),
        quantile(&back_to_back_us, 0.99)
    );
    println!(
        "Describe (small reply, no simulation): median {:.0} us, p99 {:.0} us",
        quantile(&describe_us, 0.5),
        quantile(&describe_us, 0.99)
    );
    client.release().await?;
    drop(router);
    Ok(())
}
