//! A client whose step goes unanswered asks it again, and skips answers to other steps. The
//! robot here is a bare zenoh queryable over a real loopback session that leaves the first
//! query of each step unanswered, as a robot frozen for a moment would.

use gaitfarm_net::connect::{ConnectArgs, Mode};
use gaitfarm_protocol::client_to_robot::Step;
use gaitfarm_protocol::robot_to_client::{Reply, Stepped};
use gaitfarm_protocol::{ClientId, HeadRequest, RobotId, WalkRequest, codec, keys};
use gaitfarm_robot_sim::client::{Presence, RobotClient};
use gaitfarm_robot_sim::robot::SimRobot;
use gaitfarm_robot_sim::robot::default_config;
use gaitfarm_robot_sim::world::SolverSettings;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

#[tokio::test(flavor = "multi_thread")]
async fn an_unanswered_step_is_asked_again() {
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
    let asked = seen.clone();
    let _robot = robot_side
        .declare_queryable(keys::robot_steps(&robot))
        .callback(move |query| {
            let step: Step = codec::decode(&query.payload().unwrap().to_bytes()).unwrap();
            let mut asked = asked.lock().unwrap();
            asked.push(step.number);
            // Every ask after the first is answered: on a loaded machine an answer can come after
            // the client gave up on that query and asked again.
            if asked.iter().filter(|&&n| n == step.number).count() >= 2 {
                // Answers to an older step and to another stream first: the client must skip them.
                let stale = Stepped { stream: step.stream, number: step.number - 1, reply: Reply::Done };
                let other_stream = Stepped { stream: step.stream ^ 1, number: step.number, reply: Reply::Done };
                let answer = Stepped {
                    stream: step.stream,
                    number: step.number,
                    reply: Reply::Sensors(Box::new(frame.clone())),
                };
                for reply in [stale, other_stream, answer] {
                    query.reply(query.key_expr().clone(), codec::encode(&reply).unwrap()).wait().unwrap();
                }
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
    let seen = seen.lock().unwrap().clone();
    assert!(seen.is_sorted(), "the steps were asked in order: {seen:?}");
    for number in [1, 2] {
        assert!(seen.iter().filter(|&&n| n == number).count() >= 2, "step {number} was asked again: {seen:?}");
    }
    assert!(started.elapsed() >= Duration::from_millis(800), "the client waited before asking a step again");
}
