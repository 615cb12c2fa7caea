//! The coordinator, robot-sim and workers as separate processes over real zenoh sessions:
//! the store holds exactly the expected evaluations, crashes lose and double nothing, and the
//! results do not depend on the number of workers or on a coordinator restart.

mod harness;

use gaitfarm_coordinator::evolution::store::Store;
use gaitfarm_protocol::run_stream::CommittedEvaluation;
use harness::{Deployment, run_results as results};
use std::path::PathBuf;
use std::time::Duration;

const RUN_TIMEOUT: Duration = Duration::from_secs(240);

/// A run directory and, unless `population` is the paper's, a configuration file in it.
fn run_dir(population: usize) -> (tempfile::TempDir, PathBuf, Vec<String>) {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let mut args = vec!["--run-dir".to_owned(), run.display().to_string()];
    if population != 10 {
        let config = dir.path().join("config.json");
        std::fs::write(&config, format!(r#"{{"ga": {{"population": {population}}}}}"#)).unwrap();
        args.extend(["--config".to_owned(), config.display().to_string()]);
    }
    (dir, run, args)
}

/// Starts a coordinator, a robot-sim with `workers` robots and the workers.
async fn farm(deployment: &mut Deployment, workers: usize, coordinator_args: &[String], extra: &[&str]) {
    let mut args: Vec<&str> = vec!["coordinator"];
    args.extend(coordinator_args.iter().map(String::as_str));
    args.extend_from_slice(extra);
    deployment.spawn("coordinator", &args);
    deployment.robot_sim("sim", workers, &[]).await;
    for i in 0..workers {
        let (name, robot) = (format!("w{i}"), format!("sim-{i}"));
        deployment.spawn(&name, &["worker", "--name", &name, "--robot", &robot]);
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn two_workers_run_two_generations_and_a_late_watcher_sees_every_evaluation_once() {
    let mut deployment = Deployment::new().await;
    let evaluations = deployment.router.declare_subscriber("gaitfarm/run/main/evaluations").await.unwrap();
    let (_dir, run, args) = run_dir(10);
    farm(&mut deployment, 2, &args, &["--generations", "2", "--seed", "11"]).await;
    // The watcher joins once three evaluations are committed: those come from the history.
    for _ in 0..3 {
        tokio::time::timeout(RUN_TIMEOUT, evaluations.recv_async()).await.unwrap().unwrap();
    }
    let watched = deployment.run("watch", &["watch", "--json"]).await;
    assert!(deployment.wait("coordinator", RUN_TIMEOUT).await, "the coordinator failed");
    for worker in ["w0", "w1"] {
        assert!(deployment.wait(worker, Duration::from_secs(20)).await, "{worker} did not end with the run");
    }

    // Ten individuals of each population, then five offspring of each.
    let store = Store::open(&run.join("run.sqlite")).unwrap();
    let stored = store.evaluations_from(0).unwrap();
    let mut expected: Vec<String> = (0..10).map(|i| format!("g0-f{i}-b{i}")).collect();
    expected.extend((10..15).map(|i| format!("g1-f{i}-b{i}")));
    let mut jobs: Vec<String> = stored.iter().map(|e| e.job_id.clone()).collect();
    jobs.sort();
    expected.sort();
    assert_eq!(jobs, expected);
    assert!(stored.iter().all(|e| e.attempts == 1 && e.outcome.backward.is_some()));
    for population in ["forward", "backward"] {
        let individuals = store.individuals(population).unwrap();
        assert_eq!(individuals.len(), 15, "{population}");
        assert_eq!(individuals.iter().filter(|i| i.generation == 1).count(), 5);
    }
    assert_eq!(store.generations().unwrap().len(), 4);
    assert!(run.join("best-forward.json").exists() && run.join("best-backward.json").exists());

    // The watcher printed every committed evaluation exactly once, in order, then the status.
    let lines: Vec<serde_json::Value> = watched.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let seen: Vec<CommittedEvaluation> =
        lines.iter().filter_map(|l| l.get("evaluation")).map(|e| serde_json::from_value(e.clone()).unwrap()).collect();
    assert_eq!(seen, stored);
    assert_eq!(lines.iter().filter(|l| l.get("generation").is_some()).count(), 4);
    assert_eq!(lines.last().unwrap()["status"]["state"], "finished");
}

#[tokio::test(flavor = "multi_thread")]
async fn a_worker_killed_mid_evaluation_has_its_job_reissued() {
    let mut deployment = Deployment::new().await;
    let (_dir, run, args) = run_dir(4);
    farm(&mut deployment, 2, &args, &["--generations", "2", "--seed", "5"]).await;
    // Kill w0 while it holds a lease: it has started more evaluations than it finished.
    let holds_second_lease = |log: &str| {
        let started = log.matches("evaluating").count();
        started >= 2 && started > log.matches("result committed").count()
    };
    deployment.wait_for_log("w0", RUN_TIMEOUT, "w0 never started a second evaluation", holds_second_lease).await;
    deployment.kill("w0");
    assert!(deployment.wait("coordinator", RUN_TIMEOUT).await, "the coordinator failed");

    let store = Store::open(&run.join("run.sqlite")).unwrap();
    let stored = store.evaluations_from(0).unwrap();
    // 4 + 2 evaluations, none missing, none twice, and the killed worker's job done again.
    assert_eq!(stored.len(), 6);
    let mut jobs: Vec<&str> = stored.iter().map(|e| e.job_id.as_str()).collect();
    jobs.sort();
    jobs.dedup();
    assert_eq!(jobs.len(), 6);
    assert!(stored.iter().any(|e| e.attempts == 2 && e.worker == "w1"), "{stored:#?}");
    assert!(deployment.log("coordinator").contains("worker vanished"));
}

#[tokio::test(flavor = "multi_thread")]
async fn a_frozen_worker_loses_its_lease_and_its_late_result_is_ignored() {
    let mut deployment = Deployment::new().await;
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let config = dir.path().join("config.json");
    std::fs::write(&config, r#"{"ga": {"population": 4}, "lease_s": 3.0}"#).unwrap();
    let args = ["--run-dir", run.to_str().unwrap(), "--config", config.to_str().unwrap(), "--generations", "2"];
    let args: Vec<String> = args.iter().map(|a| a.to_string()).collect();
    farm(&mut deployment, 2, &args, &[]).await;
    // Freeze w0 while it holds a lease: its liveliness stays (the link lease is 10 s), so only
    // the 3 s job deadline can take the job back.
    let holds_lease = |log: &str| log.matches("evaluating").count() > log.matches("result committed").count();
    deployment.wait_for_log("w0", RUN_TIMEOUT, "w0 never started an evaluation", holds_lease).await;
    deployment.signal("w0", libc::SIGSTOP);
    let log = deployment.log("w0");
    let job = log.rsplit("evaluating job=").next().and_then(|rest| rest.split_whitespace().next()).unwrap().to_owned();
    // The deadline passes and w1 is given the same job.
    let leased_again = |log: &str| log.contains(&format!("evaluating job={job} "));
    deployment.wait_for_log("w1", RUN_TIMEOUT, "the job was never leased again", leased_again).await;
    assert!(deployment.log("coordinator").contains("leases expired"));
    // Thawed, w0 finishes too: two results for one job, of which one is recorded.
    deployment.signal("w0", libc::SIGCONT);
    assert!(deployment.wait("coordinator", RUN_TIMEOUT).await, "the coordinator failed");
    let stored = Store::open(&run.join("run.sqlite")).unwrap().evaluations_from(0).unwrap();
    let mut jobs: Vec<&str> = stored.iter().map(|e| e.job_id.as_str()).collect();
    jobs.sort();
    jobs.dedup();
    assert_eq!((stored.len(), jobs.len()), (6, 6));
    let duplicate = |name: &str| deployment.log(name).contains("the job was already recorded");
    assert!(duplicate("w0") || duplicate("w1"), "one of the two results for the job was the duplicate");
    assert!(stored.iter().any(|e| e.attempts == 2));
}

#[tokio::test(flavor = "multi_thread")]
async fn a_coordinator_killed_and_resumed_ends_like_an_uninterrupted_run() {
    let reference = {
        let mut deployment = Deployment::new().await;
        let (_dir, run, args) = run_dir(4);
        farm(&mut deployment, 2, &args, &["--generations", "3", "--seed", "9"]).await;
        assert!(deployment.wait("coordinator", RUN_TIMEOUT).await);
        results(&run)
    };

    let mut deployment = Deployment::new().await;
    let evaluations = deployment.router.declare_subscriber("gaitfarm/run/main/evaluations").await.unwrap();
    let (_dir, run, args) = run_dir(4);
    farm(&mut deployment, 2, &args, &["--generations", "3", "--seed", "9"]).await;
    // Killed in the middle of the second generation (jobs 5 and 6 of 8).
    for _ in 0..5 {
        tokio::time::timeout(RUN_TIMEOUT, evaluations.recv_async()).await.unwrap().unwrap();
    }
    deployment.kill("coordinator");
    let resume = ["--run-dir".to_owned(), run.display().to_string(), "--resume".to_owned()];
    let mut args: Vec<&str> = vec!["coordinator"];
    args.extend(resume.iter().map(String::as_str));
    deployment.spawn("coordinator", &args);
    assert!(deployment.wait("coordinator", RUN_TIMEOUT).await, "the resumed coordinator failed");

    let resumed = results(&run);
    assert_eq!(resumed.1.len(), 8);
    assert_eq!(resumed, reference, "the resumed run must end exactly as the uninterrupted one");
}

/// Each optimizer's stored state at the end of the run in `run`.
fn stored_optimizers(run: &std::path::Path) -> serde_json::Value {
    let store = Store::open(&run.join("run.sqlite")).unwrap();
    let state: serde_json::Value = serde_json::from_str(&store.database().meta("state").unwrap().unwrap()).unwrap();
    state["optimizers"].clone()
}

#[tokio::test(flavor = "multi_thread")]
async fn every_optimizer_resumed_after_a_sigkilled_coordinator_ends_like_an_uninterrupted_run() {
    // Small batches, three generations: 13, 13 and 12 evaluations. The GA's own test is above.
    let optimizers = [
        r#"{"method": "cmaes", "population": 4}"#,
        r#"{"method": "policy-gradient", "perturbations": 4}"#,
        r#"{"method": "hill-climber", "children": 3}"#,
    ];
    for optimizer in optimizers {
        let dir = tempfile::tempdir().unwrap();
        let config = dir.path().join("config.json");
        std::fs::write(&config, format!(r#"{{"optimizer": {optimizer}, "generations": 3, "seed": 12}}"#)).unwrap();
        let args = |run: &std::path::Path| {
            ["--run-dir", run.to_str().unwrap(), "--config", config.to_str().unwrap()].map(String::from).to_vec()
        };
        let reference_run = dir.path().join("reference");
        {
            let mut deployment = Deployment::new().await;
            farm(&mut deployment, 2, &args(&reference_run), &[]).await;
            assert!(deployment.wait("coordinator", RUN_TIMEOUT).await, "{optimizer}: the coordinator failed");
        }
        let run = dir.path().join("killed");
        let mut deployment = Deployment::new().await;
        let evaluations = deployment.router.declare_subscriber("gaitfarm/run/main/evaluations").await.unwrap();
        farm(&mut deployment, 2, &args(&run), &[]).await;
        // Killed in the second generation.
        for _ in 0..7 {
            tokio::time::timeout(RUN_TIMEOUT, evaluations.recv_async()).await.unwrap().unwrap();
        }
        deployment.kill("coordinator");
        deployment.spawn("coordinator", &["coordinator", "--run-dir", run.to_str().unwrap(), "--resume"]);
        assert!(deployment.wait("coordinator", RUN_TIMEOUT).await, "{optimizer}: the resumed coordinator failed");

        let (resumed, reference) = (results(&run), results(&reference_run));
        assert!(resumed.1.len() >= 10, "{optimizer}: {} evaluations", resumed.1.len());
        assert_eq!(resumed, reference, "{optimizer}: the resumed run must end exactly as the uninterrupted one");
        assert_eq!(stored_optimizers(&run), stored_optimizers(&reference_run), "{optimizer}");
        assert!(stored_optimizers(&run).as_array().is_some_and(|o| o.len() == 2), "{optimizer}: one per population");
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn one_worker_and_three_workers_give_identical_results() {
    let mut outcomes = Vec::new();
    for workers in [1, 3] {
        let mut deployment = Deployment::new().await;
        let (_dir, run, args) = run_dir(4);
        farm(&mut deployment, workers, &args, &["--generations", "2", "--seed", "21"]).await;
        assert!(deployment.wait("coordinator", RUN_TIMEOUT).await);
        let store = Store::open(&run.join("run.sqlite")).unwrap();
        let names: std::collections::BTreeSet<String> =
            store.evaluations_from(0).unwrap().into_iter().map(|e| e.worker).collect();
        assert_eq!(names.len(), workers, "every worker took part: {names:?}");
        outcomes.push(results(&run));
    }
    assert_eq!(outcomes[0], outcomes[1]);
}

#[tokio::test(flavor = "multi_thread")]
async fn bad_input_to_the_coordinator_is_refused_with_a_reason() {
    let mut deployment = Deployment::new().await;
    let (_dir, run, args) = run_dir(4);
    let mut coordinator: Vec<&str> = vec!["coordinator"];
    coordinator.extend(args.iter().map(String::as_str));
    deployment.spawn("coordinator", &coordinator);
    let client = deployment.client("prober").await;
    let alive = tokio::time::timeout(Duration::from_secs(20), async {
        loop {
            let replies = client.session.liveliness().get("gaitfarm/run/main/alive").await.unwrap();
            if replies.recv_async().await.is_ok() {
                break;
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    });
    alive.await.expect("the coordinator serves");
    // Garbage on the lease key: an error reply that says what is wrong.
    let replies = client.session.get("gaitfarm/run/main/lease/prober").payload(vec![0u8, 1, 2]).await.unwrap();
    let reply = replies.recv_async().await.unwrap();
    let error = String::from_utf8_lossy(&reply.result().unwrap_err().payload().to_bytes()).into_owned();
    assert!(error.contains("malformed request"), "{error}");
    // A result for a job that does not exist: refused, nothing stored.
    use gaitfarm_protocol::coordinator_to_worker::ResultReply;
    use gaitfarm_protocol::worker_to_coordinator::{JobResult, TaskOutcome};
    let fake: CommittedEvaluation = serde_json::from_value(serde_json::json!({
        "seq": 0, "job_id": "g7-f1-b1", "generation": 7, "forward_id": 1, "backward_id": 1, "worker": "x",
        "attempts": 1, "outcome": {"forward": {"xdot_mm_s": 1.0, "dy_mm": 1.0, "dphi_rad": 0.0, "zddot": 0.0,
        "p_blind": 0.0, "fitness": 1e9, "frames": 1, "seconds": 1.0}, "backward": null, "combined": 1e9,
        "aborted": null, "frames": 1, "simulated_s": 1.0, "wall_s": 1.0}
    }))
    .unwrap();
    let result = JobResult {
        worker: gaitfarm_protocol::ClientId::new("prober").unwrap(),
        job_id: fake.job_id.clone(),
        lease: 1,
        outcome: TaskOutcome::Evaluated(fake.outcome.clone()),
    };
    let reply: ResultReply = gaitfarm_net::connect::call(
        &client.session,
        "gaitfarm/run/main/result/prober",
        &result,
        Duration::from_secs(5),
    )
    .await
    .unwrap();
    assert!(matches!(reply, ResultReply::Refused { ref reason } if reason.contains("not a job")), "{reply:?}");
    // A real job, leased, with a NaN in its outcome: refused too.
    use gaitfarm_protocol::coordinator_to_worker::LeaseReply;
    use gaitfarm_protocol::worker_to_coordinator::LeaseRequest;
    let request = LeaseRequest { worker: result.worker.clone() };
    let lease: LeaseReply<gaitfarm_worker::evaluation::Settings> = gaitfarm_net::connect::call(
        &client.session,
        "gaitfarm/run/main/lease/prober",
        &request,
        Duration::from_secs(10),
    )
    .await
    .unwrap();
    let LeaseReply::Job(lease) = lease else { panic!("no job leased: {lease:?}") };
    let mut nan = result.clone();
    nan.job_id = lease.job_id.clone();
    nan.lease = lease.lease;
    let mut outcome = fake.outcome.clone();
    outcome.forward.dy_mm = f64::NAN;
    nan.outcome = TaskOutcome::Evaluated(outcome);
    let reply: ResultReply =
        gaitfarm_net::connect::call(&client.session, "gaitfarm/run/main/result/prober", &nan, Duration::from_secs(5))
            .await
            .unwrap();
    assert!(matches!(reply, ResultReply::Refused { ref reason } if reason.contains("NaN")), "{reply:?}");
    deployment.kill("coordinator");
    assert_eq!(Store::open(&run.join("run.sqlite")).unwrap().evaluation_count().unwrap(), 0);
}

/// The processes whose command line mentions `needle`, this test's own aside.
fn processes_mentioning(needle: &str) -> Vec<String> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let pid = entry.file_name().to_string_lossy().into_owned();
        if pid.parse::<u32>().is_err() || pid == std::process::id().to_string() {
            continue;
        }
        if let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) {
            let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
            if cmdline.contains(needle) {
                found.push(format!("{pid}: {cmdline}"));
            }
        }
    }
    found
}

#[tokio::test(flavor = "multi_thread")]
async fn ctrl_c_stops_the_whole_farm_and_resume_finishes_the_run() {
    let mut deployment = Deployment::new().await;
    let (_dir, run, mut args) = run_dir(4);
    let listen = harness::free_endpoint();
    args.extend(["--listen".to_owned(), listen.clone(), "--generations".to_owned(), "2".to_owned()]);
    let mut farm: Vec<&str> = vec!["farm", "--json"];
    farm.extend(args.iter().map(String::as_str));
    deployment.spawn_alone("farm", &farm);
    // Interrupted once two evaluations are committed.
    let two_committed = |log: &str| log.matches("{\"evaluation\"").count() >= 2;
    deployment.wait_for_log("farm", RUN_TIMEOUT, "the farm committed nothing", two_committed).await;
    deployment.interrupt("farm");
    assert!(deployment.wait("farm", Duration::from_secs(30)).await, "an interrupted farm exits 0");
    // No child is left behind: every farm process named the farm's endpoint.
    let deadline = tokio::time::Instant::now() + Duration::from_secs(10);
    while !processes_mentioning(&listen).is_empty() {
        assert!(tokio::time::Instant::now() < deadline, "orphans: {:?}", processes_mentioning(&listen));
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let before = Store::open(&run.join("run.sqlite")).unwrap().evaluation_count().unwrap();
    assert!((2..6).contains(&before), "{before} evaluations before the interruption");

    let resume = ["farm", "--json", "--resume", "--run-dir", run.to_str().unwrap(), "--listen", &listen];
    deployment.spawn_alone("resumed", &resume);
    assert!(deployment.wait("resumed", RUN_TIMEOUT).await, "the resumed farm failed");
    let store = Store::open(&run.join("run.sqlite")).unwrap();
    assert_eq!(store.evaluation_count().unwrap(), 6, "4 + 2 evaluations, none lost or doubled");
    assert!(deployment.log("resumed").contains("\"state\":\"finished\""));
}
