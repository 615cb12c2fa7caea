//! The dashboard in a real browser: a headless Chromium follows a short farm run, whose
//! coordinator is killed and restarted part-way, and the page's own DOM shows every
//! evaluation as it is committed, in order, each once; then a replay plays, with the camera's
//! images, and gives the stored outcome. The screenshots are kept in
//! `target/tmp/dashboard-browser/`.

mod browser;
mod harness;

use browser::Browser;
use gaitfarm_coordinator::evolution::store::Store;
use harness::{Deployment, strs};
use serde_json::json;
use std::path::PathBuf;
use std::time::{Duration, Instant};

const TIMEOUT: Duration = Duration::from_secs(300);

/// The sequence numbers of the evaluation rows, in the page's order.
const ROWS: &str = "[...document.querySelectorAll('#evaluations tr[data-seq]')].map(r => Number(r.dataset.seq))";

/// Where the screenshots go, if Chromium is here; without it the test fails and says why
/// (unless `GAITFARM_SKIP` names the browser).
fn browser_and_artefacts() -> Option<PathBuf> {
    if browser::chromium().is_none() {
        harness::prerequisite_missing(
            harness::Prerequisite::Browser,
            "no Chromium here (Debian's chromium package; .ci/run installs it)",
        );
        return None;
    }
    let artefacts = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("dashboard-browser");
    std::fs::create_dir_all(&artefacts).unwrap();
    Some(artefacts)
}

