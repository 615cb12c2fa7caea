//! A deployment of real gaitfarm processes for a test: a zenoh router in the test process on a
//! free loopback port, and child processes of the built `gaitfarm` binary connected to it,
//! each logging to its own file. Dropping the deployment kills the children; if the test is
//! failing, every child's log is printed first.

#![allow(dead_code)]

use gaitfarm_coordinator::evolution::store::Store;
use gaitfarm_net::connect::{ConnectArgs, Mode};
use gaitfarm_protocol::{ClientId, RobotId};
use gaitfarm_robot_sim::client::{Presence, RobotClient, wait_for_robot};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;
use zenoh::Session;

pub struct Deployment {
    pub endpoint: String,
    pub router: Session,
    logs: tempfile::TempDir,
    children: Vec<(String, Child)>,
}

impl Deployment {
    pub async fn new() -> Self {
        let endpoint = free_endpoint();
        let router = ConnectArgs { mode: Some(Mode::Router), listen: vec![endpoint.clone()], ..ConnectArgs::default() }
            .open()
            .await
            .expect("the test router opens");
        Self { endpoint, router, logs: tempfile::tempdir().unwrap(), children: Vec::new() }
    }

    /// Starts `gaitfarm ARGS... --connect ENDPOINT`, logging to `NAME.log`.
    pub fn spawn(&mut self, name: &str, args: &[&str]) {
        let endpoint = self.endpoint.clone();
        let mut with_endpoint = args.to_vec();
        with_endpoint.extend(["--connect", &endpoint]);
        self.spawn_alone(name, &with_endpoint);
    }

    /// Starts `gaitfarm ARGS...` as given (a farm, which brings its own router), logging its
    /// standard output and error to `NAME.log`.
    pub fn spawn_alone(&mut self, name: &str, args: &[&str]) {
        self.spawn_command(name, Command::new(env!("CARGO_BIN_EXE_gaitfarm")), args);
    }

    /// Starts `gaitfarm ARGS...` inside the network namespace `netns` (a host of its own).
    pub fn spawn_in_netns(&mut self, netns: &str, name: &str, args: &[&str]) {
        let mut command = Command::new("ip");
        command.args(["netns", "exec", netns, env!("CARGO_BIN_EXE_gaitfarm")]);
        self.spawn_command(name, command, args);
    }

    fn spawn_command(&mut self, name: &str, mut command: Command, args: &[&str]) {
        let log = std::fs::File::create(self.log_path(name)).unwrap();
        let child = command
            .args(args)
            .env("RUST_LOG", "debug,zenoh=warn")
            .stdin(Stdio::null())
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .spawn()
            .expect("gaitfarm starts");
        self.children.push((name.to_owned(), child));
    }

    /// Runs `gaitfarm ARGS... --connect ENDPOINT` to completion and returns its standard
    /// output; its standard error goes to `NAME.log`.
    pub async fn run(&self, name: &str, args: &[&str]) -> String {
        let endpoint = self.endpoint.clone();
        let mut with_endpoint = args.to_vec();
        with_endpoint.extend(["--connect", &endpoint]);
        self.run_alone(name, &with_endpoint).await
    }

    /// Runs `gaitfarm ARGS...` as given to completion and returns its standard output.
    pub async fn run_alone(&self, name: &str, args: &[&str]) -> String {
        let log = std::fs::File::create(self.log_path(name)).unwrap();
        let mut command = tokio::process::Command::new(env!("CARGO_BIN_EXE_gaitfarm"));
        command.args(args).env("RUST_LOG", "info,zenoh=warn").stdin(Stdio::null()).stderr(log);
        let output = command.output().await.expect("gaitfarm runs");
        let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
        if !output.status.success() {
            let log = std::fs::read_to_string(self.log_path(name)).unwrap_or_default();
            panic!("{name} failed with {}:\n{log}", output.status);
        }
        stdout
    }

    /// Starts a robot-sim process serving robots NAME-0 .. NAME-(robots-1) and waits until all
    /// of them are ready.
    pub async fn robot_sim(&mut self, name: &str, robots: usize, extra: &[&str]) -> Vec<RobotId> {
        let count = robots.to_string();
        let mut args = vec!["robot-sim", "--name", name, "--robots", &count];
        args.extend_from_slice(extra);
        self.spawn(name, &args);
        let ids: Vec<RobotId> = (0..robots).map(|i| RobotId::new(format!("{name}-{i}")).unwrap()).collect();
        for id in &ids {
            assert!(wait_for_robot(&self.router, id, Duration::from_secs(30)).await, "robot {id} did not appear");
        }
        ids
    }

    /// A client in a session of its own, connected to the router.
    pub async fn client(&self, name: &str) -> Client {
        let session = ConnectArgs::connecting_to(self.endpoint.clone()).open().await.expect("a client session opens");
        let presence = Presence::declare(&session, ClientId::new(name).unwrap()).await.unwrap();
        Client { session, presence }
    }

    fn log_path(&self, name: &str) -> PathBuf {
        self.logs.path().join(format!("{name}.log"))
    }

    /// The log a child has written so far.
    pub fn log(&self, name: &str) -> String {
        std::fs::read_to_string(self.log_path(name)).unwrap_or_default()
    }

