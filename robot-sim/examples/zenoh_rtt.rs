//! The transport's own floor: plain zenoh get/reply between two processes, with the project's
//! codec and `call`, and no robot behind the queryable. `gaitfarm bench roundtrip` is measured
//! against it in docs/benchmarks.md.
//!
//! ```sh
//! cargo run --release -p gaitfarm-robot-sim --example zenoh_rtt -- server tcp/127.0.0.1:17999 --size 34000 &
//! cargo run --release -p gaitfarm-robot-sim --example zenoh_rtt -- client tcp/127.0.0.1:17999
//! ```

use clap::Parser;
use gaitfarm_protocol::connect::{ConnectArgs, call};
use std::time::{Duration, Instant};
use zenoh::Wait;

const KEY: &str = "gaitfarm/bench/rtt";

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
    let payload = gaitfarm_protocol::encode(&vec![7u8; args.size])?;
    let (to_thread, queries) = std::sync::mpsc::channel::<zenoh::query::Query>();
    let replies = payload.clone();
    std::thread::spawn(move || {
        while let Ok(query) = queries.recv() {
            let _ = query.reply(query.key_expr().clone(), replies.clone()).wait();
        }
    });
    let hop = args.hop;
    let _queryable = session
        .declare_queryable(KEY)
        .callback(move |query| {
            if hop {
                let _ = to_thread.send(query);
            } else {
                let _ = query.reply(query.key_expr().clone(), payload.clone()).wait();
            }
        })
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    tokio::signal::ctrl_c().await?;
    Ok(())
}

async fn measure(args: Args) -> anyhow::Result<()> {
    let session = ConnectArgs::connecting_to(args.endpoint).open().await?;
    tokio::time::sleep(Duration::from_millis(500)).await;
    let mut micros = Vec::with_capacity(args.requests);
    for _ in 0..args.requests {
        let sent = Instant::now();
        let _: Vec<u8> = call(&session, KEY, &1u8, Duration::from_secs(5)).await?;
        micros.push(sent.elapsed().as_secs_f64() * 1e6);
    }
    micros.sort_by(f64::total_cmp);
    let at = |q: f64| micros[((micros.len() - 1) as f64 * q).round() as usize];
    println!("{} requests: median {:.0} us, p99 {:.0} us", micros.len(), at(0.5), at(0.99));
    Ok(())
}
