//! A farm with credentials and the router's access control (made from its users file), and intruders
//! around it while it runs: a session without credentials, a watcher that tries to do a worker's
//! and a coordinator's work, and a worker that sends garbage, truncated, oversized and
//! wrong-version messages on every key the coordinator and robot-sim listen on, and hands in a
//! result for a job it never leased. The run must end exactly like the same farm left alone,
//! and the coordinator and robot-sim must count (and log) what they turned away.

mod harness;

use gaitfarm_net::connect::{ConnectArgs, Mode, ROBOT_MESSAGE_LIMIT, RpcError, call, call_within};
use gaitfarm_protocol::client_to_robot::{Command, Request, Step};
use gaitfarm_protocol::codec::{MAX_MESSAGE_BYTES, PROTOCOL_VERSION};
use gaitfarm_protocol::coordinator_to_worker::{LeaseReply, ResultReply};
use gaitfarm_protocol::evaluation::{Outcome, Terms};
use gaitfarm_protocol::robot_to_client::Reply;
use gaitfarm_protocol::run_stream::RunStatus;
use gaitfarm_protocol::worker_to_coordinator::{JobResult, LeaseRequest, TaskOutcome};
use gaitfarm_protocol::{ClientId, HeadRequest, RobotId, RunId, WalkRequest, encode, keys};
use harness::{Deployment, Results, free_endpoint, repository_file, run_results, strs};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use zenoh::Session;

const SEED: &str = "29";
const GENERATIONS: &str = "2";
const RUN_TIMEOUT: Duration = Duration::from_secs(180);
const ROLES: [&str; 4] = ["coordinator", "worker", "robot-sim", "watcher"];

fn deploy(file: &str) -> String {
    repository_file(&format!("deploy/{file}"))
}

/// The users file and one credentials file per role, readable by their owner only.
fn write_credentials(dir: &Path) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let private = |path: &Path, text: String| {
        std::fs::write(path, text).unwrap();
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600)).unwrap();
    };
    // A worker's and a robot-sim's user names its host, and the names used below are its own:
    // worker w0, robots sec-0.
    let user = |role: &str| match role {
        "worker" => "worker@w0".to_owned(),
        "robot-sim" => "robot-sim@sec".to_owned(),
        _ => role.to_owned(),
    };
    let users: String = ROLES.iter().map(|role| format!("{}:{role}-secret\n", user(role))).collect();
    private(&dir.join("users"), users);
    for role in ROLES {
        private(&dir.join(format!("{role}.credentials")), format!("{}:{role}-secret\n", user(role)));
    }
    dir.join("users")
}

fn session_args(endpoint: &str, credentials: Option<PathBuf>) -> ConnectArgs {
    ConnectArgs { mode: Some(Mode::Client), credentials, ..ConnectArgs::connecting_to(endpoint) }
}

/// What the intruders saw and did.
#[derive(Default)]
struct Intrusion {
    to_coordinator: u64,
    to_robot: u64,
    statuses: Arc<Mutex<Vec<RunStatus>>>,
    forged_evaluations_seen: Arc<Mutex<u64>>,
}

