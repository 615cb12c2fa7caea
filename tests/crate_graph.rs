//! The crates depend only on what they use: the coordinator (tests included) and a worker
//! without its in-process simulation carry no physics engine, as `cargo tree` reports them.

use std::process::Command;

/// The packages in `cargo tree ARGS`, one `name vX.Y.Z` per line.
fn tree(args: &[&str]) -> String {
    let output = Command::new(env!("CARGO"))
        .args(["tree", "--offline", "--prefix", "none", "--format", "{p}"])
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo runs");
    assert!(output.status.success(), "cargo tree {args:?} failed: {}", String::from_utf8_lossy(&output.stderr));
    String::from_utf8_lossy(&output.stdout).into_owned()
}

fn has(tree: &str, package: &str) -> bool {
    tree.lines().any(|line| line.split_whitespace().next() == Some(package))
}

#[test]
fn the_coordinator_links_no_physics_engine_and_no_robot() {
    let coordinator = tree(&["-p", "gaitfarm-coordinator"]);
    assert!(has(&coordinator, "gaitfarm-scoring") && has(&coordinator, "rusqlite"), "{coordinator}");
    for heavy in ["rapier3d", "gaitfarm-robot-sim", "gaitfarm-robot", "gaitfarm-worker"] {
        assert!(!has(&coordinator, heavy), "the coordinator depends on {heavy}:\n{coordinator}");
    }
}

#[test]
fn a_worker_simulates_only_with_its_in_process_feature() {
    let worker = tree(&["-p", "gaitfarm-worker", "--edges", "normal"]);
    assert!(has(&worker, "gaitfarm-robot") && has(&worker, "zenoh"), "{worker}");
    assert!(!has(&worker, "rapier3d") && !has(&worker, "gaitfarm-robot-sim"), "{worker}");
    let simulating = tree(&["-p", "gaitfarm-worker", "--edges", "normal", "--features", "in-process"]);
    assert!(has(&simulating, "rapier3d"), "the check sees the physics engine where it is:\n{simulating}");
}
