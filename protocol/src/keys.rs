//! The key-expression scheme. Every key is made here, by a function, never by `format!` at a
//! call site; every key lives under `gaitfarm/`.
//!
//! | key | kind | what travels |
//! |---|---|---|
//! | `gaitfarm/robot/{robot}/rpc` | queryable | `client_to_robot::Request` -> `robot_to_client::Reply` |
//! | `gaitfarm/robot/{robot}/sensors` | publication | `sensors::SensorFrame`, in `--realtime` mode |
//! | `gaitfarm/robot/{robot}/alive` | liveliness token | declared once the robot serves |
//! | `gaitfarm/client/{client}/alive` | liveliness token | a client's presence; its claims die with it |
//! | `gaitfarm/worker/{client}/fitness` | publication | each evaluation's outcome, as JSON |

use crate::ids::{ClientId, RobotId};

pub const ROOT: &str = "gaitfarm";

pub fn robot_rpc(robot: &RobotId) -> String {
    format!("{ROOT}/robot/{robot}/rpc")
}

pub fn robot_sensors(robot: &RobotId) -> String {
    format!("{ROOT}/robot/{robot}/sensors")
}

pub fn robot_alive(robot: &RobotId) -> String {
    format!("{ROOT}/robot/{robot}/alive")
}

/// Matches the liveliness tokens of every robot, for discovery.
pub fn all_robots_alive() -> String {
    format!("{ROOT}/robot/*/alive")
}

/// The `{id}` of a key `gaitfarm/{kind}/{id}/alive`.
fn alive_key_id<'a>(key: &'a str, kind: &str) -> Option<&'a str> {
    key.strip_prefix(ROOT)?.strip_prefix('/')?.strip_prefix(kind)?.strip_prefix('/')?.strip_suffix("/alive")
}

/// Recovers the robot id from a key matched by [`all_robots_alive`].
pub fn robot_from_alive_key(key: &str) -> Option<RobotId> {
    RobotId::new(alive_key_id(key, "robot")?).ok()
}

pub fn client_alive(client: &ClientId) -> String {
    format!("{ROOT}/client/{client}/alive")
}

/// Where a worker publishes the outcome of each evaluation it finishes (JSON, for any client).
pub fn worker_fitness(worker: &ClientId) -> String {
    format!("{ROOT}/worker/{worker}/fitness")
}

/// Matches the liveliness tokens of every client, so that a robot notices a holder vanish.
pub fn all_clients_alive() -> String {
    format!("{ROOT}/client/*/alive")
}

/// Recovers the client id from a key matched by [`all_clients_alive`].
pub fn client_from_alive_key(key: &str) -> Option<ClientId> {
    ClientId::new(alive_key_id(key, "client")?).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alive_keys_round_trip() {
        let robot = RobotId::new("sim0-2").unwrap();
        assert_eq!(robot_from_alive_key(&robot_alive(&robot)), Some(robot));
        let client = ClientId::new("worker-7").unwrap();
        assert_eq!(client_from_alive_key(&client_alive(&client)), Some(client));
        assert_eq!(robot_from_alive_key("gaitfarm/robot/a/b/alive"), None);
        assert_eq!(client_from_alive_key("other/client/x/alive"), None);
    }
}
