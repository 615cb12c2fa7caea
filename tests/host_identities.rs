//! Identities down to the host: a router given a users file of `worker@HOST`, `robot-sim@HOST`
//! and `router@SITE` users lets each act only under its own names. Real processes (`gaitfarm
//! router`, `gaitfarm coordinator`, and a coordinator that is itself the router) and client
//! sessions with each user's credentials, made by `gaitfarm credentials add`: every refusal
//! beside the same thing done by the rightful user, which goes through; and a second site's
//! router, linked on the router interface, carrying its worker's lease.

mod harness;

use gaitfarm_net::connect::{ConnectArgs, Mode, RpcError, call};
use gaitfarm_protocol::coordinator_to_worker::LeaseReply;
use gaitfarm_protocol::worker_to_coordinator::LeaseRequest;
use gaitfarm_protocol::{ClientId, RunId, keys};
use gaitfarm_worker::evaluation::Settings;
use harness::{Deployment, free_endpoint, repository_file};
use std::collections::BTreeSet;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use zenoh::Session;

const PATIENCE: Duration = Duration::from_secs(30);
const SHORT: Duration = Duration::from_secs(2);
const USERS: [(&str, Option<&str>); 6] = [
    ("coordinator", None),
    ("watcher", None),
    ("worker", Some("a")),
    ("worker", Some("b")),
    ("robot-sim", Some("s")),
    ("router", Some("site2")),
];

/// Makes every user with `gaitfarm credentials add`, as deploy/README.md says.
async fn make_users(deployment: &Deployment, dir: &Path) -> String {
    let users = dir.join("users").display().to_string();
    let out = dir.display().to_string();
    for (role, host) in USERS {
        let mut args = vec!["credentials", "add", role];
        args.extend(host);
        args.extend(["--users", &users, "--out", &out]);
        let said = deployment.run_alone("credentials", &args).await;
        assert!(said.contains("restart the router"), "{said}");
    }
    users
}

async fn session(endpoint: &str, dir: &Path, user: &str) -> Session {
    let credentials = Some(dir.join(format!("{user}.credentials")));
    ConnectArgs { mode: Some(Mode::Client), credentials, ..ConnectArgs::connecting_to(endpoint) }
        .open()
        .await
        .unwrap_or_else(|e| panic!("{user} cannot connect: {e}"))
}

async fn lease(session: &Session, worker: &str) -> Result<LeaseReply<Settings>, RpcError> {
    lease_as(session, worker, worker).await
}

/// A lease asked on `key_worker`'s key by a message that names `claimed`.
async fn lease_as(session: &Session, key_worker: &str, claimed: &str) -> Result<LeaseReply<Settings>, RpcError> {
    let request = LeaseRequest { worker: ClientId::new(claimed).unwrap() };
    let key = keys::run_lease(&RunId::new("main").unwrap(), &ClientId::new(key_worker).unwrap());
    call(session, &key, &request, SHORT).await
}

fn coordinator_args<'a>(run: &'a str, config: &'a str) -> Vec<&'a str> {
    vec!["coordinator", "--run-dir", run, "--config", config, "--generations", "1"]
}

