//! The Python example follows a real farm's run: `examples/watch.py` with zenoh-python,
//! started before the run, prints every evaluation as it is committed (checked against the
//! store) and stops when the run is finished; on an open farm and on one whose router checks
//! credentials, with a watcher's. Needs a Python with zenoh-python 1.10
//! (`GAITFARM_PYTHON`, default `python3`; `.ci/run` makes a virtual environment).

mod harness;

use gaitfarm_coordinator::evolution::store::Store;
use harness::{Deployment, Prerequisite};
use std::path::Path;
use std::process::Stdio;
use std::time::Duration;

const PATIENCE: Duration = Duration::from_secs(240);

fn python() -> String {
    std::env::var("GAITFARM_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// Why this machine's Python cannot run the example, if it cannot.
fn cannot_run() -> Option<String> {
    let python = python();
    match std::process::Command::new(&python).args(["-c", "import zenoh"]).output() {
        Ok(output) if output.status.success() => None,
        Ok(output) => Some(format!(
            "{python} has no zenoh-python ({}); `pip install eclipse-zenoh==1.10.2` into it, or set GAITFARM_PYTHON to a Python that has it",
            String::from_utf8_lossy(&output.stderr).lines().last().unwrap_or("").trim()
        )),
        Err(error) => {
            Some(format!("cannot run {python}: {error}; set GAITFARM_PYTHON to a Python with eclipse-zenoh==1.10.2"))
        }
    }
}

/// Watches a run from its start: the watcher first, then a coordinator (four individuals, two
/// generations), a robot-sim and a worker, on the deployment's router, or with `secured` (the
/// folder of every role's credentials) each a client of the authenticating router at
/// `endpoint` with its own; checks what the watcher printed against the store.
async fn watch_a_run(deployment: &mut Deployment, dir: &Path, endpoint: &str, secured: Option<&Path>) {
    let printed = dir.join("watch.out");
    let script = harness::repository_file("examples/watch.py");
    let mut args =
        vec![script, "--connect".into(), endpoint.to_owned(), "--run".into(), "main".into(), "--json".into()];
    let credentials = |user: &str| secured.map(|d| d.join(format!("{user}.credentials")).display().to_string());
    if let Some(watcher) = credentials("watcher") {
        args.extend(["--credentials".into(), watcher]);
    }
    let mut watcher = tokio::process::Command::new(python())
        .args(&args)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&printed).unwrap())
        .stderr(std::fs::File::create(dir.join("watch.err")).unwrap())
        .kill_on_drop(true)
        .spawn()
        .unwrap();
    let read = || std::fs::read_to_string(&printed).unwrap_or_default();
    let started = tokio::time::Instant::now();
    while !read().contains("following run main") {
        assert!(started.elapsed() < Duration::from_secs(30), "the watcher did not start: {}", read());
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    // Its subscriptions reach the router before anything is published.
    tokio::time::sleep(Duration::from_secs(1)).await;

    let run = dir.join("run");
    let config = dir.join("config.json");
    std::fs::write(&config, r#"{"ga": {"population": 4}}"#).unwrap();
    let (run_arg, config_arg) = (run.display().to_string(), config.display().to_string());
    let coordinator = ["coordinator", "--run-dir", &run_arg, "--config", &config_arg, "--generations", "2"];
    match secured {
        None => {
            deployment.spawn("coordinator", &coordinator);
            deployment.robot_sim("sim", 1, &[]).await;
            deployment.spawn("w0", &["worker", "--name", "w0", "--robot", "sim-0"]);
        }
        Some(_) => {
            let client = |user: &str| -> Vec<String> {
                let file = credentials(user).unwrap_or_default();
                ["--mode", "client", "--connect", endpoint, "--credentials", &file].map(str::to_owned).to_vec()
            };
            let with = |args: &[&str], user: &str| -> Vec<String> {
                args.iter().map(|a| (*a).to_owned()).chain(client(user)).collect()
            };
            let coordinator = with(&coordinator, "coordinator");
            let sim = with(&["robot-sim", "--name", "s", "--robots", "1"], "robot-sim@s");
            let worker = with(&["worker", "--name", "w-0", "--robot", "s-0"], "worker@w");
            for (name, args) in [("coordinator", coordinator), ("robot-sim", sim), ("w0", worker)] {
                deployment.spawn_alone(name, &args.iter().map(String::as_str).collect::<Vec<_>>());
            }
        }
    }
    // Live: the first evaluation is printed while the run is still going.
    let started = tokio::time::Instant::now();
    while !read().contains("\"evaluations\"") {
        assert!(started.elapsed() < PATIENCE, "the watcher printed no evaluation: {}", read());
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let committed = Store::open(&run.join("run.sqlite")).unwrap().evaluations_from(0).unwrap().len();
    assert!(committed < 6, "the first evaluation was printed only after all {committed} were committed");
    assert!(
        deployment.wait("coordinator", PATIENCE).await,
        "the coordinator failed: {}",
        deployment.log("coordinator")
    );
    let status = tokio::time::timeout(Duration::from_secs(30), watcher.wait()).await;
    let status = status.expect("the watcher stops once the run is finished").unwrap();
    assert!(status.success(), "the watcher failed: {}", std::fs::read_to_string(dir.join("watch.err")).unwrap());

    let lines: Vec<serde_json::Value> =
        read().lines().skip(1).map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l}: {e}"))).collect();
    let seen: Vec<(u64, String)> = lines
        .iter()
        .filter_map(|l| l.get("evaluations"))
        .map(|e| (e["seq"].as_u64().unwrap(), e["job_id"].as_str().unwrap().to_owned()))
        .collect();
    let stored: Vec<(u64, String)> = Store::open(&run.join("run.sqlite"))
        .unwrap()
        .evaluations_from(0)
        .unwrap()
        .into_iter()
        .map(|e| (e.seq, e.job_id))
        .collect();
    assert_eq!(stored.len(), 6, "four individuals, then two offspring");
    assert_eq!(seen, stored, "the watcher printed each committed evaluation once, in order");
    assert!(lines.iter().any(|l| l.get("generations").is_some()), "no generation summary printed");
    let last = lines.last().and_then(|l| l.get("status")).expect("the last line is the status");
    assert_eq!(last["state"], "finished");
}

#[tokio::test(flavor = "multi_thread")]
async fn the_python_watcher_prints_a_live_runs_evaluations_as_committed() {
    if let Some(why) = cannot_run() {
        harness::prerequisite_missing(Prerequisite::Python, &why);
        return;
    }
    let mut deployment = Deployment::new().await;
    let dir = tempfile::tempdir().unwrap();
    let endpoint = deployment.endpoint.clone();
    watch_a_run(&mut deployment, dir.path(), &endpoint, None).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn the_python_watcher_follows_a_run_with_a_watchers_credentials() {
    if let Some(why) = cannot_run() {
        harness::prerequisite_missing(Prerequisite::Python, &why);
        return;
    }
    let mut deployment = Deployment::new().await;
    let dir = tempfile::tempdir().unwrap();
    // Every role's credentials, made as deploy/README.md says; a router that checks them.
    let (users, out) = (dir.path().join("users").display().to_string(), dir.path().display().to_string());
    for (role, host) in [("coordinator", None), ("watcher", None), ("worker", Some("w")), ("robot-sim", Some("s"))] {
        let mut args = vec!["credentials", "add", role];
        args.extend(host);
        args.extend(["--users", &users, "--out", &out]);
        deployment.run_alone("credentials", &args).await;
    }
    let endpoint = harness::free_endpoint();
    deployment.spawn_alone("router", &["router", "--listen", &endpoint, "--users", &users]);
    deployment.wait_for_log("router", PATIENCE, "the router serves", |log| log.contains("router serving")).await;
    watch_a_run(&mut deployment, dir.path(), &endpoint, Some(dir.path())).await;
}
