//! A role that cannot reach the farm says so: which endpoint, what failed, and that it keeps
//! trying; one that a router refuses for want of credentials says that it is refused.

mod harness;

use harness::{Deployment, free_endpoint};
use std::os::unix::fs::PermissionsExt;
use std::time::Duration;

const PATIENCE: Duration = Duration::from_secs(20);

#[tokio::test(flavor = "multi_thread")]
async fn a_role_says_which_endpoint_it_cannot_reach_and_why() {
    let mut deployment = Deployment::new().await;
    // A port nothing listens on: the one a listener was given a moment ago and closed.
    let nowhere = free_endpoint();
    deployment.spawn_alone("worker", &["worker", "--connect", &nowhere]);
    deployment
        .wait_for_log("worker", PATIENCE, "the worker says it cannot reach the endpoint", |log| {
            log.lines().any(|line| {
                line.contains("cannot reach the farm through this endpoint; still trying")
                    && line.contains(&nowhere)
                    && line.contains("Connection refused")
            })
        })
        .await;
}

#[tokio::test(flavor = "multi_thread")]
async fn a_role_without_credentials_says_it_is_refused() {
    let mut deployment = Deployment::new().await;
    let dir = tempfile::tempdir().unwrap();
    let users = dir.path().join("users");
    std::fs::write(&users, "worker@lab:worker-secret\n").unwrap();
    std::fs::set_permissions(&users, std::fs::Permissions::from_mode(0o600)).unwrap();
    let endpoint = free_endpoint();
    let router = ["router", "--listen", &endpoint, "--users", users.to_str().unwrap()];
    deployment.spawn_alone("router", &router);
    deployment.wait_for_log("router", PATIENCE, "the router serves", |log| log.contains("router serving")).await;
    deployment.spawn_alone("worker", &["worker", "--connect", &endpoint]);
    deployment
        .wait_for_log("worker", PATIENCE, "the worker says it is refused", |log| {
            log.lines().any(|line| line.contains(&endpoint) && line.contains("refused by authentication"))
        })
        .await;
    assert!(!deployment.log("worker").contains("the farm is reached"), "{}", deployment.log("worker"));
}
