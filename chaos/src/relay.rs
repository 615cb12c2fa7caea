//! A slow link without `netem`: a TCP relay in one network namespace that forwards each
//! connection to a port on that namespace's loopback and holds every byte for a delay, in each
//! direction. The delay can change while connections are open; bytes keep their order.

use std::os::fd::AsFd;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// The relay's delay, shared with its connections, and the bytes it has held so far.
#[derive(Clone, Default)]
pub struct Delay {
    micros: Arc<AtomicU64>,
    held_bytes: Arc<AtomicU64>,
}

impl Delay {
    pub fn set(&self, delay: Duration) {
        self.micros.store(delay.as_micros() as u64, Ordering::Relaxed);
    }

    pub fn get(&self) -> Duration {
        Duration::from_micros(self.micros.load(Ordering::Relaxed))
    }

    /// Bytes relayed while the delay was not zero: proof that traffic was slowed.
    pub fn held_bytes(&self) -> u64 {
        self.held_bytes.load(Ordering::Relaxed)
    }
}

/// Forwards connections made to port `listen` in network namespace `netns` to `target` on
/// its loopback, delayed by `delay`. Runs on a thread of its own until the process exits.
pub fn start(netns: &str, listen: u16, target: u16, delay: Delay) -> Result<(), String> {
    let path = super::hosts::netns_path(netns);
    let ns = std::fs::File::open(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let (ready, is_ready) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        // Only this thread moves into the namespace: its sockets are that host's.
        if let Err(error) = nix::sched::setns(ns.as_fd(), nix::sched::CloneFlags::CLONE_NEWNET) {
            let _ = ready.send(Err(error.to_string()));
            return;
        }
        let runtime = match tokio::runtime::Builder::new_current_thread().enable_all().build() {
            Ok(runtime) => runtime,
            Err(error) => {
                let _ = ready.send(Err(error.to_string()));
                return;
            }
        };
        runtime.block_on(async move {
            let listener = match tokio::net::TcpListener::bind(("0.0.0.0", listen)).await {
                Ok(listener) => listener,
                Err(error) => {
                    let _ = ready.send(Err(format!("cannot listen on port {listen}: {error}")));
                    return;
                }
            };
            let _ = ready.send(Ok(()));
            while let Ok((inbound, _)) = listener.accept().await {
                let delay = delay.clone();
                tokio::spawn(async move {
                    let Ok(outbound) = tokio::net::TcpStream::connect(("127.0.0.1", target)).await else { return };
                    let (in_read, in_write) = inbound.into_split();
                    let (out_read, out_write) = outbound.into_split();
                    tokio::spawn(delayed_copy(in_read, out_write, delay.clone()));
                    tokio::spawn(delayed_copy(out_read, in_write, delay));
                });
            }
        });
    });
    is_ready.recv_timeout(Duration::from_secs(5)).map_err(|e| e.to_string())?
}

async fn delayed_copy(mut from: tokio::net::tcp::OwnedReadHalf, mut to: tokio::net::tcp::OwnedWriteHalf, delay: Delay) {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let (chunks, mut due) = tokio::sync::mpsc::unbounded_channel::<(tokio::time::Instant, Vec<u8>)>();
    let writer = tokio::spawn(async move {
        // One writer per direction, in arrival order: a shorter delay never reorders bytes.
        while let Some((at, chunk)) = due.recv().await {
            tokio::time::sleep_until(at).await;
            if to.write_all(&chunk).await.is_err() {
                return;
            }
        }
    });
    let mut buffer = vec![0u8; 64 * 1024];
    while let Ok(n) = from.read(&mut buffer).await {
        let held = delay.get();
        if n == 0 || chunks.send((tokio::time::Instant::now() + held, buffer[..n].to_vec())).is_err() {
            break;
        }
        if !held.is_zero() {
            delay.held_bytes.fetch_add(n as u64, Ordering::Relaxed);
        }
    }
    drop(chunks);
    let _ = writer.await;
}
