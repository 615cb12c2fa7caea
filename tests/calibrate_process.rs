//! `gaitfarm calibrate` as a process: killed part-way, `--resume` ends with exactly the table
//! an uninterrupted calibration makes, and so does a calibration whose measurements are jobs
//! on a farm of worker processes, even one whose robot-sim and a worker are killed part-way.

mod harness;

use gaitfarm_coordinator::calibration::store::CalibrationStore;
use harness::Deployment;
use std::time::Duration;

const PLAN: &str = r#"{"first_pass_speeds": [0.2, 0.4, 0.6], "iterations": 1,
    "headings": [{"walk": {"direction": 0, "declination": 2}}, {"turn": {"left": true}}]}"#;

#[tokio::test(flavor = "multi_thread")]
async fn a_killed_calibration_resumes_to_the_same_table() {
    let mut deployment = Deployment::new().await;
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan.json");
    std::fs::write(&plan, PLAN).unwrap();
    let (whole, parts) = (dir.path().join("whole"), dir.path().join("parts"));
    let args = |run: &std::path::Path| {
        vec![
            "calibrate".to_owned(),
            "--plan".into(),
            plan.display().to_string(),
            "--run-dir".into(),
            run.display().to_string(),
        ]
    };
    let whole_args = args(&whole);
    deployment.spawn_alone("whole", &whole_args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(deployment.wait("whole", Duration::from_secs(240)).await, "the calibration failed");

    let part_args = args(&parts);
    deployment.spawn_alone("parts", &part_args.iter().map(String::as_str).collect::<Vec<_>>());
    // Killed once eight of the 18 measurements (6 sweeps, then 2 rounds of 6) are stored.
    let store = parts.join("calibration.sqlite");
    let deadline = tokio::time::Instant::now() + Duration::from_secs(240);
    while CalibrationStore::open(&store).and_then(|s| s.measurements()).map_or(0, |m| m.len()) < 8 {
        assert!(tokio::time::Instant::now() < deadline, "the calibration measured nothing");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    deployment.kill("parts");
    let resume = ["calibrate", "--resume", "--run-dir", parts.to_str().unwrap()];
    deployment.spawn_alone("resumed", &resume);
    assert!(deployment.wait("resumed", Duration::from_secs(240)).await, "the resumed calibration failed");
    assert!(deployment.log("resumed").contains("already made"));

    let table = |run: &std::path::Path| std::fs::read_to_string(run.join("calibration.json")).unwrap();
    assert_eq!(table(&parts), table(&whole));
    let measured = CalibrationStore::open(&store).unwrap().measurements().unwrap();
    assert_eq!(measured.len(), 18, "every measurement once");

    // The same on a farm: the measurements leased to two worker processes over zenoh.
    let farmed = dir.path().join("farmed");
    let mut farm_args = args(&farmed);
    farm_args.extend(["--farm".into(), "--workers".into(), "2".into(), "--listen".into(), harness::free_endpoint()]);
    deployment.spawn_alone("farmed", &farm_args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(deployment.wait("farmed", Duration::from_secs(240)).await, "the calibration on the farm failed");
    assert_eq!(table(&farmed), table(&whole), "a farm measures exactly what threads measure");
    let workers = std::fs::read_to_string(farmed.join("logs").join("worker-0.log")).unwrap();
    assert!(workers.contains("measuring"), "the workers did the measuring");
    // And the calibration on the farm reduced the error of its points.
    let log = deployment.log("farmed");
    let error = |round: &str| -> f64 {
        let line = log.lines().find(|l| l.starts_with(&format!("round {round}: mean speed error "))).unwrap();
        line.split_whitespace().nth(5).unwrap().parse().unwrap()
    };
    assert!(error("1") < 0.8 * error("0"), "round 0 {} -> round 1 {}", error("0"), error("1"));

    // And a farm that loses its robot-sim and a worker part-way heals as `gaitfarm farm`
    // does: both are started again, and the calibration ends with the same table.
    let healed = dir.path().join("healed");
    let mut heal_args = args(&healed);
    heal_args.extend(["--farm".into(), "--workers".into(), "2".into(), "--listen".into(), harness::free_endpoint()]);
    deployment.spawn_alone("healed", &heal_args.iter().map(String::as_str).collect::<Vec<_>>());
    let store = healed.join("calibration.sqlite");
    let deadline = tokio::time::Instant::now() + Duration::from_secs(240);
    while CalibrationStore::open(&store).and_then(|s| s.measurements()).map_or(0, |m| m.len()) < 4 {
        assert!(tokio::time::Instant::now() < deadline, "the farm measured nothing");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    for child in ["robot-sim", "worker-0"] {
        let pid = std::fs::read_to_string(healed.join("logs").join(format!("{child}.pid"))).unwrap();
        let pid: i32 = pid.trim().parse().unwrap();
        // SAFETY: kill(2) on a process of this test's own farm.
        assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0, "{child} ({pid}) is killed");
    }
    assert!(deployment.wait("healed", Duration::from_secs(240)).await, "the healed calibration failed");
    assert!(deployment.log("healed").contains("children restarted: "), "{}", deployment.log("healed"));
    assert_eq!(table(&healed), table(&whole), "a farm that lost two children measures what threads measure");
    let measured = CalibrationStore::open(&store).unwrap().measurements().unwrap();
    assert_eq!(measured.len(), 18, "every measurement once");
}
