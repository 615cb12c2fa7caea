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

/// Two sessions over loopback: the robot's side (a router) and a client's.
async fn sessions() -> (zenoh::Session, zenoh::Session) {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let robot_side = ConnectArgs { mode: Some(Mode::Router), listen: vec![endpoint.clone()], ..ConnectArgs::default() }
        .open()
        .await
        .unwrap();
    (robot_side, ConnectArgs::connecting_to(endpoint).open().await.unwrap())
}

#[tokio::test(flavor = "multi_thread")]
async fn an_unanswered_step_is_asked_again() {
    let (robot_side, client_side) = sessions().await;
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

/// A robot that keeps each step query open and answers the stream's puts on it, but loses
/// one put: the client hears nothing for a while, asks that step again by query, and goes on
/// with puts on the new query.
#[tokio::test(flavor = "multi_thread")]
async fn a_lost_step_put_is_asked_again_by_query() {
    let (robot_side, client_side) = sessions().await;
    let robot = RobotId::new("lossy-0").unwrap();
    let frame = SimRobot::new(default_config(), SolverSettings::PRODUCTION)
        .unwrap()
        .step(WalkRequest::STAND, HeadRequest::default());
    let answer = move |query: &zenoh::query::Query, step: &Step| {
        let stepped =
            Stepped { stream: step.stream, number: step.number, reply: Reply::Sensors(Box::new(frame.clone())) };
        query.reply(query.key_expr().clone(), codec::encode(&stepped).unwrap()).wait().unwrap();
    };
    let open: Arc<Mutex<Option<zenoh::query::Query>>> = Arc::default();
    let (asked, put) = (Arc::new(Mutex::new(Vec::new())), Arc::new(Mutex::new(Vec::new())));
    let (kept, answer_query, asked_log) = (open.clone(), answer.clone(), asked.clone());
    let _queries = robot_side
        .declare_queryable(keys::robot_steps(&robot))
        .callback(move |query| {
            let step: Step = codec::decode(&query.payload().unwrap().to_bytes()).unwrap();
            asked_log.lock().unwrap().push(step.number);
            answer_query(&query, &step);
            *kept.lock().unwrap() = Some(query);
        })
        .await
        .unwrap();
    let put_log = put.clone();
    let _puts = robot_side
        .declare_subscriber(keys::robot_steps(&robot))
        .callback(move |sample| {
            let step: Step = codec::decode(&sample.payload().to_bytes()).unwrap();
            let mut seen = put_log.lock().unwrap();
            seen.push(step.number);
            // The first put of step 3 is lost.
            if step.number == 3 && seen.iter().filter(|&&n| n == 3).count() == 1 {
                return;
            }
            if let Some(query) = open.lock().unwrap().as_ref() {
                answer(query, &step);
            }
        })
        .await
        .unwrap();

    let presence = Presence::declare(&client_side, ClientId::new("steady").unwrap()).await.unwrap();
    let mut robot_client = RobotClient::new(&client_side, &presence, robot);
    let started = Instant::now();
    for _ in 1..=5 {
        robot_client.step(WalkRequest::STAND, HeadRequest::default()).await.unwrap();
    }
    assert_eq!(*asked.lock().unwrap(), [1, 3], "the stream opened by query, and step 3 asked again so");
    assert_eq!(*put.lock().unwrap(), [2, 3, 4, 5], "the other steps went as puts");
    assert!(started.elapsed() >= Duration::from_millis(500), "the client waited before asking step 3 again");
}
