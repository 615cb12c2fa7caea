//! What a robot answers: on its `rpc` queryable, and to lockstep steps.

use crate::client_to_robot::RobotConfig;
use crate::ids::{ClientId, RobotId};
use crate::sensors::SensorFrame;
use serde::{Deserialize, Serialize};
use std::time::Duration;

/// How long a claim lasts without a request or step from its holder. A holder renews it at
/// least every second (`Command::Renew` when idle), so only a holder that is gone, frozen or
/// cut off from the robot loses its claim, and its robot is free again within seconds. The
/// claim does not hang on a liveliness token: a token seen through some other link can vanish
/// for a moment while the robot and its holder still talk.
pub const CLAIM_LEASE: Duration = Duration::from_secs(5);

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Reply {
    /// The command was carried out.
    Done,
    Info(Box<RobotInfo>),
    Sensors(Box<SensorFrame>),
    Error(RobotError),
}

/// The answer to a `client_to_robot::Step`: its stream and number, and `Reply::Sensors` or an
/// error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stepped {
    pub stream: u64,
    pub number: u64,
    pub reply: Reply,
}

/// How a robot's time advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Clock {
    /// Each step advances one camera frame, as fast as the CPU allows. It answers with the
    /// frame taken while its targets travelled (with the previous step's targets; the first
    /// after a start, standing); its own take effect in the next frame, as on a real robot.
    Lockstep,
    /// Frames are published at 30 Hz of wall-clock time; `Drive` sets the targets.
    Realtime,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotInfo {
    pub robot: RobotId,
    pub clock: Clock,
    pub holder: Option<ClientId>,
    pub config: RobotConfig,
    pub time_s: f64,
    /// Requests and steps this robot could not decode since its process started (each also a
    /// warning in the robot-sim's log).
    pub malformed: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, thiserror::Error)]
pub enum RobotError {
    #[error("the robot is not claimed by {client}; send Claim first")]
    NotHolder { client: ClientId },
    #[error("the robot is held by {holder}; wait for it to release the robot or to go away")]
    HeldByOther { holder: ClientId },
    #[error("invalid gait parameters: {0}")]
    InvalidParams(String),
    #[error("invalid request: {0}")]
    InvalidRequest(String),
    #[error("this robot runs the {clock:?} clock; {hint}")]
    WrongClock { clock: Clock, hint: String },
    #[error("malformed request: {0}")]
    Malformed(String),
    #[error("the robot cannot serve this client: {0}")]
    Unavailable(String),
}
