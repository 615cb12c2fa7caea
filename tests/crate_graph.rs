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

/// The modules of a crate's `src/` (one per file, `a/b.rs` or `a/b/mod.rs` as `a::b`) and, for
/// each, the crate-internal modules it names through `crate::` or `super::`.
fn module_imports(src: &std::path::Path) -> std::collections::BTreeMap<String, std::collections::BTreeSet<String>> {
    fn files(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
        for entry in std::fs::read_dir(dir).expect("the source folder reads").flatten() {
            let path = entry.path();
            if path.is_dir() {
                files(&path, out);
            } else if path.extension().is_some_and(|e| e == "rs") {
                out.push(path);
            }
        }
    }
    let module_of = |path: &std::path::Path| -> Vec<String> {
        let relative = path.strip_prefix(src).expect("under src").with_extension("");
        let mut parts: Vec<String> = relative.iter().map(|p| p.to_string_lossy().into_owned()).collect();
        if matches!(parts.last().map(String::as_str), Some("mod" | "lib" | "main")) {
            parts.pop();
        }
        parts
    };
    let mut paths = Vec::new();
    files(src, &mut paths);
    let modules: std::collections::BTreeSet<Vec<String>> = paths.iter().map(|p| module_of(p)).collect();
    // The longest prefix of `path` that is a file's module.
    let resolve = |path: &[String]| -> Option<Vec<String>> {
        (1..=path.len()).rev().map(|n| path[..n].to_vec()).find(|prefix| modules.contains(prefix))
    };
    let mut graph = std::collections::BTreeMap::new();
    for path in &paths {
        let text = std::fs::read_to_string(path).expect("a source file reads");
        let me = module_of(path);
        let mut named = std::collections::BTreeSet::new();
        for (root, base) in [("crate::", Vec::new()), ("super::", me[..me.len().saturating_sub(1)].to_vec())] {
            for (at, _) in text.match_indices(root) {
                let before = text[..at].chars().next_back();
                if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
                    continue;
                }
                for item in import_paths(&text[at + root.len()..]) {
                    let full: Vec<String> = base.iter().cloned().chain(item).collect();
                    if let Some(target) = resolve(&full).filter(|target| *target != me) {
                        named.insert(target.join("::"));
                    }
                }
            }
        }
        graph.insert(me.join("::"), named);
    }
    graph
}

/// The paths named at the start of `text`: `a::b::C` or the items of `{a::X, b::{Y, Z}}`.
fn import_paths(text: &str) -> Vec<Vec<String>> {
    let identifier = |s: &str| -> String { s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect() };
    let mut path = Vec::new();
    let mut rest = text;
    loop {
        if let Some(inner) = rest.strip_prefix('{') {
            let mut depth = 0;
            let mut end = inner.len();
            for (i, c) in inner.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => {
                        end = i;
                        break;
                    }
                    '}' => depth -= 1,
                    _ => {}
                }
            }
            let mut items = Vec::new();
            let (mut depth, mut start) = (0, 0);
            let inner = &inner[..end];
            for (i, c) in inner.char_indices().chain([(inner.len(), ',')]) {
                match c {
                    '{' => depth += 1,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        for tail in import_paths(inner[start..i].trim()) {
                            items.push(path.iter().cloned().chain(tail).collect());
                        }
                        start = i + 1;
                    }
                    _ => {}
                }
            }
            return items;
        }
        let name = identifier(rest);
        if name.is_empty() {
            break;
        }
        rest = &rest[name.len()..];
        path.push(name);
        match rest.strip_prefix("::") {
            Some(next) => rest = next,
            None => break,
        }
    }
    if path.is_empty() { Vec::new() } else { vec![path] }
}

/// Every cycle of the graph, as one module list per strongly connected set.
fn cycles(graph: &std::collections::BTreeMap<String, std::collections::BTreeSet<String>>) -> Vec<Vec<String>> {
    let reaches = |from: &str, to: &str| -> bool {
        let mut seen = std::collections::BTreeSet::new();
        let mut stack = vec![from.to_owned()];
        while let Some(node) = stack.pop() {
            for next in graph.get(&node).into_iter().flatten() {
                if next == to {
                    return true;
                }
                if seen.insert(next.clone()) {
                    stack.push(next.clone());
                }
            }
        }
        false
    };
    let mut found: Vec<Vec<String>> = Vec::new();
    for module in graph.keys() {
        if found.iter().any(|set| set.contains(module)) || !reaches(module, module) {
            continue;
        }
        found.push(graph.keys().filter(|other| reaches(module, other) && reaches(other, module)).cloned().collect());
    }
    found
}

#[test]
fn no_file_imports_from_a_file_that_imports_from_it() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut crates: Vec<std::path::PathBuf> = vec![root.join("src")];
    for entry in std::fs::read_dir(root).expect("the workspace reads").flatten() {
        if entry.path().join("Cargo.toml").is_file() && entry.path().join("src").is_dir() {
            crates.push(entry.path().join("src"));
        }
    }
    assert!(crates.len() >= 10, "the workspace's crates are found: {crates:?}");
    let mut circles = Vec::new();
    for src in &crates {
        let graph = module_imports(src);
        assert!(graph.len() > 1 || src.ends_with("cli/src"), "{} has modules: {graph:?}", src.display());
        for cycle in cycles(&graph) {
            circles.push(format!("{}: {}", src.display(), cycle.join(" <-> ")));
        }
    }
    assert!(circles.is_empty(), "files that import each other, directly or around a circle:\n{}", circles.join("\n"));
}

#[test]
fn the_import_reader_sees_grouped_and_nested_paths() {
    let paths = import_paths("{a::X, b::{c::Y, Z}, d};");
    let joined: Vec<String> = paths.iter().map(|p| p.join("::")).collect();
    assert_eq!(joined, ["a::X", "b::c::Y", "b::Z", "d"]);
    let graph = std::collections::BTreeMap::from([
        ("a".to_owned(), std::collections::BTreeSet::from(["b".to_owned()])),
        ("b".to_owned(), std::collections::BTreeSet::from(["a".to_owned()])),
        ("c".to_owned(), std::collections::BTreeSet::from(["a".to_owned()])),
    ]);
    assert_eq!(cycles(&graph), vec![vec!["a".to_owned(), "b".to_owned()]]);
}

#[test]
fn every_crate_says_what_it_holds_in_its_first_sentence() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut roots = vec![root.join("src/main.rs")];
    for entry in std::fs::read_dir(root).expect("the workspace reads").flatten() {
        let lib = entry.path().join("src/lib.rs");
        if entry.path().join("Cargo.toml").is_file() && lib.is_file() {
            roots.push(lib);
        }
    }
    for path in roots {
        let text = std::fs::read_to_string(&path).expect("the crate root reads");
        let first: Vec<&str> = text
            .lines()
            .take_while(|line| line.starts_with("//!") && line.trim() != "//!")
            .map(|line| line.trim_start_matches("//!").trim())
            .collect();
        let first = first.join(" ");
        assert!(first.ends_with('.'), "{}: its doc comment starts with a sentence: {first:?}", path.display());
        let sentences = first.trim_end_matches('.').matches(". ").count() + 1;
        assert_eq!(sentences, 1, "{}: the first paragraph is one sentence: {first:?}", path.display());
    }
}
