//! A campaign over three hosts, built as network namespaces on this machine as
//! `tests/hosts.rs` builds them: the router and the campaign's coordinator on one host, a
//! robot-sim and a worker serving the campaign on each of the two others. Its runs, and the
//! race of their best sets, must end exactly as the same campaign's on one host. Needs root
//! (as CI runs); where namespaces cannot be built the test fails and says why (unless
//! `GAITFARM_SKIP=root`).

mod harness;

use gaitfarm_chaos::farm::{HostsFarm, Work};
use gaitfarm_coordinator::campaign::campaign_dir::create;
use gaitfarm_coordinator::campaign::plan::CampaignFile;
use gaitfarm_coordinator::campaign::reevaluation::{REEVALUATION_STORE, Reevaluation};
use gaitfarm_coordinator::evolution::store::Store;
use harness::{Deployment, free_endpoint};
use std::path::Path;
use std::time::{Duration, Instant};

const CAMPAIGN: &str = r#"{"name": "spread", "set": {"budget": 25, "robustness": false},
                          "grid": {"optimizer": ["ga", "cmaes"], "seed": [5]}}"#;
const TIMEOUT: Duration = Duration::from_secs(600);

/// The races of the best sets, their wall times aside, in one order.
fn races(campaign: &Path) -> Vec<String> {
    let mut races: Vec<String> = Reevaluation::results(&campaign.join(REEVALUATION_STORE))
        .unwrap()
        .into_iter()
        .map(|mut r| {
            r.outcome.wall_s = 0.0;
            serde_json::to_string(&r).unwrap()
        })
        .collect();
    races.sort();
    races
}

#[tokio::test(flavor = "multi_thread")]
async fn a_campaign_over_three_hosts_ends_as_on_one_host() {
    if let Some(why) = gaitfarm_chaos::hosts::cannot_build() {
        harness::prerequisite_missing(harness::Prerequisite::Root, &format!("{why} (CI runs as root)"));
        return;
    }
    // SAFETY: set before any thread of this test reads the environment; the hosts' processes
    // are gaitfarm's, not this test harness's.
    unsafe { std::env::set_var(gaitfarm_farm::children::EXECUTABLE_ENV, env!("CARGO_BIN_EXE_gaitfarm")) };
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("spread.json");
    std::fs::write(&file, CAMPAIGN).unwrap();
    let plan = serde_json::from_str::<CampaignFile>(CAMPAIGN).unwrap().plan(&file).unwrap();

    // Over the hosts.
    let hosts_dir = dir.path().join("hosts");
    let spread = hosts_dir.join("campaign");
    create(&spread, &plan).unwrap();
    let mut farm =
        HostsFarm::start(&hosts_dir, &Work::Campaign { dir: spread.clone(), campaign: plan.campaign.clone() }).unwrap();
    let deadline = Instant::now() + TIMEOUT;
    while !farm.is_finished() {
        farm.check().unwrap();
        assert!(Instant::now() < deadline, "the campaign over the hosts did not finish within {TIMEOUT:?}");
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    drop(farm);
    // Both worker hosts worked on both runs.
    for run in &plan.runs {
        let store = Store::open(&spread.join(&run.name).join("run.sqlite")).unwrap();
        let workers: std::collections::BTreeSet<String> =
            store.evaluations_from(0).unwrap().into_iter().map(|e| e.worker).collect();
        assert_eq!(workers, ["wa", "wb"].map(String::from).into(), "{}: evaluated by {workers:?}", run.name);
    }

    // On one host.
    let deployment = Deployment::new().await;
    let one = dir.path().join("one");
    let (file_arg, one_arg, listen) = (file.display().to_string(), one.display().to_string(), free_endpoint());
    let args = ["campaign", &file_arg, "--dir", &one_arg, "--workers", "2", "--listen", &listen, "--no-report"];
    deployment.run_alone("campaign", &args).await;

    let compared = deployment.run_alone("compare", &["compare", &spread.display().to_string(), &one_arg]).await;
    assert!(compared.contains("all 2 identical"), "{compared}");
    assert_eq!(races(&spread), races(&one), "the races of the best sets ended otherwise");
    assert_eq!(races(&one).len(), 20);
}
