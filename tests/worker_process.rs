//! The worker as a process, against robot-sim processes over zenoh.

mod harness;

use gaitfarm_protocol::client_to_robot::Surface;
use gaitfarm_protocol::known_gait::known_gait;
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::evaluation::{Job, Outcome, Settings, evaluate};
use gaitfarm_worker::in_process::InProcess;
use harness::Deployment;

fn job(seed: u64) -> Job {
    let mut backward = known_gait();
    backward.step_frames = 36.0;
    Job {
        forward_gait: known_gait(),
        backward_gait: backward,
        seed,
        surface: Surface::HardFloor,
        always_run_backward: false,
        body: gaitfarm_protocol::body::BodyVariant::NOMINAL,
    }
}

async fn in_process(job: &Job) -> Outcome {
    let mut robot = InProcess::new(SolverSettings::PRODUCTION);
    evaluate(&mut robot, job, &Settings::default(), None).await.unwrap()
}

fn without_wall_time(mut outcome: Outcome) -> Outcome {
    outcome.wall_s = 0.0;
    outcome
}

#[tokio::test(flavor = "multi_thread")]
async fn an_evaluation_is_the_same_in_process_and_through_a_robot_sim_process() {
    let mut deployment = Deployment::new().await;
    let robot = deployment.robot_sim("lock", 1, &[]).await.remove(0);
    let job = job(5);
    let job_file = tempfile::NamedTempFile::new().unwrap();
    std::fs::write(job_file.path(), serde_json::to_string(&job).unwrap()).unwrap();
    let path = job_file.path().to_str().unwrap();
    let published = deployment.router.declare_subscriber("gaitfarm/worker/*/fitness").await.unwrap();
    let stdout = deployment.run("worker", &["worker", "--job", path, "--robot", robot.as_str(), "--name", "w1"]).await;
    let remote: Outcome = serde_json::from_str(stdout.trim()).unwrap();
    let local = in_process(&job).await;
    // Bit-identical: the same seed and requests give the same frames, whichever way they travel.
    assert_eq!(without_wall_time(remote.clone()), without_wall_time(local));
    // The worker published the same outcome, as JSON, on its fitness key.
    let sample =
        tokio::time::timeout(std::time::Duration::from_secs(5), published.recv_async()).await.unwrap().unwrap();
    assert_eq!(sample.key_expr().as_str(), "gaitfarm/worker/w1/fitness");
    let json: Outcome = serde_json::from_slice(&sample.payload().to_bytes()).unwrap();
    assert_eq!(json, remote);
}

#[tokio::test(flavor = "multi_thread")]
async fn a_worker_driving_a_realtime_robot_scores_close_to_lockstep() {
    let mut deployment = Deployment::new().await;
    let robot = deployment.robot_sim("live", 1, &["--realtime"]).await.remove(0);
    let job = job(3);
    let job_file = tempfile::NamedTempFile::new().unwrap();
    std::fs::write(job_file.path(), serde_json::to_string(&job).unwrap()).unwrap();
    let path = job_file.path().to_str().unwrap();
    // As much wall time as simulated time: the robot keeps real time.
    let stdout = deployment.run("worker", &["worker", "--job", path, "--robot", robot.as_str(), "--realtime"]).await;
    let realtime: Outcome = serde_json::from_str(stdout.trim()).unwrap();
    let lockstep = in_process(&job).await;
    assert!(realtime.aborted.is_none());
    assert!(
        realtime.wall_s > 0.95 * realtime.simulated_s,
        "a real-time run of {} simulated s took {} s",
        realtime.simulated_s,
        realtime.wall_s
    );
    // The bound: a late frame makes the controller act on an older pose; within 15 fitness
    // points of lockstep (about 10 % of a good score).
    assert!(
        (realtime.combined - lockstep.combined).abs() < 15.0,
        "realtime {} vs lockstep {}",
        realtime.combined,
        lockstep.combined
    );
}
