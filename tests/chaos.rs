//! A few minutes of `gaitfarm bench chaos`: a farm over three hosts (network namespaces) evolves
//! while a seeded schedule kills and freezes its processes, cuts and slows its links and makes
//! them lose packets; the run must end with the populations and outcomes of the same run
//! undisturbed, every evaluation stored once, with every kind of fault done. The hour-long
//! run is in docs/reliability.md. Needs root (as CI runs).

mod harness;

use std::process::Command;

#[test]
fn a_run_under_minutes_of_random_faults_ends_as_the_undisturbed_run() {
    if let Some(why) = gaitfarm_chaos::hosts::cannot_build() {
        harness::prerequisite_missing(harness::Prerequisite::Root, &format!("{why} (CI runs as root)"));
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("chaos");
    // A fault every 3 s on average: the first five, one of each kind, come within 22.5 s, which
    // 16 generations (85 evaluations) outlast however fast the machine.
    let args = [
        "bench",
        "chaos",
        "--minutes",
        "3",
        "--mean-gap-s",
        "3",
        "--generations",
        "16",
        "--seed",
        "23",
        "--schedule-seed",
        "1",
    ];
    let output = Command::new(env!("CARGO_BIN_EXE_gaitfarm"))
        .args(args)
        .args(["--json", "--dir", run_dir.to_str().unwrap()])
        .env("RUST_LOG", "info,zenoh=warn")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    let stdout = String::from_utf8_lossy(&output.stdout);
    let Some(line) = stdout.lines().find(|l| l.starts_with('{')) else {
        panic!("no summary ({}):\n{stderr}", output.status);
    };
    let summary: serde_json::Value = serde_json::from_str(line).unwrap();
    eprintln!("{summary:#}");
    assert!(output.status.success(), "the chaos run failed:\n{stderr}");
    assert_eq!(summary["evaluations"], 85, "{summary}");
    for field in ["lost", "doubled", "differing"] {
        assert_eq!(summary[field], 0, "{field}: {summary}");
    }
    assert_eq!(summary["populations_identical"], true);
    assert_eq!(summary["identical"], true);
    for kind in ["kill", "freeze", "cut", "delay", "loss"] {
        let done = summary["faults"][kind]["done"].as_u64().unwrap_or(0);
        assert!(done >= 1, "no {kind} fault was done: {summary}");
    }
    // The killed process was started again: the supervisor's part of the run.
    let restarts = summary["restarts"].as_object().unwrap();
    assert!(!restarts.is_empty(), "no process was started again: {summary}");
}
