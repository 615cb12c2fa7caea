//! A client whose step goes unanswered puts it again, and skips answers to other steps. The
//! robot here is a bare zenoh subscriber over a real loopback session that drops the first put
//! of each step, as a robot would never see a put lost to a declaration race.

use gaitfarm_protocol::client_to_robot::Step;
use gaitfarm_protocol::connect::{ConnectArgs, Mode};
use gaitfarm_protocol::robot_to_client::{Reply, Stepped};
use gaitfarm_protocol::{ClientId, HeadRequest, RobotId, WalkRequest, codec, keys};
use gaitfarm_robot_sim::client::{Presence, RobotClient};
use gaitfarm_robot_sim::robot::SimRobot;
use gaitfarm_robot_sim::server::default_config;
use gaitfarm_robot_sim::world::SolverSettings;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

#[tokio::test(flavor = "multi_thread")]
async fn an_unanswered_step_is_put_again() {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let robot_side = ConnectArgs { mode: Some(Mode::Router), listen: vec![endpoint.clone()], ..ConnectArgs::default() }
        .open()
        .await
        .unwrap();
    let client_side = ConnectArgs::connecting_to(endpoint).open().await.unwrap();
    let robot = RobotId::new("flaky-0").unwrap();
    let client = ClientId::new("patient").unwrap();

    let frame = SimRobot::new(default_config(), SolverSettings::PRODUCTION)
        .unwrap()
        .step(WalkRequest::STAND, HeadRequest::default());
    let seen: Arc<Mutex<Vec<u64>>> = Arc::default();
    let (answers, puts) = (robot_side.clone(), seen.clone());
    let answer_key = keys::robot_stepped(&robot, &client);
    let _robot = robot_side
        .declare_subscriber(keys::robot_steps(&robot))
        .callback(move |sample| {
            let step: Step = codec::decode(&sample.payload().to_bytes()).unwrap();
            let mut puts = puts.lock().unwrap();
            puts.push(step.number);
            if puts.iter().filter(|&&n| n == step.number).count() == 2 {
                // Answers to an older step and to another stream first: the client must skip them.
                let stale = Stepped { stream: step.stream, number: step.number - 1, reply: Reply::Done };
                answers.put(answer_key.clone(), codec::encode(&stale).unwrap()).wait().unwrap();
                let other_stream = Stepped { stream: step.stream ^ 1, number: step.number, reply: Reply::Done };
                answers.put(answer_key.clone(), codec::encode(&other_stream).unwrap()).wait().unwrap();
                let answer = Stepped {
                    stream: step.stream,
                    number: step.number,
                    reply: Reply::Sensors(Box::new(frame.clone())),
                };
                answers.put(answer_key.clone(), codec::encode(&answer).unwrap()).wait().unwrap();
            }
        })
        .await
        .unwrap();

    let presence = Presence::declare(&client_side, client).await.unwrap();
    let mut robot_client = RobotClient::new(&client_side, &presence, robot);
    let started = Instant::now();
    for number in 1..=2u64 {
        let got = robot_client.step(WalkRequest::STAND, HeadRequest::default()).await.unwrap();
        assert_eq!(got.frame, 1, "step {number}");
    }
    assert_eq!(*seen.lock().unwrap(), [1, 1, 2, 2], "each step was put twice");
    assert!(started.elapsed() >= Duration::from_millis(400), "the client waited before putting a step again");
}
