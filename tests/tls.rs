//! zenoh's TLS and QUIC transports between a farm's processes, with certificates made by the
//! shipped deploy/make-certificates.sh: a robot-sim and a worker with their credentials reach an
//! authenticating router over tls (or quic) and score a gait exactly as they do over tcp, and a
//! session that does not trust the farm's certificate authority cannot connect. Built with the
//! `tls` or `quic` feature only: `cargo test --release --features tls,quic --test tls`.

#![cfg(any(feature = "tls", feature = "quic"))]

mod harness;

use gaitfarm_net::connect::{ConnectArgs, Mode};
use harness::{Deployment, repository_file, strs};
use std::path::Path;
use std::time::Duration;

fn make_certificates(dir: &Path) {
    let status = std::process::Command::new(repository_file("deploy/make-certificates.sh"))
        .arg(dir)
        .arg("127.0.0.1")
        .stdout(std::process::Stdio::null())
        .status()
        .expect("deploy/make-certificates.sh runs");
    assert!(status.success(), "deploy/make-certificates.sh failed (it needs openssl)");
}

/// The TLS settings of every session: trust the farm's authority, and where listening, show
/// the host's certificate.
fn tls_settings(certificates: &Path) -> Vec<String> {
    let path = |file: &str| format!("{:?}", certificates.join(file).display().to_string());
    vec![
        format!("transport/link/tls/root_ca_certificate:{}", path("ca.pem")),
        format!("transport/link/tls/listen_certificate:{}", path("127.0.0.1.pem")),
        format!("transport/link/tls/listen_private_key:{}", path("127.0.0.1.key")),
    ]
}

fn with_settings(mut args: Vec<String>, settings: &[String]) -> Vec<String> {
    for setting in settings {
        args.extend(["--cfg".to_owned(), setting.clone()]);
    }
    args
}

/// The known gait's outcome (wall time left out), scored by a worker through a router that
/// listens on `protocol`, everyone authenticated.
async fn score_known_gait(protocol: &str, dir: &Path, settings: &[String]) -> serde_json::Value {
    let mut deployment = Deployment::new().await;
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let endpoint = format!("{protocol}/127.0.0.1:{port}");
    let users = dir.join("users");
    for (file, text) in [
        (users.clone(), format!("robot-sim@{protocol}:r-secret\nworker@w:w-secret\n")),
        (dir.join("robot-sim.credentials"), format!("robot-sim@{protocol}:r-secret\n")),
        (dir.join("worker.credentials"), "worker@w:w-secret\n".to_owned()),
    ] {
        std::fs::write(&file, text).unwrap();
        std::fs::set_permissions(&file, std::os::unix::fs::PermissionsExt::from_mode(0o600)).unwrap();
    }
    let router =
        ["router", "--zenoh-config", &repository_file("deploy/router.json5"), "--listen", &endpoint, "--users"];
    let router: Vec<String> = router.iter().map(|s| s.to_string()).chain([users.display().to_string()]).collect();
    deployment.spawn_alone(protocol, &strs(&with_settings(router, settings)));
    deployment
        .wait_for_log(protocol, Duration::from_secs(20), "the router never served", |l| l.contains("router serving"))
        .await;
    let role = |name: &str| -> Vec<String> {
        let file = repository_file(&format!("deploy/{name}.json5"));
        let credentials = dir.join(format!("{name}.credentials")).display().to_string();
        [name, "--zenoh-config", &file, "--connect", &endpoint, "--credentials", &credentials]
            .iter()
            .map(|s| s.to_string())
            .collect()
    };
    let mut sim = role("robot-sim");
    sim.extend(["--name".into(), protocol.to_owned(), "--robots".into(), "1".into()]);
    deployment.spawn_alone("robot-sim", &strs(&with_settings(sim, settings)));
    let mut worker = role("worker");
    worker.extend(["--job".into(), "known".into(), "--robot".into(), format!("{protocol}-0")]);
    let outcome = deployment.run_alone("worker", &strs(&with_settings(worker, settings))).await;
    let mut outcome: serde_json::Value = serde_json::from_str(outcome.trim()).expect("the worker prints its outcome");
    outcome["wall_s"] = serde_json::Value::Null;
    outcome
}

/// A robot-sim and a worker score the known gait over `protocol` exactly as over tcp, and a
/// session over it that trusts another authority cannot connect.
async fn scores_as_over_tcp_and_keeps_strangers_out(protocol: &str) {
    let dir = tempfile::tempdir().unwrap();
    let certificates = dir.path().join("certificates");
    make_certificates(&certificates);
    let settings = tls_settings(&certificates);
    let encrypted = score_known_gait(protocol, dir.path(), &settings).await;
    let over_tcp = score_known_gait("tcp", dir.path(), &[]).await;
    assert_eq!(encrypted, over_tcp, "the same evaluation over {protocol} and tcp");

    // A router over the protocol, and a session trusting another authority.
    let _deployment = Deployment::new().await;
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let endpoint = format!("{protocol}/127.0.0.1:{port}");
    let router = ConnectArgs {
        mode: Some(Mode::Router),
        listen: vec![endpoint.clone()],
        cfg: settings,
        ..ConnectArgs::default()
    };
    let _router = router.open().await.unwrap_or_else(|e| panic!("a router over {protocol} cannot open: {e}"));
    let stranger_certificates = dir.path().join("stranger");
    make_certificates(&stranger_certificates);
    let stranger = ConnectArgs {
        mode: Some(Mode::Client),
        cfg: tls_settings(&stranger_certificates),
        ..ConnectArgs::connecting_to(endpoint)
    };
    assert!(stranger.open().await.is_err(), "a session over {protocol} that trusts another authority connected");
}

#[cfg(feature = "tls")]
#[tokio::test(flavor = "multi_thread")]
async fn a_farm_over_tls_scores_as_over_tcp_and_strangers_to_its_authority_stay_out() {
    scores_as_over_tcp_and_keeps_strangers_out("tls").await;
}

#[cfg(feature = "quic")]
#[tokio::test(flavor = "multi_thread")]
async fn a_farm_over_quic_scores_as_over_tcp_and_strangers_to_its_authority_stay_out() {
    scores_as_over_tcp_and_keeps_strangers_out("quic").await;
}
