//! robot-sim as a process: what a worker sees over zenoh.

mod harness;

use gaitfarm_net::connect::{ROBOT_MESSAGE_LIMIT, RpcError, call};
use gaitfarm_protocol::calibration::{Boundary, CalibrationTable};
use gaitfarm_protocol::client_to_robot::{Command, Request, RobotConfig, Step, Surface};
use gaitfarm_protocol::codec::CodecError;
use gaitfarm_protocol::robot_to_client::{CLAIM_LEASE, Clock, Reply, RobotError, Stepped};
use gaitfarm_protocol::sensors::{Pose2, SensorFrame};
use gaitfarm_protocol::walk_polar::Normalisation;
use gaitfarm_protocol::{ClientId, HeadRequest, WalkRequest, codec, keys};
use gaitfarm_robot_sim::client::ClientError;
use gaitfarm_robot_sim::robot::default_config;
use harness::Deployment;
use std::time::Duration;
use zenoh::query::ConsolidationMode;

fn walk(i: usize) -> WalkRequest {
    // A request that changes every second, so that blending and all three speeds are exercised.
    let t = i as f64 / 30.0;
    WalkRequest {
        forward_mm_s: 200.0 * (t * 0.7).cos(),
        left_mm_s: 60.0 * (t * 0.4).sin(),
        turn_rad_s: 0.6 * (t * 0.5).sin(),
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn two_processes_with_the_same_seed_produce_bit_identical_sensor_data() {
    let mut deployment = Deployment::new().await;
    let a = deployment.robot_sim("alpha", 1, &[]).await.remove(0);
    let b = deployment.robot_sim("beta", 1, &[]).await.remove(0);
    let client = deployment.client("twin-tester").await;
    let (mut ra, mut rb) = (client.robot(&a).await, client.robot(&b).await);
    let config = RobotConfig {
        seed: 99,
        surface: Surface::HardFloor,
        start: Pose2 { x_mm: -1200.0, y_mm: 150.0, theta_rad: -0.2 },
        ..default_config()
    };
    for robot in [&ra, &rb] {
        robot.claim().await.unwrap();
        robot.configure(config.clone()).await.unwrap();
    }
    for i in 0..150 {
        let head = HeadRequest { tilt_rad: -0.1, pan_rad: 0.2 * (i as f64 * 0.05).sin() };
        let mut fa = ra.step(walk(i), head).await.unwrap();
        let mut fb = rb.step(walk(i), head).await.unwrap();
        // Wall-clock work time is the only field allowed to differ.
        fa.work_us = 0;
        fb.work_us = 0;
        assert_eq!(codec::encode(&fa).unwrap(), codec::encode(&fb).unwrap(), "frame {} differs", fa.frame);
    }
}

async fn raw_request(session: &zenoh::Session, key: String, payload: Vec<u8>) -> Reply {
    let replies = session
        .get(&key)
        .payload(payload)
        .consolidation(ConsolidationMode::None)
        .timeout(Duration::from_secs(10))
        .await
        .unwrap();
    let reply = replies.recv_async().await.expect("a reply");
    codec::decode::<Reply>(&reply.result().unwrap().payload().to_bytes()).unwrap()
}

#[tokio::test(flavor = "multi_thread")]
async fn bad_requests_get_error_replies_and_the_process_keeps_serving() {
    let mut deployment = Deployment::new().await;
    let robot = deployment.robot_sim("target", 1, &[]).await.remove(0);
    let session = &deployment.router;
    let key = keys::robot_rpc(&robot);

    // Raw bytes that are no request at all, and a request of another protocol version.
    let raw = |payload: Vec<u8>| raw_request(session, key.clone(), payload);
    assert!(matches!(raw(b"hello robot".to_vec()).await, Reply::Error(RobotError::Malformed(_))));
    let mut other_version =
        codec::encode(&Request { client: ClientId::new("x").unwrap(), command: Command::Describe }).unwrap();
    other_version[2] = 0xEE;
    match raw(other_version).await {
        Reply::Error(RobotError::Malformed(reason)) => assert!(reason.contains("version"), "{reason}"),
        other => panic!("{other:?}"),
    }

    // A renewal from someone who holds nothing.
    let stranger = Request { client: ClientId::new("ghost").unwrap(), command: Command::Renew };
    let reply: Reply = call(session, &keys::robot_rpc(&robot), &stranger, Duration::from_secs(10)).await.unwrap();
    assert!(matches!(reply, Reply::Error(RobotError::NotHolder { .. })), "{reply:?}");

    let client = deployment.client("tester").await;
    let mut rc = client.robot(&robot).await;
    let refused = |result: Result<(), ClientError>| match result {
        Err(ClientError::Refused { error, .. }) => error,
        other => panic!("expected a refusal, got {other:?}"),
    };
    // Commands before a claim.
    assert!(matches!(refused(rc.reset().await), RobotError::NotHolder { .. }));
    rc.claim().await.unwrap();
    // Out-of-range and non-finite values.
    let mut gait = default_config().gait;
    gait.gp_f = f64::NAN;
    let error = refused(rc.configure(RobotConfig { gait, ..default_config() }).await);
    assert!(matches!(&error, RobotError::InvalidParams(m) if m.contains("gp_f")), "{error}");
    gait.gp_f = 2.0;
    assert!(matches!(
        refused(rc.configure(RobotConfig { gait, ..default_config() }).await),
        RobotError::InvalidParams(_)
    ));
    let far = RobotConfig { start: Pose2 { x_mm: 1e9, y_mm: 0.0, theta_rad: 0.0 }, ..default_config() };
    assert!(matches!(refused(rc.configure(far).await), RobotError::InvalidRequest(_)));
    // A configuration too large for the robot link is refused by the client before it is sent.
    let mut table = CalibrationTable::uncalibrated(Normalisation::default());
    table.headings = vec![[Boundary { r: 1.0, correction: [0.0; 3], gait: Some(default_config().gait) }; 3]; 500];
    let huge = RobotConfig { calibration: Some(Box::new(table)), ..default_config() };
    match rc.configure(huge).await {
        Err(ClientError::Rpc(RpcError::Codec { source: CodecError::TooLarge { len, .. }, .. })) => {
            assert!(len > ROBOT_MESSAGE_LIMIT)
        }
        other => panic!("expected the client to refuse the message, got {other:?}"),
    }
    let bad_walk = WalkRequest { forward_mm_s: f64::INFINITY, ..WalkRequest::STAND };
    match rc.step(bad_walk, HeadRequest::default()).await {
        Err(ClientError::Refused { error: RobotError::InvalidRequest(m), .. }) => assert!(m.contains("forward_mm_s")),
        other => panic!("{other:?}"),
    }
    let bad_head = HeadRequest { tilt_rad: 1.0, pan_rad: 0.0 };
    assert!(rc.step(WalkRequest::STAND, bad_head).await.is_err());
    // The wrong clock.
    assert!(matches!(
        refused(rc.drive(WalkRequest::STAND, HeadRequest::default()).await),
        RobotError::WrongClock { clock: Clock::Lockstep, .. }
    ));

    // Still serving, and nothing of the above changed the robot.
    let frame = rc.step(WalkRequest::STAND, HeadRequest::default()).await.unwrap();
    assert_eq!(frame.frame, 1);
    let info = rc.describe().await.unwrap();
    assert_eq!(info.config, default_config());
}

/// Asks raw step bytes of the robot, one query after the other, and returns every answer.
async fn raw_steps(session: &zenoh::Session, robot: &gaitfarm_protocol::RobotId, asks: Vec<Vec<u8>>) -> Vec<Stepped> {
    let steps = session
        .declare_querier(keys::robot_steps(robot))
        .consolidation(ConsolidationMode::None)
        .timeout(Duration::from_secs(5))
        .await
        .unwrap();
    // A new session learns of the robot's queryable a moment after it connects.
    while !steps.matching_status().await.unwrap().matching() {
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    // Each ask's answer, if any: the robot keeps its holder's query open after answering it
    // (the stream's later steps may come as puts), and ends any other query without an answer.
    let mut received = Vec::new();
    for bytes in asks {
        let replies = steps.get().payload(bytes).await.unwrap();
        if let Ok(reply) = replies.recv_async().await {
            received.push(codec::decode::<Stepped>(&reply.result().unwrap().payload().to_bytes()).unwrap());
        }
    }
    received
}

#[tokio::test(flavor = "multi_thread")]
async fn a_streams_later_steps_travel_as_puts_and_no_observer_sees_a_frame() {
    let mut deployment = Deployment::new().await;
    let robot = deployment.robot_sim("streamer", 1, &[]).await.remove(0);
    let observer = deployment.client("observer").await;
    let everything = observer.session.declare_subscriber("gaitfarm/**").await.unwrap();
    let client = deployment.client("holder").await;
    let mut rc = client.robot(&robot).await;
    rc.claim().await.unwrap();
    for i in 0..20 {
        let frame = rc.step(walk(i), HeadRequest::default()).await.unwrap();
        assert_eq!(frame.frame, i as u64 + 1);
    }
    // What the observer saw: the steps after the first, as puts on the steps key, and not
    // one frame (the answers travel on the holder's query alone).
    tokio::time::sleep(Duration::from_millis(300)).await;
    let mut put_steps = Vec::new();
    while let Ok(Some(sample)) = everything.try_recv() {
        assert_eq!(sample.key_expr().as_str(), keys::robot_steps(&robot), "the observer drew robot traffic");
        let step: Step = codec::decode(&sample.payload().to_bytes()).unwrap();
        put_steps.push(step.number);
    }
    assert_eq!(put_steps, (2..=20).collect::<Vec<u64>>(), "the first step opens the stream by query");

    // A put of a stream the robot holds no query of (a stranger's, or the holder's own new
    // one) is answered nowhere and moves nothing; its sender would ask it by query.
    let before = rc.describe().await.unwrap().time_s;
    let holder = client.presence.client.clone();
    let stranger = observer.presence.client.clone();
    for (client, stream) in [(holder.clone(), 12345), (stranger, 1)] {
        let step = Step { client, stream, number: 1, walk: walk(0), head: HeadRequest::default() };
        observer.session.put(keys::robot_steps(&robot), codec::encode(&step).unwrap()).await.unwrap();
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert_eq!(rc.describe().await.unwrap().time_s, before, "a step outside the open stream walked the robot");
    // The holder's own stream goes on where it was.
    assert_eq!(rc.step(walk(20), HeadRequest::default()).await.unwrap().frame, 21);
}

#[tokio::test(flavor = "multi_thread")]
async fn repeated_late_stray_and_broken_steps_change_nothing() {
    let mut deployment = Deployment::new().await;
    let robot = deployment.robot_sim("stepper", 1, &[]).await.remove(0);
    let client = deployment.client("holder").await;
    let holder = client.presence.client.clone();
    client.robot(&robot).await.claim().await.unwrap();
    let step = |stream: u64, number: u64, forward: f64| {
        let walk = WalkRequest { forward_mm_s: forward, ..WalkRequest::STAND };
        codec::encode(&Step { client: holder.clone(), stream, number, walk, head: HeadRequest::default() }).unwrap()
    };
    let frame_of = |stepped: &Stepped| match &stepped.reply {
        Reply::Sensors(frame) => (frame.frame, frame.time_s),
        other => panic!("step {} refused: {other:?}", stepped.number),
    };
    // Garbage, step 1, step 2 twice (a repeat), step 1 again (a late repeat), step 3; then a
    // new stream of the same client (a restarted worker) that counts from 1 again.
    let asks = vec![
        b"not a step".to_vec(),
        step(7, 1, 100.0),
        step(7, 2, 100.0),
        step(7, 2, 100.0),
        step(7, 1, 100.0),
        step(7, 3, 0.0),
        step(8, 1, 0.0),
    ];
    let mut answers = raw_steps(&client.session, &robot, asks).await;
    let garbage = answers.remove(0);
    assert!(matches!(garbage.reply, Reply::Error(RobotError::Malformed(_))), "{garbage:?}");
    let numbers: Vec<(u64, u64)> = answers.iter().map(|a| (a.stream, a.number)).collect();
    assert_eq!(
        numbers,
        [(7, 1), (7, 2), (7, 2), (7, 3), (8, 1)],
        "a repeat is answered, a late repeat is not, and garbage is refused"
    );
    assert_eq!(answers[1], answers[2], "a repeat gets the very same frame");
    let frames: Vec<u64> = answers.iter().map(|a| frame_of(a).0).collect();
    assert_eq!(frames, [1, 2, 2, 3, 4], "a repeat does not walk the robot further");

    // Someone else's step is refused on its own key, and the holder's robot does not move.
    let stranger = deployment.client("stranger").await;
    let id = stranger.presence.client.clone();
    let theirs = codec::encode(&Step {
        client: id.clone(),
        stream: 9,
        number: 1,
        walk: WalkRequest::STAND,
        head: HeadRequest::default(),
    })
    .unwrap();
    let refused = raw_steps(&stranger.session, &robot, vec![theirs]).await;
    assert!(
        matches!(&refused[..], [Stepped { number: 1, reply: Reply::Error(RobotError::HeldByOther { .. }), .. }]),
        "{refused:?}"
    );
    let info = client.robot(&robot).await.describe().await.unwrap();
    assert_eq!(info.time_s, frame_of(&answers[4]).1, "the robot has delivered four frames");
}

#[tokio::test(flavor = "multi_thread")]
async fn a_claim_lasts_while_its_holder_talks_and_ends_soon_after_it_falls_silent() {
    let mut deployment = Deployment::new().await;
    let robot = deployment.robot_sim("shared", 1, &[]).await.remove(0);
    let first = deployment.client("first").await;
    let second = deployment.client("second").await;
    let holder = first.robot(&robot).await;
    holder.claim().await.unwrap();
    let held_by_first = |result: Result<(), ClientError>| match result {
        Err(ClientError::Refused { error: RobotError::HeldByOther { holder }, .. }) => holder.as_str() == "first",
        _ => false,
    };
    // Renewed in the background, the claim outlives its lease many times over.
    let keeper = holder.keep_claimed();
    let contender = second.robot(&robot).await;
    tokio::time::sleep(CLAIM_LEASE * 2).await;
    assert!(held_by_first(contender.claim().await), "the claim ended while its holder renewed it");
    // The holder falls silent (as a frozen or cut-off worker does): the robot is free again
    // within the lease, and the former holder learns that it lost the claim.
    drop(keeper);
    let silent_since = tokio::time::Instant::now();
    while held_by_first(contender.claim().await) {
        assert!(silent_since.elapsed() < CLAIM_LEASE + Duration::from_secs(3), "the claim outlived its lease");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert!(silent_since.elapsed() >= CLAIM_LEASE - Duration::from_millis(1100), "released before the lease ended");
    assert_eq!(
        second.robot(&robot).await.describe().await.unwrap().holder.map(|h| h.to_string()),
        Some("second".into())
    );
    assert!(matches!(holder.renew().await, Err(ClientError::Refused { error: RobotError::HeldByOther { .. }, .. })));
    // A clean release frees the robot at once.
    contender.release().await.unwrap();
    holder.claim().await.unwrap();
}

#[tokio::test(flavor = "multi_thread")]
async fn one_process_serves_several_robots_each_under_its_own_key() {
    let mut deployment = Deployment::new().await;
    let robots = deployment.robot_sim("multi", 3, &[]).await;
    let client = deployment.client("counter").await;
    for (i, robot) in robots.iter().enumerate() {
        let mut rc = client.robot(robot).await;
        rc.claim().await.unwrap();
        // Step each robot a different number of times; each keeps its own clock.
        for _ in 0..=i {
            rc.step(WalkRequest::STAND, HeadRequest::default()).await.unwrap();
        }
    }
    for (i, robot) in robots.iter().enumerate() {
        let info = client.robot(robot).await.describe().await.unwrap();
        assert_eq!(&info.robot, robot);
        assert!((info.time_s - (i + 1) as f64 / 30.0).abs() < 0.01, "{robot}: {}", info.time_s);
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn a_realtime_robot_publishes_frames_as_wall_time_passes() {
    let mut deployment = Deployment::new().await;
    let robot = deployment.robot_sim("live", 1, &["--realtime"]).await.remove(0);
    let client = deployment.client("driver").await;
    let mut rc = client.robot(&robot).await;
    let frames = client.session.declare_subscriber(keys::robot_sensors(&robot)).await.unwrap();
    rc.claim().await.unwrap();
    rc.drive(WalkRequest { forward_mm_s: 200.0, ..WalkRequest::STAND }, HeadRequest::default()).await.unwrap();
    assert!(matches!(
        rc.step(WalkRequest::STAND, HeadRequest::default()).await,
        Err(ClientError::Refused { error: RobotError::WrongClock { clock: Clock::Realtime, .. }, .. })
    ));
    let started = tokio::time::Instant::now();
    let mut received: Vec<SensorFrame> = Vec::new();
    while started.elapsed() < Duration::from_secs(2) {
        if let Ok(Ok(sample)) = tokio::time::timeout(Duration::from_millis(200), frames.recv_async()).await {
            received.push(codec::decode(&sample.payload().to_bytes()).unwrap());
        }
    }
    // About 60 frames in 2 s of wall time; a loaded machine may lag, never run ahead.
    assert!(received.len() >= 20 && received.len() <= 66, "{} frames in 2 s", received.len());
    for pair in received.windows(2) {
        assert_eq!(pair[1].frame, pair[0].frame + 1, "a frame was lost");
    }
    let last = received.last().unwrap();
    assert!(last.ground_truth.planar.x_mm > default_config().start.x_mm + 50.0, "the robot did not walk");
}

/// The names of a process's threads (zenoh names its runtimes' threads `rx-0`, `acc-0`, ...).
fn thread_names(pid: u32) -> Vec<String> {
    let tasks = std::fs::read_dir(format!("/proc/{pid}/task")).unwrap();
    tasks
        .filter_map(|task| std::fs::read_to_string(task.ok()?.path().join("comm")).ok())
        .map(|n| n.trim().to_owned())
        .collect()
}

#[tokio::test(flavor = "multi_thread")]
async fn the_ends_of_a_robot_link_watch_sockets_on_zenohs_reader_threads_and_a_router_keeps_its_pools() {
    let mut deployment = Deployment::new().await;
    deployment.robot_sim("threads", 1, &[]).await;
    let listen = harness::free_endpoint();
    deployment.spawn_alone("router", &["router", "--listen", &listen]);
    tokio::time::sleep(Duration::from_secs(2)).await;
    let robot_sim = thread_names(deployment.pid("threads").unwrap());
    assert!(robot_sim.iter().any(|n| n.starts_with("rx-")), "zenoh's readers run: {robot_sim:?}");
    assert!(
        !robot_sim.iter().any(|n| n.starts_with("acc-") || n.starts_with("net-")),
        "robot-sim watches its sockets on the readers' threads: {robot_sim:?}"
    );
    let router = thread_names(deployment.pid("router").unwrap());
    assert!(router.iter().any(|n| n.starts_with("net-")), "the router keeps zenoh's own pools: {router:?}");
}
