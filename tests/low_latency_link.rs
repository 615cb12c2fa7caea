//! The robot link's transport (zenoh's low-latency transport, with the write deadline of
//! `vendor/zenoh-transport`) against a peer that stops reading: the peer loses its link, and
//! the writer's thread, its other links and the peer itself after it thaws go on.

mod harness;

use gaitfarm_net::connect::ConnectArgs;
use harness::Deployment;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::qos::CongestionControl;

/// The key the writer publishes on: under `gaitfarm/`, as the tap follows it by default.
const KEY: &str = "gaitfarm/test/low-latency";
/// A robot frame's size, about: messages this big fill a frozen reader's socket in moments.
const MESSAGE_BYTES: usize = 34 * 1024;
/// The settings `ConnectArgs::for_robot_link` makes, for a role that does not ask for them.
const ROBOT_LINK_CFG: [&str; 4] =
    ["--cfg", "transport/unicast/lowlatency:true", "--cfg", "transport/unicast/qos/enabled:false"];

#[tokio::test(flavor = "multi_thread")]
async fn a_frozen_reader_loses_its_link_and_the_writer_goes_on() {
    let mut deployment = Deployment::new().await;
    let endpoint = harness::free_endpoint();
    let writer = ConnectArgs { listen: vec![endpoint.clone()], ..ConnectArgs::default() }
        .for_robot_link()
        .open()
        .await
        .expect("the writer's session opens");
    // A healthy reader in this process, and a tap in a process that will be frozen.
    let healthy = ConnectArgs::connecting_to(endpoint.clone()).for_robot_link().open().await.unwrap();
    let received = Arc::new(AtomicU64::new(0));
    let counter = received.clone();
    let _subscriber = healthy
        .declare_subscriber(KEY)
        .callback(move |_| {
            counter.fetch_add(1, Ordering::Relaxed);
        })
        .await
        .unwrap();
    let mut tap_args = vec!["tap", "--connect", &endpoint];
    tap_args.extend(ROBOT_LINK_CFG);
    deployment.spawn_alone("tap", &tap_args);

    // Publish from a thread of its own, as a robot answers, with congestion control Block.
    let publisher = writer.declare_publisher(KEY).congestion_control(CongestionControl::Block).await.unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let longest_put = Arc::new(AtomicU64::new(0));
    let (stop_writing, longest) = (stop.clone(), longest_put.clone());
    let writing = std::thread::spawn(move || {
        let payload = vec![7u8; MESSAGE_BYTES];
        while !stop_writing.load(Ordering::Relaxed) {
            let started = Instant::now();
            // An error is a link closed under the put; the next put goes on without it.
            let _ = publisher.put(payload.clone()).wait();
            longest.fetch_max(started.elapsed().as_millis() as u64, Ordering::Relaxed);
            std::thread::sleep(Duration::from_millis(2));
        }
    });
    let tap_hears = |log: &str| log.contains(KEY);
    deployment.wait_for_log("tap", Duration::from_secs(20), "the tap hears the writer", tap_hears).await;

    deployment.signal("tap", libc::SIGSTOP);
    let frozen_at = Instant::now();
    // Long enough to fill the tap's socket, reach the deadline (zenoh's wait_before_close,
    // 5 s) and go on; then the healthy reader must be hearing the writer again.
    tokio::time::sleep(Duration::from_secs(15)).await;
    let before = received.load(Ordering::Relaxed);
    tokio::time::sleep(Duration::from_secs(2)).await;
    let heard_late = received.load(Ordering::Relaxed) - before;
    assert!(
        heard_late > 0,
        "the healthy reader heard nothing {:?} after the tap froze: the writer is held",
        frozen_at.elapsed()
    );
    let longest_ms = longest_put.load(Ordering::Relaxed);
    assert!(longest_ms < 15_000, "a put took {longest_ms} ms: the frozen tap held the writer past its deadline");

    // Thawed, the tap reads what its socket held, finds the link closed and connects again.
    let log_before_thaw = deployment.log("tap").len();
    deployment.signal("tap", libc::SIGCONT);
    let heard_again = |log: &str| log.get(log_before_thaw..).is_some_and(|after| after.matches(KEY).count() > 100);
    deployment.wait_for_log("tap", Duration::from_secs(30), "the thawed tap hears the writer again", heard_again).await;

    stop.store(true, Ordering::Relaxed);
    let joined = tokio::task::spawn_blocking(move || writing.join());
    let joined = tokio::time::timeout(Duration::from_secs(20), joined).await;
    assert!(matches!(joined, Ok(Ok(Ok(())))), "the writing thread did not end: {joined:?}");
}
