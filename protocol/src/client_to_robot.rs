//! Requests a client (a worker, a test, the demo) sends to one robot's `rpc` queryable.

use crate::body::BodyVariant;
use crate::calibration::CalibrationTable;
use crate::gait_params::GaitParams;
use crate::ids::ClientId;
use crate::sensors::Pose2;
use crate::walk::{HeadRequest, WalkRequest};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Request {
    /// Who asks. Every command but `Describe` and `Claim` must come from the robot's holder.
    pub client: ClientId,
    pub command: Command,
}

/// A lockstep step, asked as a query on `keys::robot_steps`, so that the answer goes to the
/// stepping client alone: no subscriber on `gaitfarm/**` ever draws a robot's traffic, nor can
/// a slow one hold it back. The robot replies with a `robot_to_client::Stepped` of the same
/// number: the sensor data of the frame in progress (taken with the previous step's targets),
/// and walks the next frame with these targets. A client that hears nothing asks the same step
/// again; the robot answers a repeat from memory without walking further, and ignores numbers
/// older than the last of the same stream.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Step {
    /// Who steps: only the robot's holder may.
    pub client: ClientId,
    /// Chosen at random by each stream of steps, so that a client that starts counting again
    /// (restarted, or a second stream of the same client) is not taken for a late repeat.
    pub stream: u64,
    /// Counts up by one per step of the stream, from 1.
    pub number: u64,
    pub walk: WalkRequest,
    pub head: HeadRequest,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Command {
    /// Who holds the robot, its clock and configuration. Anyone may ask.
    Describe,
    /// Takes the robot for a claim lease (`robot_to_client::CLAIM_LEASE`): every request and
    /// step of the holder renews it, and a robot that hears nothing from its holder for that
    /// long is free again. A holder that claims again keeps its claim.
    Claim,
    /// Renews the holder's claim and does nothing else: what a holder sends while it has
    /// nothing for the robot to do. Refused with `NotHolder` if the claim was lost, so that a
    /// holder never takes a freshly restarted robot for the one it configured.
    Renew,
    /// Gives the robot back.
    Release,
    /// Sets gait, surface, noise seed and start pose, and resets the robot to the start pose.
    Configure(RobotConfig),
    /// Changes the walking engine's parameter set on the fly, where the robot stands (the
    /// evaluation run switches from the forward to the backward set between its parts).
    SetGait(GaitParams),
    /// Puts the robot back at its configured start pose with fresh noise (simulation only).
    Reset,
    /// Real-time clock: take these targets from now on; frames arrive on `keys::robot_sensors`.
    Drive { walk: WalkRequest, head: HeadRequest },
}

/// Floor presets; the paper recalibrates per surface.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Surface {
    /// The RoboCup field's carpet: high friction.
    Carpet,
    /// A smooth hard floor (linoleum, wood): paws slip more.
    HardFloor,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotConfig {
    pub gait: GaitParams,
    pub surface: Surface,
    /// Seeds the camera and sensor noise; the physics itself is deterministic.
    pub seed: u64,
    /// Where the robot starts, in the world frame.
    pub start: Pose2,
    /// The odometry calibration the walking engine applies to every request (and its
    /// parameter sets per boundary point), or none: requests are stepped as they are.
    pub calibration: Option<Box<CalibrationTable>>,
    /// How this robot's body differs from the nominal ERS-7's.
    #[serde(default)]
    pub body: BodyVariant,
}
