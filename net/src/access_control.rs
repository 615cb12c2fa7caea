//! The access control of a router that authenticates, made from its users file: a user's name
//! says its role and, for a worker's or robot-sim's host, the names it may act under, so that a
//! stolen password does only what its one host could do.
//!
//! | user | may |
//! |---|---|
//! | `coordinator` | serve runs' and campaigns' leases, results and history; publish their streams |
//! | `worker@HOST` | drive robots; lease (of a run or a campaign), hand in, publish fitness and liveliness as `HOST` or `HOST-*` |
//! | `robot-sim@HOST` | serve and announce robots `HOST-*` and publish their frames |
//! | `watcher` | follow: subscribe, see who is there, read a run's history |
//! | `router@SITE` | authenticate a link from another site's router |
//!
//! Every role but the router may follow. A link between routers carries its site's leases and
//! results, so what it may carry is granted by where it arrives, not by a password: every link
//! on a `--router-interface` (a tunnel's, whose keys prove the other end) may carry all of the
//! farm, both ways, whichever router opened it. Everything else is denied, a user whose name
//! fits no row included: revoking a host is removing its line from the users file.

use serde_json::{Value, json};

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AccessError {
    #[error(
        "users file: {user:?} names no host; a worker's or robot-sim's user is ROLE@HOST, one per host \
         (`gaitfarm credentials add {role} HOST`)"
    )]
    NoHost { user: String, role: &'static str },
    #[error("users file: in {user:?}, {host:?} is not a host name (letters, digits, '-' and '_', at most 64)")]
    BadHost { user: String, host: String },
    #[error(
        "users file: hosts {short:?} and {long:?} would share names ({long} is {short}'s name followed by '-'); \
         rename one"
    )]
    Overlap { short: String, long: String },
}

/// What a user of the users file is to the farm.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Identity {
    Coordinator,
    Watcher,
    Worker {
        host: String,
    },
    RobotSim {
        host: String,
    },
    Router {
        site: String,
    },
    /// A name no rule knows: it may do nothing (logged).
    Unknown,
}

impl Identity {
    pub fn of(user: &str) -> Result<Self, AccessError> {
        let (role, host) = match user.split_once('@') {
            Some((role, host)) => (role, Some(host)),
            None => (user, None),
        };
        let named = host.is_some();
        let host = |role: &'static str| -> Result<String, AccessError> {
            let host = host.ok_or(AccessError::NoHost { user: user.to_owned(), role })?;
            let valid = !host.is_empty()
                && host.len() <= 64
                && host.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
            if !valid {
                return Err(AccessError::BadHost { user: user.to_owned(), host: host.to_owned() });
            }
            Ok(host.to_owned())
        };
        Ok(match (role, named) {
            ("coordinator", false) => Identity::Coordinator,
            ("watcher", false) => Identity::Watcher,
            ("worker", _) => Identity::Worker { host: host("worker")? },
            ("robot-sim", _) => Identity::RobotSim { host: host("robot-sim")? },
            ("router", _) => Identity::Router { site: host("router")? },
            _ => Identity::Unknown,
        })
    }
}

impl Identity {
    /// Whether these credentials let a client act under `name`: a host's worker or robot-sim
    /// only under `HOST` and `HOST-*` (what [`access_control`] allows), the other roles under
    /// none of a host's.
    pub fn may_act_as(&self, name: &str) -> bool {
        match self {
            Identity::Worker { host } | Identity::RobotSim { host } => {
                name == host || name.strip_prefix(host.as_str()).is_some_and(|rest| rest.starts_with('-'))
            }
            _ => false,
        }
    }
}

/// The names a host acts under, as key expression chunks: `HOST` itself and `HOST-*`.
fn own_names(host: &str) -> [String; 2] {
    [host.to_owned(), format!("{host}-$*")]
}

fn rule(id: &str, flow: &str, messages: &[&str], key_exprs: &[String]) -> Value {
    json!({ "id": id, "permission": "allow", "flows": [flow], "messages": messages, "key_exprs": key_exprs })
}

fn keys(patterns: &[&str]) -> Vec<String> {
    patterns.iter().map(|p| (*p).to_owned()).collect()
}

/// Every kind of message: what a link between routers carries, both ways.
const ROUTED: [&str; 9] = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
];

