//! `gaitfarm tap`: prints one line per message published on a key expression, for a person
//! who wants to see what a farm sends (`gaitfarm/**` is everything). It is an observer like any
//! other: whatever it subscribes to and however slowly it reads, the farm does not wait for it
//! (every gaitfarm stream is published with congestion control `Drop`; docs/reliability.md).

use anyhow::Context;
use gaitfarm_net::connect::ConnectArgs;
use std::io::Write;
use std::time::Duration;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub connect: ConnectArgs,
    /// The key expression to follow, e.g. gaitfarm/run/main/** (the run alone) or gaitfarm/**
    /// (everything, every lockstep step the workers send included)
    #[arg(default_value = "gaitfarm/**")]
    pub key_expr: String,
    /// Also print each message's first bytes when they are text (the run's JSON streams)
    #[arg(long)]
    pub text: bool,
    /// Stop after this many messages [default: run until interrupted]
    #[arg(long)]
    pub count: Option<u64>,
}

/// How much of a text message is printed.
const TEXT_PREFIX: usize = 160;

pub async fn run(args: Args) -> anyhow::Result<()> {
    let key_expr = zenoh::key_expr::KeyExpr::try_from(args.key_expr.clone())
        .map_err(|e| anyhow::anyhow!("{:?} is not a zenoh key expression: {e}", args.key_expr))?;
    let session = args.connect.open().await.context("cannot reach the farm")?;
    let samples = session
        .declare_subscriber(key_expr)
        .await
        .map_err(|e| anyhow::anyhow!("cannot subscribe to {}: {e}", args.key_expr))?;
    tracing::info!(key_expr = %args.key_expr, "tapping");
    let mut seen = 0;
    let stdout = std::io::stdout();
    loop {
        let sample = tokio::select! {
            sample = samples.recv_async() => match sample {
                Ok(sample) => sample,
                Err(_) => break,
            },
            () = gaitfarm_cli::stop_signal::wait_for_stop_signal() => break,
        };
        let bytes = sample.payload().to_bytes();
        let mut line = format!("{} {} bytes", sample.key_expr(), bytes.len());
        if args.text
            && let Ok(text) = std::str::from_utf8(&bytes)
        {
            let end = text.char_indices().nth(TEXT_PREFIX).map_or(text.len(), |(i, _)| i);
            line.push(' ');
            line.push_str(&text[..end]);
        }
        // A closed pipe (`| head`) ends the tap quietly.
        if writeln!(stdout.lock(), "{line}").is_err() {
            break;
        }
        seen += 1;
        if args.count.is_some_and(|count| seen >= count) {
            break;
        }
    }
    drop(samples);
    let _ = tokio::time::timeout(Duration::from_secs(3), session.close()).await;
    Ok(())
}
