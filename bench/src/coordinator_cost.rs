//! The coordinator's cost per job (lease, result, commit, reply, publication), with 1, 10 and
//! 100 connected worker sessions. The workers here are benchmark-only: each is a real zenoh
//! session in this process that leases jobs and answers them with the synthetic stand-in
//! evaluation (no robot, microseconds of work), so that only the coordinator's side is loaded.

use super::transport::{Link, Transport};
use gaitfarm_coordinator::evolution::config::RunConfig;
use gaitfarm_coordinator::evolution::run::Run;
use gaitfarm_coordinator::evolution::synthetic::synthetic_outcome;
use gaitfarm_coordinator::service::{ServiceOptions, serve};
use gaitfarm_net::connect::{ConnectArgs, Mode, RpcError, call};
use gaitfarm_protocol::coordinator_to_worker::{LeaseReply, ResultReply, Task};
use gaitfarm_protocol::worker_to_coordinator::{JobResult, LeaseRequest, TaskOutcome};
use gaitfarm_protocol::{ClientId, RunId, keys};
use gaitfarm_worker::evaluation::Settings;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Connected worker sessions to measure with (comma-separated)
    #[arg(long, value_delimiter = ',', default_value = "1,10,100")]
    pub sessions: Vec<usize>,
    /// Jobs committed per measurement
    #[arg(long, default_value_t = 2000)]
    pub jobs: u64,
    /// The link between the worker sessions and the coordinator's: tcp, or tls with
    /// certificates made for the run
    #[arg(long, value_enum, default_value_t = Transport::Tcp)]
    pub transport: Transport,
}

/// One benchmark worker: lease, answer, repeat, until the run stops answering.
async fn bench_worker(session: zenoh::Session, run: RunId, name: ClientId, done: Arc<AtomicU64>) {
    let timeout = Duration::from_secs(10);
    let request = LeaseRequest { worker: name.clone() };
    // The coordinator looks for another of its run before it serves: its token says it does.
    if !coordinator_serves(&session, &run).await {
        tracing::warn!("benchmark worker stops: no coordinator of the run appeared");
        return;
    }
    loop {
        let lease =
            match call::<_, LeaseReply<Settings>>(&session, &keys::run_lease(&run, &name), &request, timeout).await {
                Ok(LeaseReply::Job(lease)) => lease,
                Ok(LeaseReply::NoJobYet) => continue,
                Ok(LeaseReply::Finished) | Err(RpcError::NoReply { .. }) => break,
                Ok(LeaseReply::Paused { reason } | LeaseReply::Refused { reason }) => {
                    tracing::warn!(reason, "benchmark worker stops: the coordinator hands out nothing");
                    break;
                }
                Err(error) => {
                    tracing::warn!(%error, "benchmark worker stops");
                    break;
                }
            };
        let Task::Evaluate { job, .. } = &lease.task else { break };
        let outcome = TaskOutcome::Evaluated(synthetic_outcome(job));
        let result = JobResult { worker: name.clone(), job_id: lease.job_id.clone(), lease: lease.lease, outcome };
        match call::<_, ResultReply>(&session, &keys::run_result(&run, &name), &result, timeout).await {
            Ok(ResultReply::Committed { .. }) => {
                done.fetch_add(1, Ordering::Relaxed);
            }
            Ok(_) => {}
            Err(_) => break,
        }
    }
}

/// Waits up to 30 s for the run's coordinator to declare its liveliness token.
async fn coordinator_serves(session: &zenoh::Session, run: &RunId) -> bool {
    for _ in 0..300 {
        if let Ok(replies) = session.liveliness().get(keys::run_alive(run)).timeout(Duration::from_millis(100)).await
            && replies.recv_async().await.is_ok()
        {
            return true;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    false
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    println!(
        "coordinator cost per job (lease + result + commits + replies + publication) over {:?}, synthetic stand-in evaluation, {} jobs per row",
        args.transport, args.jobs
    );
    let link = Link::new(args.transport)?;
    println!("{:>9} {:>16} {:>16} {:>14}", "sessions", "busy per job", "wall per job", "jobs/s");
    for &sessions in &args.sessions {
        let dir = tempfile::tempdir()?;
        // A population big enough that no generation barrier starves 100 workers.
        let mut config = RunConfig { generations: 1000, ..RunConfig::default() };
        config.ga.population = 1000;
        let run = Run::start(config, &dir.path().join("run.sqlite"))?;
        let endpoint = link.endpoint()?;
        let router = ConnectArgs {
            mode: Some(Mode::Router),
            listen: vec![endpoint.clone()],
            cfg: link.cfg.clone(),
            ..ConnectArgs::default()
        }
        .open()
        .await?;
        let run_id = RunId::new("bench")?;
        let options = ServiceOptions::new(run_id.clone());
        let mut clients = Vec::new();
        for _ in 0..sessions {
            let args = ConnectArgs {
                mode: Some(Mode::Client),
                cfg: link.cfg.clone(),
                ..ConnectArgs::connecting_to(endpoint.clone())
            };
            clients.push(args.open().await?);
        }
        let done = Arc::new(AtomicU64::new(0));
        let mut tasks = Vec::new();
        for (i, client) in clients.iter().enumerate() {
            let name = ClientId::new(format!("bench-{i}"))?;
            tasks.push(tokio::spawn(bench_worker(client.clone(), run_id.clone(), name, done.clone())));
        }
        // The service runs on this task (its store is not shared across threads); the clock
        // runs from the first committed job to the last, so that start-up is not counted.
        let target = args.jobs;
        let counter = done.clone();
        let mut first: Option<(Instant, u64)> = None;
        let mut measured = None;
        let served = serve(&router, run, &options, async {
            loop {
                tokio::time::sleep(Duration::from_millis(2)).await;
                let n = counter.load(Ordering::Relaxed);
                match first {
                    None if n > 0 => first = Some((Instant::now(), n)),
                    Some((at, n0)) if n >= n0 + target => {
                        measured = Some((at.elapsed(), n - n0));
                        break;
                    }
                    _ => {}
                }
            }
        })
        .await?;
        for client in clients {
            let _ = tokio::time::timeout(Duration::from_secs(2), client.close()).await;
        }
        for task in tasks {
            let _ = tokio::time::timeout(Duration::from_secs(12), task).await;
        }
        let Some((wall, jobs_measured)) = measured else { anyhow::bail!("the benchmark stopped early") };
        let stats = served.stats;
        let jobs = stats.results.max(1) as f64;
        println!(
            "{:>9} {:>13.0} us {:>13.0} us {:>14.0}",
            sessions,
            stats.busy.as_secs_f64() / jobs * 1e6,
            wall.as_secs_f64() / jobs_measured as f64 * 1e6,
            jobs_measured as f64 / wall.as_secs_f64()
        );
        let _ = tokio::time::timeout(Duration::from_secs(2), router.close()).await;
    }
    Ok(())
}