/// The rules every role shares, and the coordinator's, the router's and the robot-driving ones.
fn shared_rules() -> Vec<Value> {
    let everything = keys(&["gaitfarm/**"]);
    let run_queries = keys(&[
        "gaitfarm/run/*/lease/*",
        "gaitfarm/run/*/result/*",
        "gaitfarm/run/*/history",
        "gaitfarm/campaign/*/lease/*",
    ]);
    let robot_queries = keys(&["gaitfarm/robot/*/rpc", "gaitfarm/robot/*/steps"]);
    vec![
        rule(
            "follow",
            "ingress",
            &["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"],
            &everything,
        ),
        // A client's publishers and queriers send only where they know of a subscriber or a
        // queryable, so the declarations must reach them.
        rule(
            "be-told",
            "egress",
            &[
                "put",
                "delete",
                "liveliness_token",
                "reply",
                "declare_subscriber",
                "declare_queryable",
                "declare_liveliness_subscriber",
            ],
            &everything,
        ),
        rule("ask-history", "ingress", &["query"], &keys(&["gaitfarm/run/*/history"])),
        rule("serve-run", "ingress", &["declare_queryable", "reply"], &run_queries),
        rule(
            "publish-run",
            "ingress",
            &["put"],
            &keys(&[
                "gaitfarm/run/*/evaluations",
                "gaitfarm/run/*/generations",
                "gaitfarm/run/*/measurements",
                "gaitfarm/run/*/status",
                "gaitfarm/campaign/*/status",
            ]),
        ),
        rule(
            "announce-run",
            "ingress",
            &["liveliness_token"],
            &keys(&["gaitfarm/run/*/alive", "gaitfarm/campaign/*/alive"]),
        ),
        rule("be-asked-for-jobs", "egress", &["query"], &run_queries),
        rule("drive-robots", "ingress", &["query"], &keys(&["gaitfarm/robot/*/rpc", "gaitfarm/robot/*/steps"])),
        // A lockstep stream's later steps are puts, answered on the step query the robot keeps.
        rule("step-robots", "ingress", &["put"], &keys(&["gaitfarm/robot/*/steps"])),
        rule("be-driven", "egress", &["query"], &robot_queries),
        rule("route", "ingress", &ROUTED, &everything),
        rule("route-out", "egress", &ROUTED, &everything),
    ]
}

/// The rules of one host's names.
fn host_rules(identity: &Identity) -> Vec<Value> {
    match identity {
        Identity::Worker { host } => {
            let names = own_names(host);
            vec![
                rule(
                    &format!("fitness-of-{host}"),
                    "ingress",
                    &["put"],
                    &names.iter().map(|n| format!("gaitfarm/worker/{n}/fitness")).collect::<Vec<_>>(),
                ),
                rule(
                    &format!("presence-of-{host}"),
                    "ingress",
                    &["liveliness_token"],
                    &names.iter().map(|n| format!("gaitfarm/client/{n}/alive")).collect::<Vec<_>>(),
                ),
                // Leases and results on the keys of its own names: the coordinator takes the
                // worker from the key, so a stolen password works under its host's names only.
                rule(
                    &format!("jobs-of-{host}"),
                    "ingress",
                    &["query"],
                    &names
                        .iter()
                        .flat_map(|n| {
                            [
                                format!("gaitfarm/run/*/lease/{n}"),
                                format!("gaitfarm/run/*/result/{n}"),
                                format!("gaitfarm/campaign/*/lease/{n}"),
                            ]
                        })
                        .collect::<Vec<_>>(),
                ),
            ]
        }
        Identity::RobotSim { host } => {
            let robots = format!("{host}-$*");
            vec![
                rule(
                    &format!("robots-of-{host}"),
                    "ingress",
                    &["declare_queryable", "reply"],
                    &[format!("gaitfarm/robot/{robots}/rpc"), format!("gaitfarm/robot/{robots}/steps")],
                ),
                rule(&format!("frames-of-{host}"), "ingress", &["put"], &[format!("gaitfarm/robot/{robots}/sensors")]),
                rule(
                    &format!("robot-presence-of-{host}"),
                    "ingress",
                    &["liveliness_token"],
                    &[format!("gaitfarm/robot/{robots}/alive")],
                ),
            ]
        }
        _ => Vec::new(),
    }
}

/// zenoh's `access_control` section for a router whose users file names `users`; links from
/// other sites' routers are taken only on `router_interfaces`.
pub fn access_control(users: &[String], router_interfaces: &[String]) -> Result<Value, AccessError> {
    let identities: Vec<(String, Identity)> =
        users.iter().map(|u| Identity::of(u).map(|i| (u.clone(), i))).collect::<Result<_, _>>()?;
    refuse_overlaps(&identities)?;
    let mut rules = shared_rules();
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    let follower = ["follow", "be-told", "ask-history"];
    for (index, (user, identity)) in identities.iter().enumerate() {
        let subject = format!("user-{index}");
        let mut granted: Vec<String> = match identity {
            Identity::Coordinator => {
                [&follower[..], &["serve-run", "publish-run", "announce-run", "be-asked-for-jobs"]].concat()
            }
            Identity::Watcher => follower.to_vec(),
            Identity::Worker { .. } => [&follower[..], &["drive-robots", "step-robots"]].concat(),
            Identity::RobotSim { .. } => [&follower[..], &["be-driven"]].concat(),
            Identity::Router { site } => {
                if router_interfaces.is_empty() {
                    tracing::warn!(
                        user,
                        site,
                        "a router's link is taken only on a --router-interface, and none is given: it carries nothing"
                    );
                }
                continue;
            }
            Identity::Unknown => {
                tracing::warn!(user, "the users file names a user no rule knows: it may do nothing");
                continue;
            }
        }
        .into_iter()
        .map(str::to_owned)
        .collect();
        for host_rule in host_rules(identity) {
            granted.push(host_rule["id"].as_str().unwrap_or_default().to_owned());
            rules.push(host_rule);
        }
        subjects.push(json!({ "id": subject, "usernames": [user] }));
        policies.push(json!({ "rules": granted, "subjects": [subject] }));
    }
    if !router_interfaces.is_empty() {
        subjects.push(json!({ "id": "router-links", "interfaces": router_interfaces }));
        policies.push(json!({ "rules": ["route", "route-out"], "subjects": ["router-links"] }));
    }
    Ok(json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }))
}

