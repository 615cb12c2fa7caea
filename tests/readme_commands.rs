//! Every command line of the README's "Commands" block, run as a user would type it, to its
//! first sign of life: a help text, a served page, a first evaluation, a first measurement.
//! A README line that this test does not know fails it, so that no documented command can
//! break unseen. Placeholders (HOST, DIR, FILE, runs/run-TIME) become a test router and
//! files of the test's own; optional `[...]` parts are left out.

mod harness;

use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// How long a command may take to show it is alive.
const PATIENCE: Duration = Duration::from_secs(90);
/// How long each benchmark line runs before it is stopped.
const BENCH_SECONDS: Duration = Duration::from_secs(3);

/// The README's command lines, comments and optional parts removed.
fn readme_commands() -> Vec<String> {
    let readme = std::fs::read_to_string(harness::repository_file("README.md")).expect("the README reads");
    let block = readme.split("## Commands").nth(1).expect("the README has a Commands section");
    let block = block.split("```sh").nth(1).and_then(|b| b.split("```").next()).expect("with a sh block");
    let mut lines = Vec::new();
    for line in block.lines().filter(|l| l.starts_with("gaitfarm ")) {
        let command = line.split(" #").next().unwrap_or(line);
        let mut plain = String::new();
        let mut depth = 0;
        for c in command.chars() {
            match c {
                '[' => depth += 1,
                ']' => depth -= 1,
                _ if depth == 0 => plain.push(c),
                _ => {}
            }
        }
        lines.push(plain.split_whitespace().collect::<Vec<_>>().join(" "));
    }
    assert!(lines.len() >= 20, "the Commands block is read: {lines:?}");
    lines
}

/// A running `gaitfarm` child whose standard output and error are read line by line.
struct Running {
    line: String,
    child: Child,
    lines: mpsc::Receiver<String>,
    seen: Vec<String>,
}

