//! The transport's own floor: plain zenoh get/reply (or, with `--pubsub`, a put answered by a
//! put) between two processes, with the project's codec, an image-sized reply and no robot
//! behind it. Each side prints its CPU time per round trip (the server when stopped).
//! `gaitfarm bench roundtrip` is measured against it in docs/benchmarks.md.
//!
//! ```sh
//! cargo run --release -p gaitfarm-bench --example zenoh_rtt -- server tcp/127.0.0.1:17999 --size 34000 &
//! cargo run --release -p gaitfarm-bench --example zenoh_rtt -- client tcp/127.0.0.1:17999
//! ```

use clap::Parser;
use gaitfarm_net::connect::{ConnectArgs, call};
use gaitfarm_protocol::sensors::Image;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};
use zenoh::Wait;

const KEY: &str = "gaitfarm/bench/rtt";
const PING_KEY: &str = "gaitfarm/bench/rtt/ping";
const PONG_KEY: &str = "gaitfarm/bench/rtt/pong";

fn process_cpu_s() -> f64 {
    // SAFETY: getrusage writes only into the struct we pass.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) };
    let t = |tv: libc::timeval| tv.tv_sec as f64 + tv.tv_usec as f64 * 1e-6;
    t(usage.ru_utime) + t(usage.ru_stime)
}

#[derive(Parser)]
struct Args {
    /// server or client
    role: String,
    /// The server listens there, the client connects there
    endpoint: String,
    /// Reply payload in bytes (the server's)
    #[arg(long, default_value_t = 10)]
    size: usize,
    /// Hand each query to another thread before replying, as robot-sim does
    #[arg(long)]
    hop: bool,
    /// Requests to time (the client's)
    #[arg(long, default_value_t = 3000)]
    requests: usize,
    /// Put and subscribe instead of get and reply (both sides must agree)
    #[arg(long)]
    pubsub: bool,
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    match args.role.as_str() {
        "server" => serve(args).await,
        "client" => measure(args).await,
        other => anyhow::bail!("unknown role {other:?}: use server or client"),
    }
}

async fn serve(args: Args) -> anyhow::Result<()> {
    let session = ConnectArgs { listen: vec![args.endpoint], ..ConnectArgs::default() }.open().await?;
    let image = Image { width: 1, height: args.size as u16, pixels: vec![7u8; args.size] };
    let payload = gaitfarm_protocol::encode(&image)?;
    let answered = Arc::new(AtomicU64::new(0));
    let cpu = process_cpu_s();
    let (to_thread, queries) = std::sync::mpsc::channel::<zenoh::query::Query>();
    let replies = payload.clone();
    std::thread::spawn(move || {
        while let Ok(query) = queries.recv() {
            let _ = query.reply(query.key_expr().clone(), replies.clone()).wait();
        }
    });
    let hop = args.hop;
    let count = answered.clone();
    let _queryable = session
        .declare_queryable(KEY)
        .callback(move |query| {
            count.fetch_add(1, Ordering::Relaxed);
            if hop {
                let _ = to_thread.send(query);
            } else {
                let _ = query.reply(query.key_expr().clone(), payload.clone()).wait();
            }
        })
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let pong = express_publisher(&session, PONG_KEY)?;
    let pongs = gaitfarm_protocol::encode(&image)?;
    let (to_thread, pings) = std::sync::mpsc::channel::<()>();
    std::thread::spawn(move || {
        while pings.recv().is_ok() {
            let _ = pong.put(pongs.clone()).wait();
        }
    });
    let count = answered.clone();
    let _subscriber = session
        .declare_subscriber(PING_KEY)
        .callback(move |_| {
            count.fetch_add(1, Ordering::Relaxed);
            let _ = to_thread.send(());
        })
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    tokio::signal::ctrl_c().await?;
    let n = answered.load(Ordering::Relaxed).max(1);
    println!("server: {n} answered, {:.1} us CPU each", (process_cpu_s() - cpu) / n as f64 * 1e6);
    Ok(())
}

async fn measure(args: Args) -> anyhow::Result<()> {
    let session = ConnectArgs::connecting_to(args.endpoint).open().await?;
    tokio::time::sleep(Duration::from_millis(500)).await;
    let pong = session.declare_subscriber(PONG_KEY).await.map_err(|e| anyhow::anyhow!("{e}"))?;
    let ping = express_publisher(&session, PING_KEY)?;
    tokio::time::sleep(Duration::from_millis(500)).await;
    let mut micros = Vec::with_capacity(args.requests);
    let cpu = process_cpu_s();
    for _ in 0..args.requests {
        let sent = Instant::now();
        let image: Image = if args.pubsub {
            ping.put(gaitfarm_protocol::encode(&1u8)?).await.map_err(|e| anyhow::anyhow!("{e}"))?;
            let sample = tokio::time::timeout(Duration::from_secs(5), pong.recv_async())
                .await?
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            gaitfarm_protocol::decode(&sample.payload().to_bytes())?
        } else {
            call(&session, KEY, &1u8, Duration::from_secs(5)).await?
        };
        std::hint::black_box(image);
        micros.push(sent.elapsed().as_secs_f64() * 1e6);
    }
    println!("client: {:.1} us CPU per round trip", (process_cpu_s() - cpu) / args.requests as f64 * 1e6);
    micros.sort_by(f64::total_cmp);
    let at = |q: f64| micros[((micros.len() - 1) as f64 * q).round() as usize];
    println!("{} requests: median {:.0} us, p99 {:.0} us", micros.len(), at(0.5), at(0.99));
    Ok(())
}

/// A publisher that sends each message at once and blocks rather than drops: the ping-pong
/// has one message in flight at a time.
fn express_publisher(session: &zenoh::Session, key: &'static str) -> anyhow::Result<zenoh::pubsub::Publisher<'static>> {
    session
        .declare_publisher(key)
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .express(true)
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))
}
