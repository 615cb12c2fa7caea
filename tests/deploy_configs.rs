//! The shipped zenoh configurations load, the command-line overrides apply on top of them, and the
//! robot link asks for the low-latency transport.

use gaitfarm_protocol::connect::ConnectArgs;
use std::path::PathBuf;

fn deploy(file: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("deploy").join(file)
}

#[test]
fn shipped_configurations_load() {
    for file in ["router.json5", "robot-sim.json5"] {
        let args = ConnectArgs { zenoh_config: Some(deploy(file)), ..ConnectArgs::default() };
        let config = args.to_config().unwrap_or_else(|e| panic!("{file}: {e}"));
        let multicast = config.get_json("scouting/multicast/enabled").unwrap();
        assert_eq!(multicast, "false", "{file}");
    }
}

#[test]
fn overrides_and_bad_input_are_reported() {
    let args = ConnectArgs {
        zenoh_config: Some(deploy("robot-sim.json5")),
        connect: vec!["tcp/10.1.2.3:7447".into()],
        cfg: vec!["transport/link/tx/lease:5000".into()],
        ..ConnectArgs::default()
    };
    let config = args.to_config().unwrap();
    assert!(config.get_json("connect/endpoints").unwrap().contains("10.1.2.3"));
    assert_eq!(config.get_json("transport/link/tx/lease").unwrap(), "5000");

    let missing = ConnectArgs { zenoh_config: Some(deploy("nope.json5")), ..ConnectArgs::default() };
    assert!(missing.to_config().unwrap_err().to_string().contains("nope.json5"));
    let bad_cfg = ConnectArgs { cfg: vec!["no-colon-here".into()], ..ConnectArgs::default() };
    assert!(bad_cfg.to_config().unwrap_err().to_string().contains("KEY:VALUE"));
    let bad_key = ConnectArgs { cfg: vec!["not/a/setting:1".into()], ..ConnectArgs::default() };
    assert!(bad_key.to_config().is_err());
}

#[test]
fn the_robot_link_asks_for_the_low_latency_transport_unless_told_not_to() {
    let plain = ConnectArgs::default().to_config().unwrap();
    assert_eq!(plain.get_json("transport/unicast/lowlatency").unwrap(), "false");

    let shipped = ConnectArgs { zenoh_config: Some(deploy("robot-sim.json5")), ..ConnectArgs::default() };
    let robot_link = shipped.clone().for_robot_link().to_config().unwrap();
    assert_eq!(robot_link.get_json("transport/unicast/lowlatency").unwrap(), "true");
    // zenoh refuses the low-latency transport together with QoS.
    assert_eq!(robot_link.get_json("transport/unicast/qos/enabled").unwrap(), "false");
    let strategy = robot_link.get_json("scouting/gossip/autoconnect_strategy").unwrap();
    assert!(strategy.contains("greater-zid"), "{strategy}");

    let told_not_to = ConnectArgs { cfg: vec!["transport/unicast/lowlatency:false".into()], ..shipped };
    let config = told_not_to.for_robot_link().to_config().unwrap();
    assert_eq!(config.get_json("transport/unicast/lowlatency").unwrap(), "false");
}
