//! The key-expression scheme. Every key is made here, by a function, never by `format!` at a
//! call site; every key lives under `gaitfarm/`.
//!
//! | key | kind | what travels |
//! |---|---|---|
//! | `gaitfarm/robot/{robot}/rpc` | queryable | `client_to_robot::Request` -> `robot_to_client::Reply` |
//! | `gaitfarm/robot/{robot}/steps` | queryable | `client_to_robot::Step` -> `robot_to_client::Stepped`, in lockstep mode |
//! | `gaitfarm/robot/{robot}/sensors` | publication | `sensors::SensorFrame`, in `--realtime` mode |
//! | `gaitfarm/robot/{robot}/alive` | liveliness token | declared once the robot serves |
//! | `gaitfarm/client/{client}/alive` | liveliness token | a client's presence: the coordinator requeues a vanished worker's jobs |
//! | `gaitfarm/worker/{client}/fitness` | publication | each evaluation's outcome, as JSON |
//! | `gaitfarm/run/{run}/lease/{worker}` | queryable | `worker_to_coordinator::LeaseRequest` -> `coordinator_to_worker::LeaseReply` |
//! | `gaitfarm/run/{run}/result/{worker}` | queryable | `worker_to_coordinator::JobResult` -> `coordinator_to_worker::ResultReply` |
//! | `gaitfarm/run/{run}/evaluations` | publication | `run_stream::CommittedEvaluation`, JSON |
//! | `gaitfarm/run/{run}/generations` | publication | `run_stream::GenerationSummary`, JSON |
//! | `gaitfarm/run/{run}/measurements` | publication | a calibration's measurements, JSON |
//! | `gaitfarm/run/{run}/status` | publication | the run's status (`run_stream::RunStatus` for an evolution), JSON |
//! | `gaitfarm/run/{run}/history` | queryable | `from=SEQ` parameter -> `run_stream::History`, JSON |
//! | `gaitfarm/run/{run}/alive` | liveliness token | declared once the coordinator serves |
//! | `gaitfarm/campaign/{campaign}/lease/{worker}` | queryable | `worker_to_coordinator::LeaseRequest` -> `coordinator_to_worker::CampaignLeaseReply`: a job of any of the campaign's runs |
//! | `gaitfarm/campaign/{campaign}/status` | publication | `run_stream::CampaignStatus`, JSON |
//! | `gaitfarm/campaign/{campaign}/alive` | liveliness token | declared once the campaign's coordinator serves |

use crate::ids::{CampaignId, ClientId, RobotId, RunId};

pub const ROOT: &str = "gaitfarm";

pub fn robot_rpc(robot: &RobotId) -> String {
    format!("{ROOT}/robot/{robot}/rpc")
}

/// Where a client asks its lockstep steps: queries, whose answers only the asking client sees.
pub fn robot_steps(robot: &RobotId) -> String {
    format!("{ROOT}/robot/{robot}/steps")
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

/// Matches the liveliness tokens of every client, so that the coordinator notices a worker vanish.
pub fn all_clients_alive() -> String {
    format!("{ROOT}/client/*/alive")
}

/// Recovers the client id from a key matched by [`all_clients_alive`].
pub fn client_from_alive_key(key: &str) -> Option<ClientId> {
    ClientId::new(alive_key_id(key, "client")?).ok()
}

/// Where `worker` asks for a job of `run`. The key carries the worker's name so that a router's
/// access control can let a host's credentials ask under that host's names only, and the
/// coordinator takes a lease's or a result's worker from the key it came on.
pub fn run_lease(run: &RunId, worker: &ClientId) -> String {
    format!("{ROOT}/run/{run}/lease/{worker}")
}

/// Where `worker` hands in a result of `run`.
pub fn run_result(run: &RunId, worker: &ClientId) -> String {
    format!("{ROOT}/run/{run}/result/{worker}")
}

/// Every worker's [`run_lease`] key: what the coordinator serves.
pub fn run_leases(run: &RunId) -> String {
    format!("{ROOT}/run/{run}/lease/*")
}

/// Every worker's [`run_result`] key.
pub fn run_results(run: &RunId) -> String {
    format!("{ROOT}/run/{run}/result/*")
}

/// The worker a [`run_lease`], [`run_result`] or [`campaign_lease`] key names.
pub fn worker_of_run_key(key: &str) -> Option<ClientId> {
    let (path, worker) = key.rsplit_once('/')?;
    if !(path.ends_with("/lease") || path.ends_with("/result")) {
        return None;
    }
    ClientId::new(worker).ok()
}

pub fn run_evaluations(run: &RunId) -> String {
    format!("{ROOT}/run/{run}/evaluations")
}

pub fn run_measurements(run: &RunId) -> String {
    format!("{ROOT}/run/{run}/measurements")
}

pub fn run_generations(run: &RunId) -> String {
    format!("{ROOT}/run/{run}/generations")
}

pub fn run_status(run: &RunId) -> String {
    format!("{ROOT}/run/{run}/status")
}

pub fn run_history(run: &RunId) -> String {
    format!("{ROOT}/run/{run}/history")
}

/// The history selector asking for every evaluation from sequence number `from` on.
pub fn run_history_from(run: &RunId, from: u64) -> String {
    format!("{}?from={from}", run_history(run))
}

pub fn run_alive(run: &RunId) -> String {
    format!("{ROOT}/run/{run}/alive")
}

/// Matches every run's [`run_alive`] token.
pub fn run_alive_any() -> String {
    format!("{ROOT}/run/*/alive")
}

/// Where `worker` asks for a job of any of `campaign`'s runs; it hands the result in on the
/// run's own [`run_result`] key.
pub fn campaign_lease(campaign: &CampaignId, worker: &ClientId) -> String {
    format!("{ROOT}/campaign/{campaign}/lease/{worker}")
}

/// Every worker's [`campaign_lease`] key: what the campaign's coordinator serves.
pub fn campaign_leases(campaign: &CampaignId) -> String {
    format!("{ROOT}/campaign/{campaign}/lease/*")
}

pub fn campaign_status(campaign: &CampaignId) -> String {
    format!("{ROOT}/campaign/{campaign}/status")
}

pub fn campaign_alive(campaign: &CampaignId) -> String {
    format!("{ROOT}/campaign/{campaign}/alive")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lease_and_result_keys_name_their_worker() {
        let (run, worker) = (RunId::new("main").unwrap(), ClientId::new("lab3-0").unwrap());
        assert_eq!(run_lease(&run, &worker), "gaitfarm/run/main/lease/lab3-0");
        assert_eq!(worker_of_run_key(&run_lease(&run, &worker)), Some(worker.clone()));
        assert_eq!(worker_of_run_key(&run_result(&run, &worker)), Some(worker.clone()));
        let campaign = CampaignId::new("optimizers").unwrap();
        assert_eq!(campaign_lease(&campaign, &worker), "gaitfarm/campaign/optimizers/lease/lab3-0");
        assert_eq!(worker_of_run_key(&campaign_lease(&campaign, &worker)), Some(worker));
        assert_eq!(worker_of_run_key("gaitfarm/run/main/history"), None);
        assert_eq!(worker_of_run_key("gaitfarm/run/main/lease/a*b"), None);
    }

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
