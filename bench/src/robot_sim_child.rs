//! The transport benchmarks' setup: a zenoh router in this process and a robot-sim child
//! connected to it, both with the same extra zenoh settings.

use gaitfarm_farm::children::{ChildProcess, Log};
use gaitfarm_net::connect::{ConnectArgs, Mode};
use zenoh::Session;

/// A loopback TCP endpoint on a port that was free a moment ago.
pub fn free_loopback_endpoint() -> anyhow::Result<String> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
    Ok(format!("tcp/127.0.0.1:{port}"))
}

/// Opens a router listening on `endpoint` and starts `gaitfarm robot-sim --connect endpoint`
/// with `robot_sim_args` after it; `cfg` goes to both sessions (`--cfg KEY:VALUE`).
pub async fn router_and_robot_sim(
    endpoint: &str,
    cfg: &[String],
    robot_sim_args: &[&str],
) -> anyhow::Result<(Session, ChildProcess)> {
    let router = ConnectArgs {
        mode: Some(Mode::Router),
        listen: vec![endpoint.to_owned()],
        cfg: cfg.to_vec(),
        ..ConnectArgs::default()
    }
    .open()
    .await?;
    let mut args: Vec<String> = ["robot-sim", "--connect", endpoint].iter().map(|s| s.to_string()).collect();
    args.extend(robot_sim_args.iter().map(|s| s.to_string()));
    for entry in cfg {
        args.extend(["--cfg".to_owned(), entry.clone()]);
    }
    let robot_sim = ChildProcess::spawn("robot-sim", &args, Log::Discard)?;
    Ok((router, robot_sim))
}