impl Running {
    fn start(line: &str, args: &[String], cwd: &Path) -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_gaitfarm"))
            .args(args)
            .current_dir(cwd)
            .env("RUST_LOG", "info,zenoh=warn")
            .env_remove("GAITFARM_CREDENTIALS")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("{line}: cannot start: {e}"));
        let (sender, lines) = mpsc::channel();
        for stream in [
            Box::new(child.stdout.take().expect("piped")) as Box<dyn Read + Send>,
            Box::new(child.stderr.take().expect("piped")),
        ] {
            let sender = sender.clone();
            std::thread::spawn(move || {
                for text in BufReader::new(stream).lines().map_while(Result::ok) {
                    if sender.send(text).is_err() {
                        return;
                    }
                }
            });
        }
        Self { line: line.to_owned(), child, lines, seen: Vec::new() }
    }

    /// Waits for a line holding `pattern`; returns it.
    fn wait_for(&mut self, pattern: &str) -> String {
        let deadline = Instant::now() + PATIENCE;
        while Instant::now() < deadline {
            match self.lines.recv_timeout(Duration::from_millis(200)) {
                Ok(text) if text.contains(pattern) => return text,
                Ok(text) => self.seen.push(text),
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if let Ok(Some(status)) = self.child.try_wait() {
                        self.drain();
                        panic!(
                            "`{}` exited ({status}) before printing {pattern:?}:\n{}",
                            self.line,
                            self.seen.join("\n")
                        );
                    }
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
        }
        self.drain();
        panic!("`{}` printed no {pattern:?} within {PATIENCE:?}:\n{}", self.line, self.seen.join("\n"));
    }

    fn drain(&mut self) {
        std::thread::sleep(Duration::from_millis(300));
        self.seen.extend(self.lines.try_iter());
    }

    /// Waits until `ready` says yes, failing if the command exits first.
    fn wait_until(&mut self, what: &str, mut ready: impl FnMut() -> bool) {
        let deadline = Instant::now() + PATIENCE;
        while Instant::now() < deadline {
            if ready() {
                return;
            }
            self.seen.extend(self.lines.try_iter());
            if let Ok(Some(status)) = self.child.try_wait() {
                self.drain();
                panic!("`{}` exited ({status}) before {what}:\n{}", self.line, self.seen.join("\n"));
            }
            std::thread::sleep(Duration::from_millis(200));
        }
        self.drain();
        panic!("`{}`: no {what} within {PATIENCE:?}:\n{}", self.line, self.seen.join("\n"));
    }

    /// Fails if the command exits unsuccessfully within `time`; one that ends well is fine.
    fn keep_going(&mut self, time: Duration) {
        let deadline = Instant::now() + time;
        while Instant::now() < deadline {
            self.seen.extend(self.lines.try_iter());
            if let Ok(Some(status)) = self.child.try_wait() {
                self.drain();
                assert!(status.success(), "`{}` failed ({status}):\n{}", self.line, self.seen.join("\n"));
                return;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// Stops the command as Ctrl-C would, and waits for it.
    fn stop(mut self) {
        if let Ok(pid) = i32::try_from(self.child.id()) {
            // SAFETY: kill(2) on our own child.
            unsafe { libc::kill(pid, libc::SIGINT) };
        }
        let deadline = Instant::now() + Duration::from_secs(10);
        while Instant::now() < deadline && matches!(self.child.try_wait(), Ok(None)) {
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A page served at the `http://ADDRESS/` found in `line`, fetched once.
fn fetch_page(line: &str) -> String {
    let address = line.split("http://").nth(1).and_then(|rest| rest.split('/').next()).expect("an address");
    let mut stream = std::net::TcpStream::connect(address).expect("the page's address accepts connections");
    stream.set_read_timeout(Some(Duration::from_secs(10))).expect("a timeout is set");
    write!(stream, "GET / HTTP/1.1\r\nHost: {address}\r\nConnection: close\r\n\r\n").expect("the request is sent");
    let mut page = String::new();
    let _ = stream.read_to_string(&mut page);
    assert!(page.starts_with("HTTP/1.1 200"), "GET / at {address}: {page:.200}");
    page
}

/// Whether a calibration directory's store holds a measurement.
fn has_measurement(dir: &Path) -> bool {
    measurements_stored(dir) > 0
}

/// How many measurements a calibration directory's store holds (0 before it exists).
fn measurements_stored(dir: &Path) -> usize {
    use gaitfarm_coordinator::calibration::store::CalibrationStore;
    let store = dir.join(gaitfarm_coordinator::calibration::setup::STORE_FILE);
    if !store.is_file() {
        return 0;
    }
    CalibrationStore::open(&store).ok().and_then(|s| s.measurements().ok()).map_or(0, |m| m.len())
}

/// How many evaluations a run directory's store holds.
fn evaluations_stored(run: &Path) -> u64 {
    use gaitfarm_coordinator::evolution::store::Store;
    Store::open(&run.join("run.sqlite")).and_then(|s| s.evaluation_count()).unwrap_or(0)
}

/// Evaluations stored in all the runs of the campaign in `dir`.
fn campaign_evaluations(dir: &Path) -> u64 {
    std::fs::read_dir(dir).map(|entries| entries.flatten().map(|e| evaluations_stored(&e.path())).sum()).unwrap_or(0)
}

/// The one directory under `parent/runs` whose name starts with `prefix`.
fn run_dir(parent: &Path, prefix: &str) -> PathBuf {
    let found: Vec<PathBuf> = std::fs::read_dir(parent.join("runs"))
        .map(|entries| entries.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    let found: Vec<PathBuf> =
        found.into_iter().filter(|p| p.file_name().is_some_and(|n| n.to_string_lossy().starts_with(prefix))).collect();
    assert_eq!(found.len(), 1, "one {prefix} directory under {}: {found:?}", parent.display());
    found[0].clone()
}

fn words(line: &str, replacements: &[(&str, String)]) -> Vec<String> {
    let mut line = line.to_owned();
    for (from, to) in replacements {
        line = line.replace(from, to);
    }
    line.split_whitespace().skip(1).map(|w| w.trim_matches('\'').to_owned()).collect()
}

#[test]
fn every_readme_command_starts() {
    let lines = readme_commands();
    let covered = std::cell::RefCell::new(Vec::new());
    let cover = |line: &str| {
        assert!(lines.iter().any(|l| l == line), "the test runs `{line}`, which the README no longer shows");
        covered.borrow_mut().push(line.to_owned());
    };
    let scratch = tempfile::tempdir().expect("a scratch folder");
    let dir = |name: &str| {
        let path = scratch.path().join(name);
        std::fs::create_dir_all(&path).expect("a folder is made");
        path
    };
    let known_gait = serde_json::to_string(&gaitfarm_protocol::known_gait::known_gait()).expect("JSON");
    let files = dir("files");
    std::fs::write(files.join("best-backward.json"), &known_gait).expect("written");
    std::fs::create_dir_all(files.join("runs/x")).expect("made");
    std::fs::write(files.join("runs/x/best-forward.json"), &known_gait).expect("written");
    let table = gaitfarm_protocol::calibration::CalibrationTable::uncalibrated(Default::default());
    std::fs::write(files.join("calibration.json"), serde_json::to_string(&table).expect("JSON")).expect("written");
    let users = files.join("users");
    std::fs::write(&users, "worker@lab:worker-secret\n").expect("written");
    std::fs::set_permissions(&users, std::os::unix::fs::PermissionsExt::from_mode(0o600)).expect("chmod");
    let repository = |path: &str| harness::repository_file(path);

    // The local farm's commands, one after another (they share the default port 7447).
    let farm_dir = dir("farm");
    let line = "gaitfarm farm";
    let mut farm = Running::start(line, &words(line, &[]), &farm_dir);
    farm.wait_for("combined");
    farm.stop();
    cover(line);
    let run = run_dir(&farm_dir, "run-");
    let line = "gaitfarm farm --resume --run-dir runs/run-TIME";
    // The resumed farm prints the stored history first: only an evaluation it adds shows that
    // it goes on.
    let stored_before = evaluations_stored(&run);
    let mut resumed = Running::start(line, &words(line, &[("runs/run-TIME", run.display().to_string())]), &farm_dir);
    resumed.wait_until("an evaluation not stored before", || evaluations_stored(&run) > stored_before);
    resumed.stop();
    cover(line);
    let line = "gaitfarm report runs/run-TIME";
    let mut report = Running::start(line, &words(line, &[("runs/run-TIME", run.display().to_string())]), &farm_dir);
    report.wait_for("report: ");
    cover(line);
    let line = "gaitfarm farm --simulation worker";
    let mut fast = Running::start(line, &words(line, &[]), &dir("farm-worker"));
    fast.wait_for("combined");
    fast.stop();
    cover(line);
    let line = "gaitfarm farm --robustness off";
    let mut robust = Running::start(line, &words(line, &[]), &dir("farm-robust"));
    robust.wait_for("combined");
    robust.stop();
    cover(line);
    let line = "gaitfarm farm --optimizer cmaes|policy-gradient|hill-climber --budget 500";
    let optimizer_dir = dir("farm-optimizer");
    let cmaes = words(line, &[("cmaes|policy-gradient|hill-climber", "cmaes".into())]);
    let mut optimized = Running::start(line, &cmaes, &optimizer_dir);
    optimized.wait_for("combined");
    optimized.stop();
    cover(line);
    let line = "gaitfarm report --out DIR runs/run-A runs/run-B";
    let compared = [
        ("DIR", dir("compared").display().to_string()),
        ("runs/run-A", run.display().to_string()),
        ("runs/run-B", run_dir(&optimizer_dir, "run-").display().to_string()),
    ];
    Running::start(line, &words(line, &compared), &farm_dir).wait_for("report: ");
    cover(line);
    let line = "gaitfarm compare runs/run-A runs/run-B";
    let same = [("runs/run-A", run.display().to_string()), ("runs/run-B", run.display().to_string())];
    Running::start(line, &words(line, &same), &farm_dir).wait_for("the same run");
    cover(line);
    let line = "gaitfarm campaign bench/campaigns/optimizers.json";
    let campaign_dir = dir("campaign");
    let mut campaign =
        Running::start(line, &words(line, &[("bench/campaigns/", repository("bench/campaigns/"))]), &campaign_dir);
    campaign.wait_for("campaign optimizers: 20 runs");
    let made = run_dir(&campaign_dir, "campaign-optimizers-");
    campaign.wait_until("a stored evaluation", || campaign_evaluations(&made) > 0);
    campaign.stop();
    cover(line);
    let line = "gaitfarm campaign --resume --dir runs/campaign-NAME-TIME";
    let stored_before = campaign_evaluations(&made);
    let resume = words(line, &[("runs/campaign-NAME-TIME", made.display().to_string())]);
    let mut resumed = Running::start(line, &resume, &campaign_dir);
    resumed.wait_until("an evaluation not stored before", || campaign_evaluations(&made) > stored_before);
    resumed.stop();
    cover(line);
    let line = "gaitfarm farm --dashboard";
    let mut watched = Running::start(line, &words(line, &[]), &dir("farm-dashboard"));
    let page = fetch_page(&watched.wait_for("dashboard at http://"));
    assert!(page.contains("<html") || page.contains("<!DOCTYPE"), "the dashboard's page: {page:.300}");
    watched.stop();
    cover(line);
    let line = "gaitfarm coordinator --print-config";
    Running::start(line, &words(line, &[]), &files).wait_for("\"seed\"");
    cover(line);
    let line = "gaitfarm router --zenoh-config deploy/router.json5 --users FILE";
    let replaced = [("deploy/", repository("deploy/")), ("FILE", users.display().to_string())];
    let mut router = Running::start(line, &words(line, &replaced), &files);
    router.wait_for("router serving");
    router.stop();
    cover(line);
    let line = "gaitfarm demo";
    let mut demo = Running::start(line, &words(line, &[]), &files);
    demo.wait_for("known gait");
    demo.stop();
    cover(line);
    let line = "gaitfarm eval --params default|FILE.json";
    let mut eval = Running::start(line, &words(line, &[("default|FILE.json", "default".into())]), &dir("eval"));
    eval.wait_for("servo-frames at full duty");
    cover(line);

    // The calibration's commands: each to its first stored measurement.
    let calibration = dir("calibration");
    let line = "gaitfarm calibrate";
    let mut calibrate = Running::start(line, &words(line, &[]), &calibration);
    let stored = run_dir_when_made(&mut calibrate, &calibration, "calibration-");
    calibrate.wait_until("a stored measurement", || has_measurement(&stored));
    calibrate.stop();
    cover(line);
    let line = "gaitfarm calibrate --resume --run-dir DIR";
    let measured_before = measurements_stored(&stored);
    let mut resumed = Running::start(line, &words(line, &[("DIR", stored.display().to_string())]), &calibration);
    resumed.wait_until("a measurement not stored before", || measurements_stored(&stored) > measured_before);
    resumed.stop();
    cover(line);
    for (line, replaced) in [
        ("gaitfarm calibrate --farm", vec![]),
        (
            "gaitfarm calibrate --from DIR/calibration.json --iterations 0",
            vec![("DIR/calibration.json", files.join("calibration.json").display().to_string())],
        ),
        (
            "gaitfarm calibrate --turning-set auto --backward-set best-backward.json",
            vec![("best-backward.json", files.join("best-backward.json").display().to_string())],
        ),
    ] {
        let cwd = dir(&format!("calibration-{}", covered.borrow().len()));
        let mut calibrate = Running::start(line, &words(line, &replaced), &cwd);
        let stored = run_dir_when_made(&mut calibrate, &cwd, "calibration-");
        calibrate.wait_until("a stored measurement", || has_measurement(&stored));
        calibrate.stop();
        cover(line);
    }

    // The benchmarks, each for a few seconds on small inputs (the runs above, the known gait):
    // seen to start and to keep going, then stopped. In full each takes minutes, and
    // docs/benchmarks.md records what they measure. Two show their help only: `bench chaos`
    // needs root, and its network namespaces would outlive a run stopped early; `bench mujoco`
    // needs pip's mujoco, which is no prerequisite of the tests.
    let finished = files.join("runs/small");
    let config = files.join("small.json");
    std::fs::write(&config, r#"{"ga": {"population": 4}}"#).expect("written");
    let small = Command::new(env!("CARGO_BIN_EXE_gaitfarm"))
        .args(["farm", "--generations", "1", "--no-report", "--config"])
        .arg(&config)
        .arg("--run-dir")
        .arg(&finished)
        .current_dir(&files)
        .output()
        .expect("runs");
    assert!(small.status.success(), "a small run for the benchmarks: {}", String::from_utf8_lossy(&small.stderr));
    let finished = finished.display().to_string();
    let known = files.join("runs/x/best-forward.json").display().to_string();
    let inputs = [
        ("runs/.../best-forward.json", known.clone()),
        ("FILE.json", known.clone()),
        ("runs/run-A", finished.clone()),
        ("runs/run-B", finished.clone()),
        ("runs/seed-1", finished.clone()),
        ("runs/seed-2", finished),
        (" ...", String::new()),
        ("DIR/calibration.json", files.join("calibration.json").display().to_string()),
    ];
    for line in lines.iter().filter(|l| l.starts_with("gaitfarm bench ")) {
        let names: Vec<String> = match line.strip_prefix("gaitfarm bench sim | ") {
            Some(_) => line["gaitfarm bench ".len()..].split(" | ").map(str::to_owned).collect(),
            None => vec![line.split_whitespace().nth(2).expect("a benchmark's name").to_owned()],
        };
        for name in names {
            let rest: Vec<String> =
                if line.contains(" | ") { vec![] } else { words(line, &inputs).into_iter().skip(2).collect() };
            let mut args = vec!["bench".to_owned(), name.clone()];
            args.extend(rest);
            if name == "chaos" || name == "mujoco" {
                args.push("--help".into());
                let output = Command::new(env!("CARGO_BIN_EXE_gaitfarm")).args(&args).output().expect("runs");
                let text = String::from_utf8_lossy(&output.stdout);
                assert!(
                    output.status.success() && text.contains(&format!("Usage: gaitfarm bench {name}")),
                    "`{line}` ({name}): {text}{}",
                    String::from_utf8_lossy(&output.stderr)
                );
                continue;
            }
            let mut bench = Running::start(&format!("{line} ({name})"), &args, &dir(&format!("bench-{name}")));
            bench.wait_for("");
            bench.keep_going(BENCH_SECONDS);
            bench.stop();
        }
        cover(line);
    }

    // The roles of a farm over hosts, against a router of the test's own where a farm's
    // router would be.
    let endpoint = "tcp/127.0.0.1:7447".to_owned();
    let network = dir("network");
    let mut test_router = Running::start("router", &["router".into(), "--listen".into(), endpoint.clone()], &network);
    test_router.wait_for("router serving");
    let at = |line: &str| words(line, &[("tcp/HOST:7447", endpoint.clone()), ("tcp/127.0.0.1:7447", endpoint.clone())]);
    let line = "gaitfarm robot-sim --connect tcp/127.0.0.1:7447 --robots 4 --name sim0";
    let mut robot_sim = Running::start(line, &at(line), &network);
    robot_sim.wait_for("robot-sim ready");
    cover(line);
    let line = "gaitfarm coordinator --run-dir DIR --connect tcp/HOST:7447";
    let run_dir_arg = [("DIR", network.join("run").display().to_string()), ("tcp/HOST:7447", endpoint.clone())];
    let mut coordinator = Running::start(line, &words(line, &run_dir_arg), &network);
    coordinator.wait_for("coordinator serving");
    cover(line);
    let line = "gaitfarm worker --connect tcp/HOST:7447";
    let mut worker = Running::start(line, &at(line), &network);
    worker.wait_for("claimed");
    cover(line);
    let line = "gaitfarm watch --connect tcp/HOST:7447";
    Running::start(line, &at(line), &network).wait_for("combined");
    cover(line);
    let line = "gaitfarm tap 'gaitfarm/**' --connect tcp/HOST:7447";
    Running::start(line, &at(line), &network).wait_for("gaitfarm/");
    cover(line);
    let line = "gaitfarm worker --job job.json|known";
    let one_job = words(line, &[("job.json|known", "known".into())]);
    Running::start(line, &one_job, &network).wait_for("\"combined\"");
    cover(line);
    let line = "gaitfarm robot-sim --realtime ...";
    let mut realtime = at(line);
    realtime.retain(|w| w != "...");
    realtime.extend(["--name".into(), "rt".into()]);
    Running::start(line, &realtime, &network).wait_for("robot-sim ready");
    cover(line);
    let line = "gaitfarm dashboard --connect tcp/HOST:7447";
    let mut dashboard = Running::start(line, &at(line), &network);
    fetch_page(&dashboard.wait_for("at http://"));
    cover(line);
    drop((worker, coordinator, robot_sim, test_router));

    let covered = covered.into_inner();
    let missing: Vec<&String> = lines.iter().filter(|l| !covered.contains(l)).collect();
    assert!(missing.is_empty(), "README commands this test does not run: {missing:?}");
}

/// Waits for the command to make its `runs/PREFIX*` directory; returns it.
fn run_dir_when_made(running: &mut Running, cwd: &Path, prefix: &str) -> PathBuf {
    running.wait_until("a run directory", || {
        std::fs::read_dir(cwd.join("runs"))
            .map(|entries| entries.flatten().any(|e| e.file_name().to_string_lossy().starts_with(prefix)))
            .unwrap_or(false)
    });
    run_dir(cwd, prefix)
}
