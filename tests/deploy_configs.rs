//! The shipped zenoh configurations load, the command-line overrides apply on top of them, and a
//! peer opens links to other peers only when its id is the greater.

use gaitfarm_net::connect::ConnectArgs;
use std::os::unix::fs::PermissionsExt;
use std::path::PathBuf;

fn deploy(file: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("deploy").join(file)
}

/// Writes a file only its owner may read, as files of passwords must be.
fn private(path: &std::path::Path, text: &str) {
    std::fs::write(path, text).unwrap();
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600)).unwrap();
}

#[test]
fn shipped_configurations_load() {
    let dir = tempfile::tempdir().unwrap();
    let users = dir.path().join("users");
    private(&users, "coordinator:c\nworker@lab3:w\n");
    for (file, mode) in [
        ("router.json5", "router"),
        ("coordinator-router.json5", "router"),
        ("coordinator.json5", "client"),
        ("worker.json5", "client"),
        ("robot-sim.json5", "client"),
        ("watcher.json5", "client"),
    ] {
        let users = (mode == "router").then(|| users.clone());
        let args = ConnectArgs { zenoh_config: Some(deploy(file)), users, ..ConnectArgs::default() };
        let config = args.to_config().unwrap_or_else(|e| panic!("{file}: {e}"));
        if mode == "router" {
            // The access control made from the users file: worker@lab3 publishes as lab3 only.
            let rules = config.get_json("access_control/rules").unwrap();
            assert!(rules.contains("gaitfarm/worker/lab3-$*/fitness") && !rules.contains("worker/*/fitness"), "{file}");
            assert_eq!(config.get_json("access_control/enabled").unwrap(), "true", "{file}");
        }
        let multicast = config.get_json("scouting/multicast/enabled").unwrap();
        assert_eq!(multicast, "false", "{file}");
        assert_eq!(config.get_json("mode").unwrap(), format!("\"{mode}\""), "{file}: the file's mode is kept");
    }
    let router = ConnectArgs { zenoh_config: Some(deploy("router.json5")), ..ConnectArgs::default() };
    let refused = router.to_config().unwrap_err().to_string();
    assert!(refused.contains("refusing to listen on tcp/0.0.0.0:7447 without authentication"), "{refused}");
    let insecure = ConnectArgs { insecure: true, ..router };
    assert!(insecure.to_config().is_ok());
}

#[test]
fn a_peer_listens_on_this_host_only_unless_told() {
    let peer = ConnectArgs::default().to_config().unwrap();
    assert_eq!(peer.get_json("listen/endpoints").unwrap(), r#"["tcp/127.0.0.1:0"]"#);
    let open = ConnectArgs { listen: vec!["tcp/0.0.0.0:0".into()], ..ConnectArgs::default() };
    assert!(open.to_config().is_err(), "a peer listening on every interface needs --users or --insecure");
}

#[test]
fn credentials_come_from_files_and_reach_zenoh() {
    let dir = tempfile::tempdir().unwrap();
    let credentials = dir.path().join("worker.credentials");
    private(&credentials, "worker:s3cret\n");
    let args = ConnectArgs { credentials: Some(credentials.clone()), ..ConnectArgs::default() };
    let config = args.to_config().unwrap();
    assert_eq!(config.get_json("transport/auth/usrpwd/user").unwrap(), r#""worker""#);
    // Readable by its group: refused, a mistake in the input (exit code 2), with the fix.
    std::fs::set_permissions(&credentials, std::fs::Permissions::from_mode(0o640)).unwrap();
    let error = args.to_config().unwrap_err();
    assert!(error.is_bad_input() && error.to_string().contains("chmod 600"), "{error}");
    let bad = dir.path().join("bad");
    private(&bad, "no colon\n");
    let error = ConnectArgs { users: Some(bad), ..ConnectArgs::default() }.to_config().unwrap_err();
    assert!(error.is_bad_input() && error.to_string().contains("line 1"), "{error}");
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
    let config = ConnectArgs::default().to_config().unwrap();
    let strategy = config.get_json("scouting/gossip/autoconnect_strategy").unwrap();
    assert!(strategy.contains("greater-zid"), "{strategy}");
    // The low-latency transport writes from the sender's thread without zenoh's congestion
    // control: a frozen peer would block that thread for good.
    assert_eq!(config.get_json("transport/unicast/lowlatency").unwrap(), "false");
    let client = ConnectArgs { mode: Some(gaitfarm_net::connect::Mode::Client), ..ConnectArgs::default() };
    let strategy = client.to_config().unwrap().get_json("scouting/gossip/autoconnect_strategy").unwrap();
    assert!(!strategy.contains("greater-zid"), "a client opens no peer links: {strategy}");
}
