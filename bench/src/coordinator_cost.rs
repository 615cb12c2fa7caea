//! The coordinator's cost as the farm grows: one coordinator serving 1, 10 or 100 runs as a
//! campaign, asked for jobs by 10, 100 or 1000 worker sessions. The workers here are
//! benchmark-only: each is a real zenoh session in this process that asks the campaign for a
//! job and answers it with the synthetic stand-in evaluation (no robot, microseconds of work),
//! so that only the coordinator's side is loaded. The coordinator runs on a thread of its own,
//! so that its loop's CPU is measured apart from the sessions'.
//!
//! Each run breeds half its population a generation; the population is chosen so that the runs
//! between them keep every session busy past a generation's barrier (at least the paper's 10).
//! Per row: jobs committed per second, the lease's latency as the workers see it (query to
//! reply, median and 99th percentile), the loop's busy time and its thread's CPU per job, and
//! the whole process's CPU per job (coordinator, router and every session).

use super::cpu_time::thread_cpu_time;
use super::proc_counters::process_cpu_s;
use super::transport::{Link, Transport};
use gaitfarm_coordinator::evolution::config::RunConfig;
use gaitfarm_coordinator::evolution::run::Run;
use gaitfarm_coordinator::evolution::synthetic::synthetic_outcome;
use gaitfarm_coordinator::service::{CampaignOptions, CampaignRun, serve_campaign};
use gaitfarm_fidelity::median::median;
use gaitfarm_net::connect::{ConnectArgs, Mode, RpcError, call};
use gaitfarm_protocol::coordinator_to_worker::{CampaignLeaseReply, ResultReply, Task};
use gaitfarm_protocol::worker_to_coordinator::{JobResult, LeaseRequest, TaskOutcome};
use gaitfarm_protocol::{CampaignId, ClientId, RunId, keys};
use gaitfarm_worker::evaluation::Settings;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Runs the coordinator serves as one campaign (comma-separated)
    #[arg(long, value_delimiter = ',', default_value = "1,10,100")]
    pub runs: Vec<usize>,
    /// Connected worker sessions to measure with (comma-separated)
    #[arg(long, value_delimiter = ',', default_value = "10,100,1000")]
    pub sessions: Vec<usize>,
    /// Jobs committed per measurement
    #[arg(long, default_value_t = 3000)]
    pub jobs: u64,
    /// The link between the worker sessions and the coordinator's: tcp, or tls with
    /// certificates made for the run
    #[arg(long, value_enum, default_value_t = Transport::Tcp)]
    pub transport: Transport,
}

/// What the benchmark workers count while the clock runs.
#[derive(Default)]
struct Counters {
    committed: AtomicU64,
    measuring: AtomicBool,
    /// Each lease's latency (microseconds) while measuring.
    latencies_us: Mutex<Vec<u64>>,
}

/// One benchmark worker: ask the campaign, answer, repeat, until it stops answering.
async fn bench_worker(session: zenoh::Session, campaign: CampaignId, name: ClientId, counters: Arc<Counters>) {
    let timeout = Duration::from_secs(20);
    let request = LeaseRequest { worker: name.clone() };
    let key = keys::campaign_lease(&campaign, &name);
    if !coordinator_serves(&session, &campaign).await {
        tracing::warn!("benchmark worker stops: no coordinator of the campaign appeared");
        return;
    }
    loop {
        let asked = Instant::now();
        let (run, lease) = match call::<_, CampaignLeaseReply<Settings>>(&session, &key, &request, timeout).await {
            Ok(CampaignLeaseReply::Job { run, lease }) => (run, lease),
            Ok(CampaignLeaseReply::NoJobYet) => continue,
            Ok(CampaignLeaseReply::Finished) | Err(RpcError::NoReply { .. }) => break,
            Ok(CampaignLeaseReply::Paused { reason } | CampaignLeaseReply::Refused { reason }) => {
                tracing::warn!(reason, "benchmark worker stops: the coordinator hands out nothing");
                break;
            }
            Err(error) => {
                tracing::warn!(%error, "benchmark worker stops");
                break;
            }
        };
        if counters.measuring.load(Ordering::Relaxed)
            && let Ok(mut latencies) = counters.latencies_us.lock()
        {
            latencies.push(asked.elapsed().as_micros() as u64);
        }
        let Task::Evaluate { job, .. } = &lease.task else { break };
        let outcome = TaskOutcome::Evaluated(synthetic_outcome(job));
        let result = JobResult { worker: name.clone(), job_id: lease.job_id.clone(), lease: lease.lease, outcome };
        match call::<_, ResultReply>(&session, &keys::run_result(&run, &name), &result, timeout).await {
            Ok(ResultReply::Committed { .. }) => {
                counters.committed.fetch_add(1, Ordering::Relaxed);
            }
            Ok(_) => {}
            Err(_) => break,
        }
    }
}