/// A run configuration of four individuals, as a path for an argument.
fn small_run_config(dir: &Path) -> String {
    let config = dir.join("config.json");
    std::fs::write(&config, r#"{"ga": {"population": 4}}"#).unwrap();
    config.display().to_string()
}

/// Starts a coordinator of run main as a client of the router at `endpoint`, with its
/// credentials, and waits until it serves.
async fn start_coordinator(deployment: &mut Deployment, dir: &Path, config: &str, endpoint: &str) {
    let run = dir.join("run").display().to_string();
    let credentials = dir.join("coordinator.credentials").display().to_string();
    let mut coordinator = coordinator_args(&run, config);
    coordinator.extend(["--mode", "client", "--connect", endpoint, "--credentials", &credentials]);
    deployment.spawn_alone("coordinator", &coordinator);
    deployment
        .wait_for_log("coordinator", PATIENCE, "the coordinator serves", |log| log.contains("coordinator serving"))
        .await;
}

#[tokio::test(flavor = "multi_thread")]
async fn each_host_acts_only_under_its_own_names() {
    let mut deployment = Deployment::new().await;
    let dir = tempfile::tempdir().unwrap();
    let users = make_users(&deployment, dir.path()).await;
    let config = small_run_config(dir.path());

    let endpoint = free_endpoint();
    deployment.spawn_alone("router", &["router", "--listen", &endpoint, "--users", &users]);
    deployment.wait_for_log("router", PATIENCE, "the router serves", |log| log.contains("router serving")).await;
    start_coordinator(&mut deployment, dir.path(), &config, &endpoint).await;

    let watcher = session(&endpoint, dir.path(), "watcher").await;
    let worker_a = session(&endpoint, dir.path(), "worker@a").await;
    let robot_sim = session(&endpoint, dir.path(), "robot-sim@s").await;
    let router_user = session(&endpoint, dir.path(), "router@site2").await;

    // Fitness: worker a publishes as a-0 and as b-0; the watcher hears a-0 only.
    let heard = Arc::new(Mutex::new(BTreeSet::new()));
    let into = heard.clone();
    let _fitness = watcher
        .declare_subscriber("gaitfarm/worker/*/fitness")
        .callback(move |sample| {
            into.lock().unwrap().insert(sample.key_expr().as_str().to_owned());
        })
        .await
        .unwrap();
    // Liveliness: worker a announces itself as a-0 and as b-0.
    let _own = worker_a.liveliness().declare_token("gaitfarm/client/a-0/alive").await.unwrap();
    let _stolen = worker_a.liveliness().declare_token("gaitfarm/client/b-0/alive").await.unwrap();
    // Robots: robot-sim s serves s-0 and t-0.
    let mut robots = Vec::new();
    for robot in ["s-0", "t-0"] {
        let queryable = robot_sim
            .declare_queryable(format!("gaitfarm/robot/{robot}/rpc"))
            .callback(|query| {
                tokio::spawn(async move {
                    let _ = query.reply(query.key_expr().clone(), b"here".to_vec()).await;
                });
            })
            .await
            .unwrap();
        robots.push(queryable);
    }
    tokio::time::sleep(Duration::from_secs(1)).await;
    for name in ["a-0", "b-0"] {
        worker_a.put(format!("gaitfarm/worker/{name}/fitness"), b"{}".to_vec()).await.unwrap();
    }
    router_user.put("gaitfarm/worker/site2-0/fitness", b"{}".to_vec()).await.unwrap();
    tokio::time::sleep(Duration::from_secs(1)).await;
    assert_eq!(
        *heard.lock().unwrap(),
        BTreeSet::from(["gaitfarm/worker/a-0/fitness".to_owned()]),
        "worker a published under another's name"
    );
    let alive = watcher.liveliness().get("gaitfarm/client/*/alive").timeout(SHORT).await.unwrap();
    let mut tokens = BTreeSet::new();
    while let Ok(reply) = alive.recv_async().await {
        if let Ok(sample) = reply.result() {
            tokens.insert(sample.key_expr().as_str().to_owned());
        }
    }
    assert!(tokens.contains("gaitfarm/client/a-0/alive"), "{tokens:?}");
    assert!(!tokens.contains("gaitfarm/client/b-0/alive"), "worker a announced itself as b-0: {tokens:?}");
    for (robot, served) in [("s-0", true), ("t-0", false)] {
        let replies = worker_a.get(format!("gaitfarm/robot/{robot}/rpc")).timeout(SHORT).await.unwrap();
        let answered = replies.recv_async().await.is_ok_and(|reply| reply.result().is_ok());
        assert_eq!(answered, served, "robot-sim s serving {robot}");
    }

    // Leases: worker a gets a job; the router's user and the watcher get no answer.
    assert!(matches!(lease(&worker_a, "a-0").await, Ok(LeaseReply::Job(_))), "worker a cannot lease");
    // Worker a as b-0: on b-0's key the router lets nothing through; on its own key naming
    // b-0, the coordinator refuses it.
    let impostor = lease(&worker_a, "b-0").await;
    assert!(matches!(impostor, Err(RpcError::NoReply { .. })), "worker a leased as b-0: {impostor:?}");
    let impostor = lease_as(&worker_a, "a-2", "b-0").await;
    assert!(matches!(impostor, Ok(LeaseReply::Refused { .. })), "worker a leased as b-0: {impostor:?}");
    // A worker process given a's credentials and b's name says why it gets no job, and stops.
    let credentials = dir.path().join("worker@a.credentials").display().to_string();
    let worker = tokio::process::Command::new(env!("CARGO_BIN_EXE_gaitfarm"))
        .args(["worker", "--name", "b-0", "--connect", &endpoint, "--credentials", &credentials])
        .args(["--mode", "client"])
        .stdin(std::process::Stdio::null())
        .output();
    let worker = tokio::time::timeout(PATIENCE, worker).await.expect("the impostor worker stops").unwrap();
    let said = String::from_utf8_lossy(&worker.stderr);
    assert!(!worker.status.success(), "the impostor worker ran: {said}");
    assert!(said.contains("worker@a's, which lease and hand in only as a or a-*"), "{said}");
    for (who, session) in [("the router user", &router_user), ("the watcher", &watcher)] {
        let refused = lease(session, "a-1").await;
        assert!(matches!(refused, Err(RpcError::NoReply { .. })), "{who} leased a job: {refused:?}");
    }

    // A coordinator that is itself the router applies the same rules.
    let as_router = free_endpoint();
    let run = dir.path().join("run-as-router").display().to_string();
    let coordinator_config = repository_file("deploy/coordinator-router.json5");
    let mut coordinator = coordinator_args(&run, &config);
    coordinator.extend(["--zenoh-config", &coordinator_config, "--listen", &as_router, "--users", &users]);
    deployment.spawn_alone("coordinator-router", &coordinator);
    deployment
        .wait_for_log("coordinator-router", PATIENCE, "it serves", |log| log.contains("coordinator serving"))
        .await;
    let watcher = session(&as_router, dir.path(), "watcher").await;
    let worker_b = session(&as_router, dir.path(), "worker@b").await;
    let refused = lease(&watcher, "b-0").await;
    assert!(
        matches!(refused, Err(RpcError::NoReply { .. })),
        "a watcher leased from the coordinator-router: {refused:?}"
    );
    assert!(matches!(lease(&worker_b, "b-0").await, Ok(LeaseReply::Job(_))), "worker b cannot lease");
}

#[tokio::test(flavor = "multi_thread")]
async fn a_second_sites_router_carries_its_workers_on_the_router_interface() {
    let mut deployment = Deployment::new().await;
    let dir = tempfile::tempdir().unwrap();
    let users = make_users(&deployment, dir.path()).await;
    let config = small_run_config(dir.path());
    // Loopback stands for the tunnel between the sites.
    let (site1, site2) = (free_endpoint(), free_endpoint());
    deployment.spawn_alone("site1", &["router", "--listen", &site1, "--users", &users, "--router-interface", "lo"]);
    deployment.wait_for_log("site1", PATIENCE, "site 1's router serves", |log| log.contains("router serving")).await;
    let router_credentials = dir.path().join("router@site2.credentials").display().to_string();
    let linked = [
        &["router", "--listen", &site2, "--users", &users, "--router-interface", "lo"][..],
        &["--connect", &site1, "--credentials", &router_credentials],
    ]
    .concat();
    deployment.spawn_alone("site2", &linked);
    deployment.wait_for_log("site2", PATIENCE, "site 2's router serves", |log| log.contains("router serving")).await;
    start_coordinator(&mut deployment, dir.path(), &config, &site1).await;
    // A worker at site 2 leases from the coordinator at site 1, through both routers.
    let worker_b = session(&site2, dir.path(), "worker@b").await;
    let mut leased = lease(&worker_b, "b-0").await;
    for _ in 0..10 {
        if matches!(leased, Ok(LeaseReply::Job(_))) {
            break;
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
        leased = lease(&worker_b, "b-0").await;
    }
    assert!(matches!(leased, Ok(LeaseReply::Job(_))), "a worker at the second site cannot lease: {leased:?}");
}