    /// Waits until a child's log satisfies `condition`, failing with `what` after `timeout`.
    pub async fn wait_for_log(&self, name: &str, timeout: Duration, what: &str, condition: impl Fn(&str) -> bool) {
        let deadline = tokio::time::Instant::now() + timeout;
        while !condition(&self.log(name)) {
            assert!(tokio::time::Instant::now() < deadline, "{what} (within {timeout:?})");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// Waits for a spawned child to exit and returns whether it succeeded.
    pub async fn wait(&mut self, name: &str, timeout: Duration) -> bool {
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            let child = self.children.iter_mut().find(|(n, _)| n == name).map(|(_, c)| c);
            let Some(child) = child else { panic!("no child named {name}") };
            if let Some(status) = child.try_wait().unwrap() {
                return status.success();
            }
            assert!(tokio::time::Instant::now() < deadline, "{name} did not exit within {timeout:?}");
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }

    /// Sends SIGINT to a child, as Ctrl-C in its terminal would.
    pub fn interrupt(&mut self, name: &str) {
        self.signal(name, libc::SIGINT);
    }

    /// A running child's process id.
    pub fn pid(&self, name: &str) -> Option<u32> {
        self.children.iter().find(|(n, _)| n == name).map(|(_, child)| child.id())
    }

    /// Sends a signal to a child (SIGSTOP freezes it, SIGCONT thaws it).
    pub fn signal(&mut self, name: &str, signal: i32) {
        if let Some((_, child)) = self.children.iter_mut().find(|(n, _)| n == name) {
            // SAFETY: kill(2) on our own child's pid has no memory effects.
            unsafe { libc::kill(child.id() as i32, signal) };
        }
    }

    /// Kills a child with SIGKILL, as a crash would.
    pub fn kill(&mut self, name: &str) {
        if let Some((_, child)) = self.children.iter_mut().find(|(n, _)| n == name) {
            let _ = child.kill();
            let _ = child.wait();
        }
        // A later child may take the name (a restarted coordinator); its log goes elsewhere.
        let killed = format!("{name}-killed");
        let (from, to) = (self.log_path(name), self.log_path(&killed));
        if let Some((n, _)) = self.children.iter_mut().find(|(n, _)| n == name) {
            let _ = std::fs::rename(from, to);
            *n = killed;
        }
    }
}

impl Drop for Deployment {
    fn drop(&mut self) {
        for (_, child) in &mut self.children {
            let _ = child.kill();
            let _ = child.wait();
        }
        if std::thread::panicking() {
            for (name, _) in &self.children {
                let log = std::fs::read_to_string(self.log_path(name)).unwrap_or_default();
                eprintln!("===== log of {name} =====\n{log}");
            }
        }
    }
}

pub struct Client {
    pub session: Session,
    pub presence: Presence,
}

impl Client {
    /// A client of `robot`, once this session has seen it.
    pub async fn robot(&self, robot: &RobotId) -> RobotClient {
        RobotClient::connect(&self.session, &self.presence, robot.clone(), Duration::from_secs(20))
            .await
            .expect("the robot is visible")
    }
}

/// A run's final populations, and every evaluation's outcome by job.
pub type Results = (serde_json::Value, BTreeMap<String, serde_json::Value>);

/// A run's final populations (genes, origins, fitness) and every evaluation's outcome by job,
/// without what may differ between runs of the same seed (wall times, workers, attempts).
pub fn run_results(run: &Path) -> Results {
    let store = Store::open(&run.join("run.sqlite")).unwrap();
    let state: serde_json::Value = serde_json::from_str(&store.database().meta("state").unwrap().unwrap()).unwrap();
    let outcomes = store
        .evaluations_from(0)
        .unwrap()
        .into_iter()
        .map(|mut e| {
            e.outcome.wall_s = 0.0;
            (e.job_id.clone(), serde_json::to_value(&e.outcome).unwrap())
        })
        .collect();
    (state["populations"].clone(), outcomes)
}

/// A loopback endpoint on a port that was free a moment ago.
pub fn free_endpoint() -> String {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    format!("tcp/127.0.0.1:{port}")
}

/// A file of this repository (a shipped configuration, a script), as a path for an argument.
pub fn repository_file(path: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(path).display().to_string()
}

/// Arguments built as strings, as the spawning functions take them.
pub fn strs(args: &[String]) -> Vec<&str> {
    args.iter().map(String::as_str).collect()
}

/// What a test may need that a machine may lack, as `GAITFARM_SKIP` names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Prerequisite {
    /// root, for network namespaces, iptables and mounts
    Root,
    /// Chromium, for the dashboard in a real browser
    Browser,
    /// a Python with zenoh-python, for the example in another language
    Python,
}

impl Prerequisite {
    fn name(self) -> &'static str {
        match self {
            Prerequisite::Root => "root",
            Prerequisite::Browser => "browser",
            Prerequisite::Python => "python",
        }
    }
}

/// The variable that skips tests whose prerequisite is missing, knowingly: a comma-separated
/// list of `root`, `browser` and `python`.
pub const SKIP_ENV: &str = "GAITFARM_SKIP";

/// A test that cannot run here fails and says why, so that a missing prerequisite never reads
/// as a pass; only a user who names the prerequisite in `GAITFARM_SKIP` has it skipped (the test
/// prints `SKIPPED` and returns). `.ci/run` never sets it.
pub fn prerequisite_missing(prerequisite: Prerequisite, why: &str) {
    let skip = std::env::var(SKIP_ENV).unwrap_or_default();
    if skip.split(',').any(|s| s.trim() == prerequisite.name()) {
        eprintln!("SKIPPED ({SKIP_ENV} names {}): {why}", prerequisite.name());
        return;
    }
    panic!(
        "this test cannot run here: {why}. Provide it, or skip every test that needs it with {SKIP_ENV}={} (see the README)",
        prerequisite.name()
    );
}
