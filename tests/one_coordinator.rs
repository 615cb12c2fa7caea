//! One coordinator per run: a second one for a run already served, by its store or by its
//! name on the network, refuses to start and says who serves it; once the first is gone, the
//! run can be served again.

mod harness;

use harness::Deployment;
use std::time::Duration;

const PATIENCE: Duration = Duration::from_secs(30);

#[tokio::test(flavor = "multi_thread")]
async fn a_second_coordinator_of_a_served_run_refuses_to_start() {
    let mut deployment = Deployment::new().await;
    let dir = tempfile::tempdir().unwrap();
    let (first_dir, other_dir) = (dir.path().join("first"), dir.path().join("other"));
    let (first, other) = (first_dir.to_str().unwrap(), other_dir.to_str().unwrap());
    deployment.spawn("first", &["coordinator", "--run", "shared", "--run-dir", first]);
    deployment
        .wait_for_log("first", PATIENCE, "the first coordinator serves", |log| log.contains("coordinator serving"))
        .await;

    // The same run name on the network, another store.
    deployment.spawn("by-name", &["coordinator", "--run", "shared", "--run-dir", other]);
    assert!(!deployment.wait("by-name", PATIENCE).await, "a second coordinator of run shared started");
    let log = deployment.log("by-name");
    assert!(log.contains("run shared is already served") && log.contains("gaitfarm/run/shared/alive"), "{log}");

    // The same store under another name.
    deployment.spawn("by-store", &["coordinator", "--run", "elsewhere", "--run-dir", first, "--resume"]);
    assert!(!deployment.wait("by-store", PATIENCE).await, "a second coordinator of the same store started");
    let log = deployment.log("by-store");
    let pid = std::fs::read_to_string(first_dir.join("coordinator.lock")).unwrap();
    assert!(log.contains("already served by another coordinator") && log.contains(pid.trim()), "{log}");

    // The first gone (killed, as a crash would), the run is served again at once.
    deployment.kill("first");
    deployment.spawn("again", &["coordinator", "--run", "shared", "--run-dir", first, "--resume"]);
    deployment
        .wait_for_log("again", PATIENCE, "the run is served again", |log| log.contains("coordinator serving"))
        .await;
}
