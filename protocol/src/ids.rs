//! Identifiers that appear inside key expressions. They are validated once, when made, so that
//! no key built from them can contain a wildcard or an extra chunk.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("invalid {kind} id {value:?}: use 1 to 64 characters from a-z, A-Z, 0-9, '-' and '_'")]
pub struct IdError {
    kind: &'static str,
    value: String,
}

/// How much of a refused id an error quotes: an id comes from outside, and a hostile one can be
/// megabytes long.
const QUOTED: usize = 80;

fn validate(kind: &'static str, value: &str) -> Result<(), IdError> {
    let ok = !value.is_empty()
        && value.len() <= 64
        && value.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
    if ok {
        return Ok(());
    }
    let mut quoted: String = value.chars().take(QUOTED).collect();
    if quoted.len() < value.len() {
        quoted.push_str(&format!("... ({} bytes)", value.len()));
    }
    Err(IdError { kind, value: quoted })
}

macro_rules! key_safe_id {
    ($(#[$doc:meta])* $name:ident, $kind:literal) => {
        $(#[$doc])*
        #[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
        #[serde(try_from = "String", into = "String")]
        pub struct $name(String);

        impl $name {
            pub fn new(value: impl Into<String>) -> Result<Self, IdError> {
                let value = value.into();
                validate($kind, &value)?;
                Ok(Self(value))
            }
            pub fn as_str(&self) -> &str {
                &self.0
            }
        }
        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(&self.0)
            }
        }
        impl FromStr for $name {
            type Err = IdError;
            fn from_str(s: &str) -> Result<Self, IdError> {
                Self::new(s)
            }
        }
        impl TryFrom<String> for $name {
            type Error = IdError;
            fn try_from(s: String) -> Result<Self, IdError> {
                Self::new(s)
            }
        }
        impl From<$name> for String {
            fn from(id: $name) -> String {
                id.0
            }
        }
    };
}

key_safe_id!(
    /// Names one robot, simulated or real, e.g. `sim0-3` (process `sim0`, robot 3).
    RobotId, "robot"
);
key_safe_id!(
    /// Names one client of a robot (a worker); its claims last while it talks to the robot.
    ClientId, "client"
);
key_safe_id!(
    /// Names one evolution run on the network; its coordinator serves the keys under
    /// `gaitfarm/run/{run}/`.
    RunId, "run"
);
key_safe_id!(
    /// Names one campaign on the network: many runs served together, whose workers ask for a
    /// job of any of them under `gaitfarm/campaign/{campaign}/`.
    CampaignId, "campaign"
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wildcards_and_separators_are_refused() {
        for bad in ["", "a/b", "*", "a**", "$x", "a b", &"x".repeat(65)] {
            assert!(RobotId::new(bad).is_err(), "{bad:?} accepted");
        }
        assert_eq!(RobotId::new("sim0-3").unwrap().to_string(), "sim0-3");
        let huge = RobotId::new("\u{7}".repeat(1 << 20)).unwrap_err().to_string();
        assert!(huge.len() < 1000 && huge.contains("(1048576 bytes)"), "{huge}");
    }

    #[test]
    fn decoding_validates() {
        let bytes = crate::encode(&"a/b".to_string()).unwrap();
        assert!(crate::decode::<RobotId>(&bytes).is_err());
    }
}