#[tokio::test(flavor = "multi_thread")]
async fn the_dashboard_shows_each_evaluation_once_as_committed_and_replays_one() {
    let Some(artefacts) = browser_and_artefacts() else { return };
    let mut deployment = Deployment::new().await;
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let config = dir.path().join("config.json");
    std::fs::write(&config, r#"{"ga": {"population": 4}}"#).unwrap();
    let args: Vec<String> = ["farm", "--workers", "2", "--generations", "4", "--seed", "8", "--no-report"]
        .iter()
        .map(|s| s.to_string())
        .chain(["--listen".into(), harness::free_endpoint(), "--config".into(), config.display().to_string()])
        .chain(["--run-dir".into(), run.display().to_string(), "--dashboard".into(), "127.0.0.1:0".into()])
        .collect();
    deployment.spawn_alone("farm", &strs(&args));
    deployment
        .wait_for_log("farm", TIMEOUT, "the farm prints the dashboard's address", |log| {
            log.contains("dashboard at http://")
        })
        .await;
    let log = deployment.log("farm");
    let url = log.lines().find_map(|l| l.strip_prefix("dashboard at ")).unwrap().trim().to_owned();

    let expected = 4 + 3 * 2;
    let pid_file = run.join("logs").join("coordinator.pid");
    let (observed, replay_combined, killed) = tokio::task::block_in_place(|| {
        let mut page = Browser::open(&url).expect("chromium opens the dashboard");
        let loaded = "document.readyState === 'complete' && document.getElementById('run-state') !== null";
        assert!(page.wait_for(loaded, Duration::from_secs(30)), "the dashboard's page did not load");
        let mut counts = Vec::new();
        let mut killed = false;
        let mut workers_seen = 0;
        let deadline = Instant::now() + TIMEOUT;
        loop {
            assert!(Instant::now() < deadline, "the page never showed the finished run; it shows {counts:?}");
            let rows: Vec<u64> = serde_json::from_value(page.eval(ROWS)).unwrap();
            let in_order: Vec<u64> = (1..=rows.len() as u64).collect();
            assert_eq!(rows, in_order, "every evaluation once, in commit order");
            if counts.last() != Some(&rows.len()) {
                counts.push(rows.len());
                if rows.len() == 3 {
                    page.screenshot(&artefacts.join("live.png"));
                }
            }
            workers_seen = workers_seen
                .max(page.eval("document.querySelectorAll('#workers li[data-worker]').length").as_u64().unwrap_or(0));
            // The coordinator dies part-way; the farm starts it again and the run goes on.
            if rows.len() >= 4 && !killed {
                let pid: i32 = std::fs::read_to_string(&pid_file).unwrap().trim().parse().unwrap();
                // SAFETY: kill(2) of the farm's coordinator child, by its pid; no memory effects.
                unsafe { libc::kill(pid, libc::SIGKILL) };
                killed = true;
            }
            let state = page.eval("document.getElementById('run-state').textContent");
            if state == json!("finished") && rows.len() == expected {
                break;
            }
            std::thread::sleep(Duration::from_millis(150));
        }
        assert!(workers_seen >= 2, "the page listed the workers");
        let optimizer = page.eval("document.getElementById('optimizer').textContent");
        assert_eq!(optimizer, json!("ga"), "the header names the run's optimizer");
        let points = page.eval("document.querySelectorAll('#fitness-chart circle.point').length");
        assert_eq!(points, json!(2 * expected), "the fitness chart has a point per evaluation and population");
        page.screenshot(&artefacts.join("finished.png"));

        // A replay of the first evaluation, after the run is over and its coordinator gone.
        page.eval("document.querySelector('#evaluations tr[data-seq=\"1\"]').click(); true");
        let frame = "Number(document.getElementById('replay-frame').dataset.frame || 0)";
        assert!(page.wait_for(&format!("{frame} > 20"), Duration::from_secs(90)), "the replay did not start");
        let first = page.eval(frame).as_u64().unwrap();
        assert!(page.wait_for(&format!("{frame} > {first} + 20"), Duration::from_secs(20)), "the replay does not move");
        assert!(
            page.wait_for("document.getElementById('replay-image').naturalWidth > 0", Duration::from_secs(20)),
            "the camera's image of the moment shows"
        );
        page.eval("document.getElementById('replay-box').scrollIntoView(); true");
        page.screenshot(&artefacts.join("replay.png"));
        let combined = page.eval("fetch('/api/replay/1').then(r => r.json()).then(r => r.outcome.combined)");
        (counts, combined, killed)
    });
    assert!(killed, "the coordinator was killed part-way");
    // The evaluations came as they were committed, not all at once at the end.
    let between = observed.iter().filter(|&&n| n > 0 && n < expected).count();
    assert!(between >= 3, "the page grew evaluation by evaluation: {observed:?}");
    let store = Store::open(&run.join("run.sqlite")).unwrap();
    let stored = store.evaluations_from(1).unwrap();
    assert_eq!(stored.len(), expected);
    assert_eq!(replay_combined, json!(stored[0].outcome.combined), "the replay is the stored evaluation");
    assert!(deployment.log("farm").contains("children restarted: coordinator 1"), "{}", deployment.log("farm"));
    deployment.interrupt("farm");
    assert!(deployment.wait("farm", Duration::from_secs(30)).await, "the farm stops when interrupted");
}

/// Whether tick labels are evenly spaced by 1, 2 or 5 times a power of ten.
fn round_ticks(labels: &[f64]) -> bool {
    let steps: Vec<f64> = labels.windows(2).map(|w| w[1] - w[0]).collect();
    let Some(&step) = steps.first() else { return false };
    let power = 10f64.powf(step.abs().log10().floor());
    let mantissa = step.abs() / power;
    steps.iter().all(|s| (s - step).abs() < 1e-6 * step.abs().max(1.0))
        && [1.0, 2.0, 5.0].iter().any(|m| (mantissa - m).abs() < 1e-6)
        && labels.iter().all(|l| (l / step - (l / step).round()).abs() < 1e-6)
}

#[tokio::test(flavor = "multi_thread")]
async fn a_campaigns_dashboard_lists_its_runs_and_a_runs_page_shows_genes_ticks_and_a_legend() {
    let Some(artefacts) = browser_and_artefacts() else { return };
    let mut deployment = Deployment::new().await;
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("pair.json");
    std::fs::write(&file, r#"{"set": {"budget": 20, "robustness": false}, "grid": {"seed": [1, 2]}}"#).unwrap();
    let args: Vec<String> = ["campaign", &file.display().to_string(), "--simulation", "worker", "--no-report"]
        .iter()
        .map(|s| s.to_string())
        .chain([
            "--listen".into(),
            harness::free_endpoint(),
            "--dir".into(),
            dir.path().join("c").display().to_string(),
        ])
        .chain(["--dashboard".into(), "127.0.0.1:0".into()])
        .collect();
    deployment.spawn_alone("campaign", &strs(&args));
    deployment
        .wait_for_log("campaign", TIMEOUT, "the campaign prints the dashboard's address", |log| {
            log.contains("dashboard at http://")
        })
        .await;
    let log = deployment.log("campaign");
    let url = log.lines().find_map(|l| l.strip_prefix("dashboard at ")).unwrap().trim().to_owned();
    tokio::task::block_in_place(|| {
        let mut page = Browser::open(&url).expect("chromium opens the campaign's dashboard");
        let finished = "document.getElementById('campaign-state') !== null \
                        && document.getElementById('campaign-state').textContent === 'finished' \
                        && document.querySelectorAll('#runs tr[data-run]').length === 3";
        assert!(page.wait_for(finished, TIMEOUT), "the page never showed the two runs and the race finished");
        let runs = page.eval("[...document.querySelectorAll('#runs tr[data-run]')].map(r => r.dataset.run)");
        assert_eq!(runs, json!(["pair-seed1", "pair-seed2", "pair-reevaluate"]));
        page.screenshot(&artefacts.join("campaign.png"));

        // A click on a run's name: its own page, with its evaluations.
        page.eval("document.querySelector('#runs tr[data-run=\"pair-seed2\"] a').click(); true");
        let loaded = "location.pathname === '/run/pair-seed2/' && document.readyState === 'complete' \
                      && document.querySelectorAll('#evaluations tr[data-seq]').length === 20";
        assert!(page.wait_for(loaded, Duration::from_secs(30)), "the run's page did not show its 20 evaluations");
        assert!(page.wait_for("document.querySelectorAll('#genes tr').length === 18", Duration::from_secs(10)));
        // The best sets as a table of genes beside the known set, each to 0.2 % of its range.
        let header = page.eval("[...document.querySelectorAll('#genes tr:first-child th')].map(c => c.textContent)");
        let header: Vec<String> = serde_json::from_value(header).unwrap();
        assert_eq!(&header[..2], ["gene", "known"]);
        assert!(header[2].starts_with("best forward") && header[3].starts_with("best backward"), "{header:?}");
        let t_row = page.eval("[...document.querySelectorAll('#genes tr')].find(r => r.firstChild.textContent === 'T').children[1].textContent");
        assert_eq!(t_row, json!("56.0"), "the known set's step period, to a tenth of a frame");
        // Round ticks on the fitness axis, and a legend that says what the lines are.
        let labels = page.eval(
            "[...document.querySelectorAll('#fitness-chart text[text-anchor=end]')].map(t => Number(t.textContent))",
        );
        let labels: Vec<f64> = serde_json::from_value(labels).unwrap();
        let (forward, backward) = labels.split_at(labels.len() / 2);
        assert!(round_ticks(forward) && round_ticks(backward), "ticks {labels:?}");
        let legend = page.eval("[...document.querySelectorAll('#fitness-chart text.legend')].map(t => t.textContent)");
        let legend: Vec<String> = serde_json::from_value(legend).unwrap();
        assert!(
            legend.contains(&"best of the generation".to_owned())
                && legend.contains(&"mean of the generation".to_owned())
        );
        page.screenshot(&artefacts.join("campaign-run.png"));
    });
    deployment.interrupt("campaign");
    assert!(deployment.wait("campaign", Duration::from_secs(30)).await, "the campaign's farm stops when interrupted");
}
