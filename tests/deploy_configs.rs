//! The shipped zenoh configurations load, the command-line overrides apply on top of them, and a
//! peer opens links to other peers only when its id is the greater.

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
fn peers_open_links_only_to_peers_of_smaller_id_and_keep_the_ordinary_transport() {
    let shipped = ConnectArgs { zenoh_config: Some(deploy("robot-sim.json5")), ..ConnectArgs::default() };
    let config = shipped.to_config().unwrap();
    let strategy = config.get_json("scouting/gossip/autoconnect_strategy").unwrap();
    assert!(strategy.contains("greater-zid"), "{strategy}");
    // The low-latency transport writes from the sender's thread without zenoh's congestion
    // control: a frozen peer would block that thread for good.
    assert_eq!(config.get_json("transport/unicast/lowlatency").unwrap(), "false");
    let client = ConnectArgs { mode: Some(gaitfarm_protocol::connect::Mode::Client), ..ConnectArgs::default() };
    let strategy = client.to_config().unwrap().get_json("scouting/gossip/autoconnect_strategy").unwrap();
    assert!(!strategy.contains("greater-zid"), "a client opens no peer links: {strategy}");
}