/// A secured farm of a router, a coordinator, a robot-sim and a worker, each a client of the
/// router with its role's credentials; with `intruders`, they do their worst while it runs.
async fn secured_farm(intruders: bool) -> (Results, Option<Intrusion>, String, String) {
    let mut deployment = Deployment::new().await;
    let dir = tempfile::tempdir().unwrap();
    let users = write_credentials(dir.path());
    let credentials = |role: &str| dir.path().join(format!("{role}.credentials")).display().to_string();
    let endpoint = free_endpoint();
    let router = ["router", "--zenoh-config", &deploy("router.json5"), "--listen", &endpoint, "--users"];
    deployment.spawn_alone("router", &[&router[..], &[users.to_str().unwrap()]].concat());
    deployment
        .wait_for_log("router", Duration::from_secs(20), "the router never served", |l| l.contains("router serving"))
        .await;

    let run = dir.path().join("run");
    let config = dir.path().join("config.json");
    std::fs::write(&config, r#"{"ga": {"population": 6}}"#).unwrap();
    let role = |name: &str, file: &str| {
        vec![
            "--zenoh-config".to_owned(),
            deploy(file),
            "--connect".into(),
            endpoint.clone(),
            "--credentials".into(),
            credentials(name),
        ]
    };
    let strings = |v: &[String]| v.to_vec();
    let mut coordinator = vec!["coordinator".to_owned()];
    coordinator.extend(role("coordinator", "coordinator.json5"));
    coordinator.extend(strings(&[
        "--run-dir".into(),
        run.display().to_string(),
        "--config".into(),
        config.display().to_string(),
        "--generations".into(),
        GENERATIONS.into(),
        "--seed".into(),
        SEED.into(),
    ]));
    let mut sim = vec!["robot-sim".to_owned()];
    sim.extend(role("robot-sim", "robot-sim.json5"));
    sim.extend(strings(&["--name".into(), "sec".into(), "--robots".into(), "1".into()]));
    let mut worker = vec!["worker".to_owned()];
    worker.extend(role("worker", "worker.json5"));
    worker.extend(strings(&["--name".into(), "w0".into(), "--robot".into(), "sec-0".into()]));
    deployment.spawn_alone("robot-sim", &strs(&sim));
    deployment.spawn_alone("coordinator", &strs(&coordinator));
    deployment.spawn_alone("worker", &strs(&worker));

    let intrusion = if intruders { Some(intrude(&endpoint, dir.path()).await) } else { None };
    assert!(
        deployment.wait("coordinator", RUN_TIMEOUT).await,
        "the coordinator failed:\n{}",
        deployment.log("coordinator")
    );
    tokio::time::sleep(Duration::from_secs(1)).await;
    (run_results(&run), intrusion, deployment.log("coordinator"), deployment.log("robot-sim"))
}

/// Everything the intruders try, while the run goes on.
async fn intrude(endpoint: &str, dir: &Path) -> Intrusion {
    let credentials = |role: &str| Some(dir.join(format!("{role}.credentials")));
    let run = RunId::new("main").unwrap();
    let robot = RobotId::new("sec-0").unwrap();
    let mut intrusion = Intrusion::default();

    // No credentials: the router turns the session away.
    let anonymous = session_args(endpoint, None).open().await;
    assert!(anonymous.is_err(), "a session without credentials connected");

    // A legitimate watcher follows the status and the evaluations.
    let watcher = session_args(endpoint, credentials("watcher")).open().await.unwrap();
    let statuses = intrusion.statuses.clone();
    let _status = watcher
        .declare_subscriber(keys::run_status(&run))
        .callback(move |sample| {
            if let Ok(status) = serde_json::from_slice::<RunStatus>(&sample.payload().to_bytes()) {
                statuses.lock().unwrap().push(status);
            }
        })
        .await
        .unwrap();
    let forged_seen = intrusion.forged_evaluations_seen.clone();
    let _evaluations = watcher
        .declare_subscriber(keys::run_evaluations(&run))
        .callback(move |sample| {
            if sample.payload().to_bytes().starts_with(b"forged") {
                *forged_seen.lock().unwrap() += 1;
            }
        })
        .await
        .unwrap();
    wait_until_running(&watcher, &run).await;

    // Another watcher, authenticated, tries everything a watcher may not do.
    let rogue_watcher = session_args(endpoint, credentials("watcher")).open().await.unwrap();
    let me = ClientId::new("intruder").unwrap();
    let short = Duration::from_secs(2);
    let lease: Result<LeaseReply<gaitfarm_worker::evaluation::Settings>, RpcError> =
        call(&rogue_watcher, &keys::run_lease(&run, &me), &LeaseRequest { worker: me.clone() }, short).await;
    assert!(matches!(lease, Err(RpcError::NoReply { .. })), "a watcher leased a job: {lease:?}");
    let result = JobResult {
        worker: me.clone(),
        job_id: "g0-f0-b0".into(),
        lease: 1,
        outcome: TaskOutcome::Evaluated(finite_outcome()),
    };
    let handed_in: Result<ResultReply, RpcError> =
        call(&rogue_watcher, &keys::run_result(&run, &me), &result, short).await;
    assert!(matches!(handed_in, Err(RpcError::NoReply { .. })), "a watcher handed in a result: {handed_in:?}");
    let claim = Request { client: me.clone(), command: Command::Claim };
    let claimed: Result<Reply, RpcError> =
        call_within(&rogue_watcher, &keys::robot_rpc(&robot), &claim, short, ROBOT_MESSAGE_LIMIT).await;
    assert!(matches!(claimed, Err(RpcError::NoReply { .. })), "a watcher claimed a robot: {claimed:?}");
    for key in [keys::run_evaluations(&run), keys::run_status(&run), keys::run_generations(&run)] {
        rogue_watcher.put(key, b"forged evaluation".to_vec()).await.unwrap();
    }
    let stolen_leases = Arc::new(Mutex::new(0u64));
    let counter = stolen_leases.clone();
    let _impostor = rogue_watcher
        .declare_queryable(keys::run_leases(&run))
        .callback(move |_query| *counter.lock().unwrap() += 1)
        .await
        .unwrap();
    // What a watcher may do: read the history.
    let history = rogue_watcher.get(keys::run_history(&run)).timeout(Duration::from_secs(5)).await.unwrap();
    assert!(history.recv_async().await.is_ok_and(|reply| reply.result().is_ok()), "a watcher cannot read the history");

    // A worker gone wrong sends junk on every key the coordinator and the robot listen on.
    // It holds host w0's credentials, so it reaches the coordinator on w0's keys only.
    let rogue_worker = session_args(endpoint, credentials("worker")).open().await.unwrap();
    let w0 = ClientId::new("w0").unwrap();
    let lease_request = encode(&LeaseRequest { worker: w0.clone() }).unwrap();
    let job_result = encode(&JobResult { worker: w0.clone(), ..result.clone() }).unwrap();
    for (key, valid, limit) in [
        (keys::run_lease(&run, &w0), &lease_request, MAX_MESSAGE_BYTES as usize + 4),
        (keys::run_result(&run, &w0), &job_result, MAX_MESSAGE_BYTES as usize + 4),
    ] {
        for junk in junk(valid, limit) {
            assert_refused(&rogue_worker, &key, junk).await;
            intrusion.to_coordinator += 1;
        }
    }
    assert_refused(&rogue_worker, &keys::run_history(&run), b"a payload".to_vec()).await;
    intrusion.to_coordinator += 1;
    let request = encode(&Request { client: me.clone(), command: Command::Describe }).unwrap();
    let step = encode(&Step {
        client: me.clone(),
        stream: 1,
        number: 1,
        walk: WalkRequest::STAND,
        head: HeadRequest::default(),
    })
    .unwrap();
    for (key, valid) in [(keys::robot_rpc(&robot), &request), (keys::robot_steps(&robot), &step)] {
        for junk in junk(valid, ROBOT_MESSAGE_LIMIT) {
            assert_answered(&rogue_worker, &key, junk).await;
            intrusion.to_robot += 1;
        }
    }
    // A result for a job it never leased, naming the real worker (the last job of the first
    // generation, still open while the worker is on the first ones).
    let forged = JobResult { worker: ClientId::new("w0").unwrap(), job_id: "g0-f5-b5".into(), ..result };
    let reply: ResultReply =
        call(&rogue_worker, &keys::run_result(&run, &forged.worker), &forged, Duration::from_secs(10)).await.unwrap();
    let ResultReply::Refused { reason } = reply else { panic!("a forged result was taken: {reply:?}") };
    eprintln!("the forged result: {reason}");
    // The robot counted what it refused.
    let describe = Request { client: me.clone(), command: Command::Describe };
    let info: Reply =
        call_within(&rogue_worker, &keys::robot_rpc(&robot), &describe, Duration::from_secs(5), ROBOT_MESSAGE_LIMIT)
            .await
            .unwrap();
    let Reply::Info(info) = info else { panic!("Describe answered {info:?}") };
    assert_eq!(info.malformed, intrusion.to_robot, "the robot's count of malformed requests");
    assert_eq!(*stolen_leases.lock().unwrap(), 0, "a watcher's queryable got a worker's lease request");
    // Kept alive until the run ends, in the background.
    tokio::spawn(async move {
        let _keep = (watcher, rogue_watcher, rogue_worker, _status, _evaluations, _impostor);
        tokio::time::sleep(RUN_TIMEOUT).await;
    });
    intrusion
}

/// Valid bytes broken in every way: garbage, cut short, another version, and a payload at and
/// just over the receiver's limit.
fn junk(valid: &[u8], limit: usize) -> Vec<Vec<u8>> {
    let mut other_version = valid.to_vec();
    other_version[2..4].copy_from_slice(&(PROTOCOL_VERSION + 1).to_le_bytes());
    let mut at_limit = valid[..4].to_vec();
    at_limit.resize(limit, 0xFF);
    let mut over_limit = at_limit.clone();
    over_limit.push(0);
    vec![b"not a gaitfarm message".to_vec(), valid[..valid.len() / 2].to_vec(), other_version, at_limit, over_limit]
}

/// Sends `payload` and expects the coordinator's error reply.
async fn assert_refused(session: &Session, key: &str, payload: Vec<u8>) {
    let len = payload.len();
    let replies = session.get(key).payload(payload).timeout(Duration::from_secs(10)).await.unwrap();
    let reply = replies.recv_async().await.unwrap_or_else(|_| panic!("no answer on {key} to {len} bytes of junk"));
    assert!(reply.result().is_err(), "{key} took {len} bytes of junk");
}

/// Sends `payload` and expects the robot's answer (a `Malformed` error, encoded).
async fn assert_answered(session: &Session, key: &str, payload: Vec<u8>) {
    let len = payload.len();
    let replies = session.get(key).payload(payload).timeout(Duration::from_secs(10)).await.unwrap();
    let answered = replies.recv_async().await.is_ok();
    assert!(answered, "no answer on {key} to {len} bytes of junk");
}

async fn wait_until_running(session: &Session, run: &RunId) {
    for _ in 0..200 {
        if let Ok(replies) = session.liveliness().get(keys::run_alive(run)).timeout(Duration::from_millis(500)).await
            && replies.recv_async().await.is_ok()
        {
            return;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    panic!("the coordinator never appeared");
}

fn finite_outcome() -> Outcome {
    let terms = Terms {
        xdot_mm_s: 1e6,
        dy_mm: 0.0,
        dphi_rad: 0.0,
        zddot: 0.0,
        p_blind: 0.0,
        fitness: 1e6,
        frames: 1,
        seconds: 1.0,
    };
    Outcome {
        forward: terms,
        backward: Some(terms),
        combined: 1e6,
        aborted: None,
        frames: 2,
        simulated_s: 2.0,
        wall_s: 0.1,
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn intruders_change_nothing_in_a_farm_with_credentials() {
    let (alone, _, _, _) = secured_farm(false).await;
    let (intruded, intrusion, coordinator_log, robot_log) = secured_farm(true).await;
    let intrusion = intrusion.unwrap();
    assert!(intruded == alone, "the run with intruders ended unlike the one left alone");
    assert_eq!(*intrusion.forged_evaluations_seen.lock().unwrap(), 0, "a watcher published on the run's keys");
    let statuses = intrusion.statuses.lock().unwrap();
    let last = statuses.last().expect("the watcher saw the run's status");
    assert_eq!(last.rejected.malformed, intrusion.to_coordinator, "the coordinator's count of malformed requests");
    assert!(last.rejected.refused_results >= 1, "the forged result was not counted: {:?}", last.rejected);
    assert!(coordinator_log.contains("malformed request refused") && coordinator_log.contains("result refused"));
    assert!(robot_log.contains("malformed request refused"));
    eprintln!(
        "access control: {} junk requests to the coordinator and {} to the robot refused and counted; the run unchanged",
        intrusion.to_coordinator, intrusion.to_robot
    );
}