/// Two hosts of one role whose names would overlap (`lab` owns `lab-3-0`, as `lab-3` does).
fn refuse_overlaps(identities: &[(String, Identity)]) -> Result<(), AccessError> {
    let hosts: Vec<(u8, &str)> = identities
        .iter()
        .filter_map(|(_, identity)| match identity {
            Identity::Worker { host } => Some((0, host.as_str())),
            Identity::RobotSim { host } => Some((1, host.as_str())),
            _ => None,
        })
        .collect();
    for (role, short) in &hosts {
        for (other, long) in &hosts {
            if role == other && long.strip_prefix(short).is_some_and(|rest| rest.starts_with('-')) {
                return Err(AccessError::Overlap { short: (*short).to_owned(), long: (*long).to_owned() });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn users(names: &[&str]) -> Vec<String> {
        names.iter().map(|n| (*n).to_owned()).collect()
    }

    #[test]
    fn a_user_name_says_its_role_and_host() {
        assert_eq!(Identity::of("worker@lab3"), Ok(Identity::Worker { host: "lab3".into() }));
        assert_eq!(Identity::of("robot-sim@rack_1"), Ok(Identity::RobotSim { host: "rack_1".into() }));
        assert_eq!(Identity::of("coordinator"), Ok(Identity::Coordinator));
        assert_eq!(Identity::of("coordinator@x"), Ok(Identity::Unknown));
        assert_eq!(Identity::of("admin"), Ok(Identity::Unknown));
        assert!(matches!(Identity::of("worker"), Err(AccessError::NoHost { role: "worker", .. })));
        assert!(matches!(Identity::of("worker@a/b"), Err(AccessError::BadHost { .. })));
        assert!(matches!(Identity::of("worker@*"), Err(AccessError::BadHost { .. })));
    }

    #[test]
    fn a_host_may_act_under_its_own_names_only() {
        let lab3 = Identity::of("worker@lab3").unwrap();
        assert!(lab3.may_act_as("lab3") && lab3.may_act_as("lab3-17"));
        assert!(!lab3.may_act_as("lab4") && !lab3.may_act_as("lab30") && !lab3.may_act_as("lab4-lab3"));
        assert!(!Identity::Watcher.may_act_as("lab3"));
    }

    #[test]
    fn a_host_gets_rules_for_its_own_names_only() {
        let acl = access_control(&users(&["worker@a", "robot-sim@s", "watcher"]), &[]).unwrap();
        let text = acl.to_string();
        assert!(text.contains("gaitfarm/worker/a/fitness") && text.contains("gaitfarm/worker/a-$*/fitness"));
        assert!(text.contains("gaitfarm/robot/s-$*/rpc"));
        assert!(text.contains("gaitfarm/campaign/*/lease/a") && text.contains("gaitfarm/campaign/*/lease/a-$*"));
        assert!(!text.contains("gaitfarm/worker/*/fitness") && !text.contains("gaitfarm/robot/*/sensors"));
        assert_eq!(acl["subjects"].as_array().unwrap().len(), 3);
        // zenoh reads it.
        let mut config = zenoh::Config::default();
        config.insert_json5("access_control", &text).unwrap();
    }

    #[test]
    fn router_links_are_taken_only_on_the_router_interfaces() {
        let without = access_control(&users(&["router@b", "watcher"]), &[]).unwrap();
        assert_eq!(without["subjects"], json!([{ "id": "user-1", "usernames": ["watcher"] }]));
        let with = access_control(&users(&["router@b"]), &["wg0".into()]).unwrap();
        assert_eq!(with["subjects"], json!([{ "id": "router-links", "interfaces": ["wg0"] }]));
    }

    #[test]
    fn hosts_whose_names_would_overlap_are_refused() {
        assert!(matches!(
            access_control(&users(&["worker@lab", "worker@lab-3"]), &[]),
            Err(AccessError::Overlap { .. })
        ));
        assert!(access_control(&users(&["worker@lab", "robot-sim@lab-3", "worker@lab3"]), &[]).is_ok());
    }
}
