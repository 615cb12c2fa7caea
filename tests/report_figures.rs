//! `gaitfarm report` on real runs: every figure drawn from a farm's and a calibration's store,
//! checked for its data (one point per evaluation, one per generation, one per round), and
//! the course figure's replays give the stored outcomes exactly.

mod harness;

use gaitfarm_coordinator::calibration::run::MeasureId;
use gaitfarm_coordinator::calibration::store::CalibrationStore;
use gaitfarm_coordinator::evolution::store::Store;
use harness::{Deployment, strs};
use std::path::Path;
use std::time::Duration;

const TIMEOUT: Duration = Duration::from_secs(300);

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The data points of a plotters SVG: its circles (legends are squares and lines).
fn circles(svg: &str) -> usize {
    svg.matches("<circle").count()
}

fn is_png(path: &Path) -> bool {
    std::fs::read(path).is_ok_and(|bytes| bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.len() > 10_000)
}

#[tokio::test(flavor = "multi_thread")]
async fn a_farm_writes_figures_that_hold_every_evaluation() {
    let mut deployment = Deployment::new().await;
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let config = dir.path().join("config.json");
    std::fs::write(&config, r#"{"ga": {"population": 4}}"#).unwrap();
    let args: Vec<String> =
        ["farm", "--workers", "2", "--simulation", "worker", "--generations", "3", "--seed", "4", "--listen"]
            .iter()
            .map(|s| s.to_string())
            .chain([harness::free_endpoint(), "--config".into(), config.display().to_string()])
            .chain(["--run-dir".into(), run.display().to_string()])
            .collect();
    deployment.spawn_alone("farm", &strs(&args));
    assert!(deployment.wait("farm", TIMEOUT).await, "the farm failed");
    assert!(deployment.log("farm").contains("report: "), "the farm says where its report is");

    let store = Store::open(&run.join("run.sqlite")).unwrap();
    let evaluations = store.evaluations_from(1).unwrap().len();
    assert_eq!(evaluations, 4 + 2 * 2);
    let report = run.join("report");
    // Figure 4: every evaluation is a point in each of the two populations' panels.
    let fitness = read(&report.join("fitness.svg"));
    assert_eq!(circles(&fitness), 2 * evaluations, "one point per evaluation and population");
    for operator in ["mutation", "recombination", "best", "mean", "forward population", "backward population"] {
        assert!(fitness.contains(operator), "figure 4 names {operator}");
    }
    // The terms: each of the 6 panels has a point per generation and population.
    let generations = store.generations().unwrap().len();
    assert_eq!(generations, 2 * 3);
    assert_eq!(circles(&read(&report.join("terms.svg"))), 6 * generations);
    // The course: the two best individuals' runs again, and the known gait.
    let course = read(&report.join("course.svg"));
    for caption in ["best forward", "best backward", "known gait"] {
        assert!(course.contains(caption), "the course figure shows {caption}");
    }
    let page = read(&report.join("report.html"));
    assert_eq!(page.matches("the same outcome as stored").count(), 2, "a replay is the stored evaluation:\n{page}");
    assert_eq!(page.matches("<svg").count(), 4, "every figure is on the page itself");
    for name in ["fitness", "terms", "learning-curves", "course"] {
        assert!(is_png(&report.join(format!("{name}.png"))), "{name}.png is a picture");
    }

    // `gaitfarm report` again, elsewhere, makes the same figures from the same store.
    let again = dir.path().join("again");
    let args = ["report", run.to_str().unwrap(), "--out", again.to_str().unwrap(), "--no-course"];
    deployment.spawn_alone("report", &args);
    assert!(deployment.wait("report", TIMEOUT).await, "gaitfarm report failed");
    assert_eq!(read(&again.join("fitness.svg")), fitness, "the same store, the same figure");
    assert!(!again.join("course.svg").exists(), "--no-course leaves the course out");

    // Several runs: their learning curves in one figure, the runs of one optimizer together.
    let compared = dir.path().join("compared");
    let args = ["report", "--out", compared.to_str().unwrap(), run.to_str().unwrap(), run.to_str().unwrap()];
    deployment.spawn_alone("compare", &args);
    assert!(deployment.wait("compare", TIMEOUT).await, "gaitfarm report of several runs failed");
    assert!(read(&compared.join("learning-curves.svg")).contains("ga (2 seeds)"), "one curve for both runs");
    assert!(read(&compared.join("report.html")).contains("Best fitness at the end, by optimizer"));
}

const PLAN: &str = r#"{"first_pass_speeds": [0.2, 0.4, 0.6], "iterations": 2,
    "headings": [{"walk": {"direction": 0, "declination": 2}}, {"walk": {"direction": 2, "declination": 2}},
                 {"turn": {"left": true}}]}"#;

#[tokio::test(flavor = "multi_thread")]
async fn a_calibration_writes_its_figures() {
    let mut deployment = Deployment::new().await;
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan.json");
    std::fs::write(&plan, PLAN).unwrap();
    let run = dir.path().join("calibration");
    let args = ["calibrate", "--plan", plan.to_str().unwrap(), "--run-dir", run.to_str().unwrap()];
    deployment.spawn_alone("calibrate", &args);
    assert!(deployment.wait("calibrate", TIMEOUT).await, "the calibration failed");

    let measurements = CalibrationStore::open(&run.join("calibration.sqlite")).unwrap().measurements().unwrap();
    let last_round: Vec<_> =
        measurements.iter().filter(|(id, m)| matches!(id, MeasureId::Point { round: 2, .. }) && m.is_some()).collect();
    assert_eq!(last_round.len(), 9, "3 headings, 3 speeds each");
    let report = run.join("report");
    // Figure 6b: one point per iteration (before any adjustment, then after each of the 2).
    assert_eq!(circles(&read(&report.join("calibration-error.svg"))), 3);
    // Figure 5: a point per measured boundary point of the last round.
    let points = read(&report.join("calibration-points.svg"));
    assert_eq!(circles(&points), last_round.len());
    // Figure 6a: three speed levels in the 8 directions.
    assert_eq!(circles(&read(&report.join("calibration-speeds.svg"))), 3 * 8);
    let page = read(&report.join("report.html"));
    assert!(page.contains("Calibration rounds") && page.contains("one parameter set"));
    for name in ["calibration-points", "calibration-error", "calibration-speeds"] {
        assert!(is_png(&report.join(format!("{name}.png"))), "{name}.png is a picture");
    }

    // A directory with neither store is refused with what to give instead.
    let args = ["report", dir.path().to_str().unwrap()];
    deployment.spawn_alone("nothing", &args);
    assert!(!deployment.wait("nothing", TIMEOUT).await, "a report of nothing fails");
    assert!(deployment.log("nothing").contains("holds neither a run"));
}
