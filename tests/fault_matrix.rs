//! The fault matrix: `gaitfarm farm` with one of its children killed (SIGKILL) or frozen
//! (SIGSTOP) for longer than zenoh's link lease in the middle of a run. Every case must end
//! with the farm exiting 0, every evaluation recorded exactly once, and the same final
//! populations and outcomes as an undisturbed run of the same seed. docs/reliability.md has
//! the table; `cargo test --release --test fault_matrix -- --nocapture` prints its times.

mod harness;

use gaitfarm_coordinator::evolution::store::Store;
use harness::{Deployment, Results, free_endpoint, run_results};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use tokio::sync::OnceCell;

/// Six individuals and three generations: 6 + 3 + 3 evaluations.
const POPULATION: usize = 6;
const GENERATIONS: u32 = 3;
const EVALUATIONS: usize = 12;
const SEED: u64 = 17;
/// Faults strike once this many evaluations are committed: in the second generation.
const FAULT_AFTER: usize = 7;
/// Longer than zenoh's link lease (10 s): peers take a frozen process for gone.
const FREEZE: Duration = Duration::from_secs(12);
const RUN_TIMEOUT: Duration = Duration::from_secs(400);

#[derive(Debug, Clone, Copy)]
enum Fault {
    Kill,
    Freeze,
}

struct Finished {
    results: Results,
    wall: Duration,
    log: String,
    run: PathBuf,
    _dir: tempfile::TempDir,
}

