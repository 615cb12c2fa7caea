//! A mistake in a file the user hands a command ends the process with exit code 2 (1 is for
//! work that failed), and the message names the file and what is wrong: the key, its type, the
//! allowed range.

use std::path::Path;
use std::process::Command;

/// Runs `gaitfarm ARGS...` in `dir`; returns its exit code and standard error.
fn gaitfarm(dir: &Path, args: &[&str]) -> (Option<i32>, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_gaitfarm")).args(args).current_dir(dir).output().unwrap();
    (output.status.code(), String::from_utf8_lossy(&output.stderr).into_owned())
}

#[test]
fn bad_run_configurations_exit_2_and_say_which_key_and_why() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("unknown.json", r#"{"ga": {"populaton": 4}}"#, "unknown field `populaton`"),
        ("type.json", r#"{"ga": {"population": "four"}}"#, "invalid type: string \"four\""),
        ("range.json", r#"{"lease_s": 0.5}"#, "lease_s = 0.5 must be 1 to 86400 seconds"),
        ("nan.json", r#"{"lease_s": NaN}"#, "line 1 column"),
        ("population.json", r#"{"ga": {"population": 2}}"#, "ga.population = 2 must be 4 to 1000"),
    ];
    for (file, text, expected) in cases {
        std::fs::write(dir.path().join(file), text).unwrap();
        for role in ["coordinator", "farm"] {
            let (code, stderr) = gaitfarm(dir.path(), &[role, "--run-dir", "run", "--config", file]);
            assert_eq!(code, Some(2), "{role} {file}: {stderr}");
            assert!(stderr.contains(file) && stderr.contains(expected), "{role} {file}: {stderr}");
        }
    }
    assert!(!dir.path().join("run").exists(), "nothing was started");
}

#[test]
fn missing_or_broken_files_of_every_kind_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("gait.json"), r#"{"x_f": 1.0}"#).unwrap();
    std::fs::write(dir.path().join("settings.json"), r#"{"no_such_setting": 1}"#).unwrap();
    std::fs::write(dir.path().join("weights.json"), r#"{"weights": {"c_vibraton": 1}}"#).unwrap();
    let cases: [&[&str]; 8] = [
        &["eval", "--params", "gait.json"],
        &["eval", "--params", "absent.json"],
        &["eval", "--settings", "settings.json"],
        &["eval", "--settings", "weights.json"],
        &["worker", "--job", "absent.json"],
        &["watch", "--zenoh-config", "absent.json5"],
        &["watch", "--cfg", "no-colon"],
        &["watch", "--cfg", "scouting/multicast/enabled:true"],
    ];
    for args in cases {
        let (code, stderr) = gaitfarm(dir.path(), args);
        assert_eq!(code, Some(2), "{args:?}: {stderr}");
        assert!(stderr.starts_with("error: "), "{args:?}: {stderr}");
    }
}

#[test]
fn bad_campaigns_exit_2_and_say_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("axis.json", r#"{"grid": {"sead": [1, 2]}}"#, "unknown field `sead`"),
        ("empty.json", r#"{"set": {"budget": 100}}"#, "names no run"),
        ("budget.json", r#"{"set": {"budget": 3}, "grid": {"seed": [1]}}"#, "budget of 3"),
        ("weight.json", r#"{"runs": [{"name": "a", "weight": 0}]}"#, "weight"),
        ("twice.json", r#"{"runs": [{"name": "a"}, {"name": "a"}]}"#, "two runs are named a"),
        ("reserved.json", r#"{"runs": [{"name": "reevaluate"}]}"#, "reevaluate"),
        ("typo.json", r#"{"grdi": {"seed": [1]}}"#, "unknown field `grdi`"),
    ];
    for (file, text, expected) in cases {
        std::fs::write(dir.path().join(file), text).unwrap();
        let (code, stderr) = gaitfarm(dir.path(), &["campaign", file, "--dir", "c", "--dry-run"]);
        assert_eq!(code, Some(2), "{file}: {stderr}");
        assert!(stderr.contains(file) && stderr.contains(expected), "{file}: {stderr}");
    }
    let (code, stderr) = gaitfarm(dir.path(), &["campaign", "absent.json"]);
    assert_eq!(code, Some(2), "{stderr}");
    let (code, stderr) = gaitfarm(dir.path(), &["campaign", "--resume", "--dir", "nothing-here"]);
    assert!(code == Some(2) && stderr.contains("holds no campaign"), "{stderr}");
    assert!(!dir.path().join("c").exists(), "nothing was started");
}
