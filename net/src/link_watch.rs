//! Says what is wrong when a session reaches nobody: zenoh keeps trying its connect endpoints
//! in the background without a word, so a role whose router is down, unreachable or refusing
//! its credentials would only ever say "waiting". This watches a new session and tells which
//! endpoint fails and how, that it keeps trying, and when the farm is reached.

use std::time::Duration;
use zenoh::Session;

/// How long a new session may take to reach its endpoints before it is reported.
const FIRST_LOOK: Duration = Duration::from_secs(3);
/// How often the watch looks.
const EVERY: Duration = Duration::from_secs(1);
/// How often an unreachable farm is reported again.
const AGAIN: Duration = Duration::from_secs(30);

/// Why an endpoint gives no session.
fn diagnose(endpoint: &str) -> String {
    let Some(address) = endpoint.strip_prefix("tcp/") else {
        return "no zenoh session over it yet".to_owned();
    };
    let address = address.split('#').next().unwrap_or(address);
    let addresses = match std::net::ToSocketAddrs::to_socket_addrs(address) {
        Ok(addresses) => addresses.collect::<Vec<_>>(),
        Err(error) => return format!("its address does not resolve ({error})"),
    };
    let mut why = "its address resolves to nothing".to_owned();
    for address in addresses {
        match std::net::TcpStream::connect_timeout(&address, Duration::from_secs(1)) {
            Ok(_) => {
                return "it accepts TCP connections but opened no zenoh session with this process: refused \
                        by authentication (check --credentials or GAITFARM_CREDENTIALS, and the router's --users), \
                        or not a zenoh router"
                    .to_owned();
            }
            Err(error) => why = format!("cannot connect to {address} ({error})"),
        }
    }
    why
}

/// Whether the session has a link to a router or a peer.
pub async fn linked(session: &Session) -> bool {
    let info = session.info();
    info.routers_zid().await.next().is_some() || info.peers_zid().await.next().is_some()
}

/// Waits up to `patience` for the session's first link; returns whether it has one.
pub async fn wait_for_link(session: &Session, patience: Duration) -> bool {
    let deadline = tokio::time::Instant::now() + patience;
    while !linked(session).await {
        if tokio::time::Instant::now() >= deadline {
            return false;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    true
}

/// Watches `session`, which connects to `endpoints`, until it first reaches the farm or
/// closes: a warning for each endpoint while nothing is reached (the first after a few
/// seconds, then every 30 s), and a line when the farm is reached after such a warning.
pub fn report_unreachable(session: Session, endpoints: Vec<String>) {
    if endpoints.is_empty() {
        return;
    }
    tokio::spawn(async move {
        tokio::time::sleep(FIRST_LOOK).await;
        let mut warned_at: Option<tokio::time::Instant> = None;
        while !session.is_closed() {
            if linked(&session).await {
                if warned_at.is_some() {
                    tracing::info!(endpoints = ?endpoints, "the farm is reached");
                }
                // From here on the roles' own messages say what a lost link costs them.
                return;
            } else if warned_at.is_none_or(|at| at.elapsed() >= AGAIN) {
                warned_at = Some(tokio::time::Instant::now());
                for endpoint in &endpoints {
                    let endpoint = endpoint.clone();
                    let why = tokio::task::spawn_blocking({
                        let endpoint = endpoint.clone();
                        move || diagnose(&endpoint)
                    })
                    .await
                    .unwrap_or_else(|_| "the check failed".to_owned());
                    tracing::warn!(%endpoint, why, "cannot reach the farm through this endpoint; still trying");
                }
            }
            tokio::time::sleep(EVERY).await;
        }
    });
}