/// Runs a farm to its end, with `fault` done to the child named first once FAULT_AFTER
/// evaluations are committed.
async fn farm(fault: Option<(&str, Fault)>) -> Finished {
    let mut deployment = Deployment::new().await;
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let config = dir.path().join("config.json");
    std::fs::write(&config, format!(r#"{{"ga": {{"population": {POPULATION}}}}}"#)).unwrap();
    let listen = free_endpoint();
    let (generations, seed) = (GENERATIONS.to_string(), SEED.to_string());
    let args = [
        "farm",
        "--json",
        "--workers",
        "2",
        "--listen",
        &listen,
        "--run-dir",
        run.to_str().unwrap(),
        "--config",
        config.to_str().unwrap(),
        "--generations",
        &generations,
        "--seed",
        &seed,
    ];
    let started = Instant::now();
    deployment.spawn_alone("farm", &args);
    if let Some((child, fault)) = fault {
        let committed = |log: &str| log.matches("{\"evaluation\"").count() >= FAULT_AFTER;
        deployment.wait_for_log("farm", RUN_TIMEOUT, "the farm never got to the fault", committed).await;
        let pid = child_pid(&run, child);
        // Each fault is seen to happen: the process found dead, or found stopped.
        match fault {
            Fault::Kill => {
                signal(pid, libc::SIGKILL);
                assert!(
                    becomes(pid, |state| state.is_none() || state == Some('Z')).await,
                    "{child} ({pid}) survived SIGKILL"
                );
            }
            Fault::Freeze => {
                signal(pid, libc::SIGSTOP);
                assert!(becomes(pid, |state| state == Some('T')).await, "{child} ({pid}) did not stop");
                tokio::time::sleep(FREEZE).await;
                // Still stopped, unless the run ended meanwhile and the farm stopped it for good.
                let state = process_state(pid);
                assert!(matches!(state, Some('T' | 'Z') | None), "{child} ({pid}) ran during its freeze: {state:?}");
                if state == Some('T') {
                    signal(pid, libc::SIGCONT);
                }
            }
        }
    }
    let succeeded = deployment.wait("farm", RUN_TIMEOUT).await;
    let wall = started.elapsed();
    let log = deployment.log("farm");
    assert!(succeeded, "the farm failed; its output:\n{log}\n{}", child_logs(&run));
    Finished { results: run_results(&run), wall, log, run, _dir: dir }
}

/// Every child's log, for a failure's message.
fn child_logs(run: &Path) -> String {
    let mut text = String::new();
    for entry in std::fs::read_dir(run.join("logs")).into_iter().flatten().flatten() {
        if entry.path().extension().is_some_and(|e| e == "log") {
            let log = std::fs::read_to_string(entry.path()).unwrap_or_default();
            text.push_str(&format!("===== {} =====\n{log}\n", entry.path().display()));
        }
    }
    text
}

fn child_pid(run: &Path, child: &str) -> i32 {
    let path = run.join("logs").join(format!("{child}.pid"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.trim().parse().unwrap()
}

fn signal(pid: i32, signal: i32) {
    // SAFETY: kill(2) on a child of the farm this test started; no memory is involved.
    let sent = unsafe { libc::kill(pid, signal) };
    assert_eq!(sent, 0, "kill({pid}, {signal}): {}", std::io::Error::last_os_error());
}

/// A process's state letter from /proc (`R`, `S`, `T` stopped, `Z` a zombie), or `None` once
/// it is gone.
fn process_state(pid: i32) -> Option<char> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name, in parentheses, may hold spaces: the state follows the last ')'.
    stat.rsplit_once(')')?.1.trim_start().chars().next()
}

/// Whether the process's state meets `condition` within a second.
async fn becomes(pid: i32, condition: impl Fn(Option<char>) -> bool) -> bool {
    for _ in 0..100 {
        if condition(process_state(pid)) {
            return true;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    false
}

static UNDISTURBED: OnceCell<(Results, Duration)> = OnceCell::const_new();

async fn undisturbed() -> &'static (Results, Duration) {
    UNDISTURBED
        .get_or_init(|| async {
            let finished = farm(None).await;
            (finished.results, finished.wall)
        })
        .await
}

/// The case's run against the undisturbed one: complete, nothing lost or doubled, the same
/// final populations.
async fn survives(child: &str, fault: Fault) {
    let finished = farm(Some((child, fault))).await;
    let (reference, reference_wall) = undisturbed().await;
    let stored = Store::open(&finished.run.join("run.sqlite")).unwrap().evaluations_from(0).unwrap();
    let mut jobs: Vec<&str> = stored.iter().map(|e| e.job_id.as_str()).collect();
    jobs.sort();
    jobs.dedup();
    assert_eq!((stored.len(), jobs.len()), (EVALUATIONS, EVALUATIONS), "every evaluation once: {jobs:?}");
    assert!(finished.results == *reference, "{child} {fault:?}: the run ended unlike the undisturbed one");
    let summary = finished.log.lines().find(|l| l.starts_with("{\"farm\""));
    let summary =
        summary.unwrap_or_else(|| panic!("{child} {fault:?}: the farm printed no summary line:\n{}", finished.log));
    let restarts = summary.to_owned();
    let summary: serde_json::Value = serde_json::from_str(summary).expect("the farm's summary line is JSON");
    let restarted = summary["farm"]["restarts"].as_object().cloned().expect("the summary counts the restarts");
    let expected: Vec<&str> = match fault {
        Fault::Kill => vec![child],
        Fault::Freeze => vec![],
    };
    let names: Vec<&str> = restarted.keys().map(String::as_str).collect();
    assert!(
        names == expected && restarted.values().all(|n| n == 1),
        "{child} {fault:?}: restarted {restarts}, expected {expected:?} once; the logs:\n{}",
        child_logs(&finished.run)
    );
    eprintln!(
        "fault matrix: {child} {fault:?}: {:.1} s against {:.1} s undisturbed; {restarts}",
        finished.wall.as_secs_f64(),
        reference_wall.as_secs_f64()
    );
}

#[tokio::test(flavor = "multi_thread")]
async fn a_worker_killed() {
    survives("worker-0", Fault::Kill).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn a_worker_frozen() {
    survives("worker-0", Fault::Freeze).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn robot_sim_killed() {
    survives("robot-sim", Fault::Kill).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn robot_sim_frozen() {
    survives("robot-sim", Fault::Freeze).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn the_coordinator_killed() {
    survives("coordinator", Fault::Kill).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn the_coordinator_frozen() {
    survives("coordinator", Fault::Freeze).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn the_router_killed() {
    survives("router", Fault::Kill).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn the_router_frozen() {
    survives("router", Fault::Freeze).await;
}
