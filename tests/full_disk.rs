//! A full disk under the coordinator's store: the run's directory is a small tmpfs, filled to
//! the last byte after the first evaluations. The coordinator stops leasing and says why, the
//! workers keep what they could not hand in, and once the space is freed the run goes on by
//! itself and ends as the same run undisturbed: every evaluation stored once, nothing lost.
//! Mounting the tmpfs needs root, as CI has.

mod harness;

use gaitfarm_protocol::run_stream::RunStatus;
use harness::{Deployment, run_results};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

const PATIENCE: Duration = Duration::from_secs(240);
/// Four individuals and three generations: 4 + 2 + 2 evaluations.
const EVALUATIONS: usize = 8;

/// A tmpfs of a few MiB, unmounted when dropped.
struct SmallDisk {
    mount: PathBuf,
}

impl SmallDisk {
    fn mount(at: &Path) -> Result<Self, String> {
        std::fs::create_dir_all(at).map_err(|e| e.to_string())?;
        let status = Command::new("mount")
            .args(["-t", "tmpfs", "-o", "size=16m", "tmpfs"])
            .arg(at)
            .status()
            .map_err(|e| format!("cannot run mount: {e}"))?;
        if !status.success() {
            return Err(format!("mount -t tmpfs failed: {status}"));
        }
        Ok(Self { mount: at.to_owned() })
    }

    /// Writes a file until the disk has no byte left; returns its path.
    fn fill(&self) -> PathBuf {
        let filler = self.mount.join("filler");
        let mut file = std::fs::File::create(&filler).expect("the filler file opens");
        let chunk = vec![0u8; 64 * 1024];
        while file.write_all(&chunk).is_ok() {}
        // The last chunk may have been cut short; a byte at a time takes what is left.
        while file.write_all(&[0]).is_ok() {}
        let _ = file.flush();
        filler
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(&self.mount).status();
    }
}

/// Runs the farm (a coordinator, a robot-sim of two robots, two workers) with its run in `run`;
/// `during` is called once the first evaluations are committed.
async fn farm(run: &Path, config: &Path, during: impl AsyncFnOnce(&mut Deployment)) -> Deployment {
    let mut deployment = Deployment::new().await;
    let committed = deployment.router.declare_subscriber("gaitfarm/run/main/evaluations").await.unwrap();
    let (run, config) = (run.to_str().unwrap(), config.to_str().unwrap());
    deployment.spawn(
        "coordinator",
        &["coordinator", "--run-dir", run, "--config", config, "--generations", "3", "--seed", "21"],
    );
    deployment.robot_sim("sim", 2, &[]).await;
    for i in 0..2 {
        let (name, robot) = (format!("w{i}"), format!("sim-{i}"));
        deployment.spawn(&name, &["worker", "--name", &name, "--robot", &robot]);
    }
    for _ in 0..2 {
        tokio::time::timeout(PATIENCE, committed.recv_async()).await.expect("evaluations are committed").unwrap();
    }
    during(&mut deployment).await;
    assert!(deployment.wait("coordinator", PATIENCE).await, "the coordinator failed");
    deployment
}

/// The first status published that satisfies `condition`.
async fn status_where(
    statuses: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    condition: impl Fn(&RunStatus) -> bool,
) -> RunStatus {
    loop {
        let sample = tokio::time::timeout(PATIENCE, statuses.recv_async()).await.expect("a status").unwrap();
        if let Ok(status) = serde_json::from_slice::<RunStatus>(&sample.payload().to_bytes())
            && condition(&status)
        {
            return status;
        }
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn a_full_disk_pauses_the_run_which_goes_on_when_space_returns() {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        harness::prerequisite_missing(
            harness::Prerequisite::Root,
            "mounting a small tmpfs needs root (CI runs as root)",
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("config.json");
    std::fs::write(&config, r#"{"ga": {"population": 4}}"#).unwrap();
    let undisturbed_run = dir.path().join("undisturbed");
    farm(&undisturbed_run, &config, async |_| {}).await;

    let disk = match SmallDisk::mount(&dir.path().join("disk")) {
        Ok(disk) => disk,
        Err(error) => {
            harness::prerequisite_missing(
                harness::Prerequisite::Root,
                &format!("this machine cannot mount a tmpfs: {error}"),
            );
            return;
        }
    };
    let run = disk.mount.join("run");
    let deployment = farm(&run, &config, async |deployment| {
        let statuses = deployment.router.declare_subscriber("gaitfarm/run/main/status").await.unwrap();
        let filler = disk.fill();
        deployment
            .wait_for_log("coordinator", PATIENCE, "the coordinator pauses", |log| {
                log.contains("the run store cannot write: leasing paused")
            })
            .await;
        for worker in ["w0", "w1"] {
            deployment
                .wait_for_log(worker, PATIENCE, "the workers wait", |log| {
                    log.contains("the coordinator hands out no job for now")
                        || log.contains("the coordinator cannot store the result yet")
                })
                .await;
        }
        // Watchers are told why: the status carries the reason while the run is paused.
        let reason = status_where(&statuses, |s| s.paused.is_some()).await.paused.unwrap_or_default();
        assert!(reason.contains("full"), "the paused status says why: {reason}");
        // Its store retried every two seconds, in vain while the disk stays full.
        tokio::time::sleep(Duration::from_secs(5)).await;
        let log = deployment.log("coordinator");
        assert!(!log.contains("leasing goes on"), "the coordinator went on with a full disk:\n{log}");
        std::fs::remove_file(filler).unwrap();
        status_where(&statuses, |s| s.paused.is_none()).await;
    })
    .await;

    let log = deployment.log("coordinator");
    assert!(log.contains("the run store can write again; leasing goes on"), "{log}");
    let (undisturbed, disturbed) = (run_results(&undisturbed_run), run_results(&run));
    assert_eq!(undisturbed.1.len(), EVALUATIONS);
    assert!(disturbed == undisturbed, "the run on a disk that filled ended unlike the undisturbed one");
}