/// Waits up to 60 s for the campaign's coordinator to declare its liveliness token.
async fn coordinator_serves(session: &zenoh::Session, campaign: &CampaignId) -> bool {
    for _ in 0..600 {
        if let Ok(replies) =
            session.liveliness().get(keys::campaign_alive(campaign)).timeout(Duration::from_millis(100)).await
            && replies.recv_async().await.is_ok()
        {
            return true;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    false
}

/// What one row measured.
struct Row {
    jobs: u64,
    wall: Duration,
    busy: Duration,
    loop_cpu: Duration,
    process_cpu_s: f64,
    latencies_us: Vec<u64>,
}

/// A population for each run big enough that, between them, the runs keep every session busy
/// past a generation's barrier (half a GA population is bred each generation).
fn population(runs: usize, sessions: usize) -> usize {
    (4 * sessions).div_ceil(runs).clamp(10, 1000)
}

/// Serves `runs` runs as a campaign on a thread of its own until `jobs` more jobs are committed
/// after the first; returns the loop's figures.
fn serve_on_a_thread(
    router: zenoh::Session,
    runs: usize,
    sessions: usize,
    jobs: u64,
    campaign: CampaignId,
    counters: Arc<Counters>,
) -> std::thread::JoinHandle<anyhow::Result<Row>> {
    std::thread::spawn(move || {
        // zenoh needs a multi-thread runtime; the loop itself runs in `block_on`, on this thread.
        let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build()?;
        let dir = tempfile::tempdir()?;
        let mut campaign_runs = Vec::new();
        for i in 0..runs {
            let mut config = RunConfig { generations: 1000, seed: i as u64 + 1, ..RunConfig::default() };
            config.ga.population = population(runs, sessions);
            let board = Run::start(config, &dir.path().join(format!("run-{i}.sqlite")))?;
            campaign_runs.push(CampaignRun { run: RunId::new(format!("bench-{i}"))?, weight: 1.0, board });
        }
        let options = CampaignOptions::new(campaign);
        let mut measured = None;
        let (cpu_at_start, process_at_start) = (std::cell::Cell::new(Duration::ZERO), std::cell::Cell::new(0.0));
        let served = runtime.block_on(serve_campaign(&router, campaign_runs, None, &options, async {
            let mut first: Option<(Instant, u64)> = None;
            loop {
                tokio::time::sleep(Duration::from_millis(2)).await;
                let n = counters.committed.load(Ordering::Relaxed);
                match first {
                    None if n > 0 => {
                        first = Some((Instant::now(), n));
                        cpu_at_start.set(thread_cpu_time());
                        process_at_start.set(process_cpu_s());
                        counters.measuring.store(true, Ordering::Relaxed);
                    }
                    Some((at, n0)) if n >= n0 + jobs => {
                        counters.measuring.store(false, Ordering::Relaxed);
                        measured = Some((
                            at.elapsed(),
                            n - n0,
                            thread_cpu_time() - cpu_at_start.get(),
                            process_cpu_s() - process_at_start.get(),
                        ));
                        break;
                    }
                    _ => {}
                }
            }
        }))?;
        let Some((wall, jobs, loop_cpu, process_cpu_s)) = measured else {
            anyhow::bail!("the benchmark stopped early")
        };
        let stats = served.stats;
        // The loop's busy time over all its results, scaled to the measured ones.
        let busy = stats.busy.mul_f64(jobs as f64 / stats.results.max(1) as f64);
        let latencies_us = counters.latencies_us.lock().map(|l| l.clone()).unwrap_or_default();
        Ok(Row { jobs, wall, busy, loop_cpu, process_cpu_s, latencies_us })
    })
}

fn percentile(sorted: &[u64], share: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * share).round() as usize] as f64
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    println!(
        "one coordinator serving R runs as a campaign, S worker sessions asking it for jobs (synthetic stand-in evaluation), {} jobs per row, over {:?}",
        args.jobs, args.transport
    );
    let link = Link::new(args.transport)?;
    println!(
        "{:>5} {:>9} {:>11} {:>9} {:>12} {:>12} {:>14} {:>14} {:>16}",
        "runs",
        "sessions",
        "population",
        "jobs/s",
        "lease p50",
        "lease p99",
        "busy per job",
        "loop CPU/job",
        "process CPU/job"
    );
    for &runs in &args.runs {
        for &sessions in &args.sessions {
            let endpoint = link.endpoint()?;
            let router = ConnectArgs {
                mode: Some(Mode::Router),
                listen: vec![endpoint.clone()],
                cfg: link.cfg.clone(),
                ..ConnectArgs::default()
            }
            .open()
            .await?;
            let mut clients = Vec::new();
            for _ in 0..sessions {
                let args = ConnectArgs {
                    mode: Some(Mode::Client),
                    cfg: link.cfg.clone(),
                    ..ConnectArgs::connecting_to(endpoint.clone())
                };
                clients.push(args.open().await?);
            }
            let campaign = CampaignId::new("bench")?;
            let counters = Arc::new(Counters::default());
            let coordinator =
                serve_on_a_thread(router.clone(), runs, sessions, args.jobs, campaign.clone(), counters.clone());
            let mut tasks = Vec::new();
            for (i, client) in clients.iter().enumerate() {
                let name = ClientId::new(format!("bench-{i}"))?;
                tasks.push(tokio::spawn(bench_worker(client.clone(), campaign.clone(), name, counters.clone())));
            }
            let row = tokio::task::spawn_blocking(move || coordinator.join())
                .await?
                .map_err(|_| anyhow::anyhow!("the coordinator's thread panicked"))??;
            for client in clients {
                let _ = tokio::time::timeout(Duration::from_secs(2), client.close()).await;
            }
            for task in tasks {
                task.abort();
            }
            let _ = tokio::time::timeout(Duration::from_secs(2), router.close()).await;
            let mut latencies = row.latencies_us;
            latencies.sort_unstable();
            let as_f64: Vec<f64> = latencies.iter().map(|&l| l as f64).collect();
            let jobs = row.jobs as f64;
            println!(
                "{runs:>5} {sessions:>9} {:>11} {:>9.0} {:>9.0} us {:>9.0} us {:>11.0} us {:>11.0} us {:>13.0} us",
                population(runs, sessions),
                jobs / row.wall.as_secs_f64(),
                median(&as_f64),
                percentile(&latencies, 0.99),
                row.busy.as_secs_f64() / jobs * 1e6,
                row.loop_cpu.as_secs_f64() / jobs * 1e6,
                row.process_cpu_s / jobs * 1e6
            );
        }
    }
    Ok(())
}
