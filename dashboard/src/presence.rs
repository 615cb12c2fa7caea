//! Who is on the farm: the coordinator of the run, the clients (workers) and the robots, from
//! their zenoh liveliness tokens, the ones already there included.

use crate::board::Board;
use gaitfarm_protocol::{RunId, keys};
use zenoh::Session;
use zenoh::pubsub::Subscriber;
use zenoh::sample::SampleKind;

/// Keeps `board`'s presence up to date for as long as the returned subscribers live.
pub async fn follow_presence(session: &Session, run: &RunId, board: &Board) -> anyhow::Result<Vec<Subscriber<()>>> {
    let mut subscribers = Vec::new();
    let coordinator_key = keys::run_alive(run);
    for key in [coordinator_key.clone(), keys::all_clients_alive(), keys::all_robots_alive()] {
        let board = board.clone();
        let coordinator_key = coordinator_key.clone();
        let subscriber = session
            .liveliness()
            .declare_subscriber(key.clone())
            .history(true)
            .callback(move |sample| {
                let alive = sample.kind() == SampleKind::Put;
                let key = sample.key_expr().as_str();
                board.presence(|presence| {
                    if key == coordinator_key {
                        presence.coordinator = alive;
                    } else if let Some(client) = keys::client_from_alive_key(key) {
                        set(&mut presence.clients, client.to_string(), alive);
                    } else if let Some(robot) = keys::robot_from_alive_key(key) {
                        set(&mut presence.robots, robot.to_string(), alive);
                    }
                });
            })
            .await
            .map_err(|e| anyhow::anyhow!("cannot follow the liveliness of {key}: {e}"))?;
        subscribers.push(subscriber);
    }
    Ok(subscribers)
}

fn set(names: &mut std::collections::BTreeSet<String>, name: String, alive: bool) {
    if alive {
        names.insert(name);
    } else {
        names.remove(&name);
    }
}
