//! A calibration measurement's job and result: what a coordinator asks a worker to measure and
//! what comes back (the measuring itself is `worker::arc_measurement`).

use crate::body::BodyVariant;
use crate::calibration::CalibrationTable;
use crate::client_to_robot::Surface;
use crate::gait_params::GaitParams;
use crate::sensors::Pose2;
use crate::walk::WalkRequest;
use serde::{Deserialize, Serialize};

/// What to measure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArcJob {
    pub gait: GaitParams,
    pub calibration: Option<Box<CalibrationTable>>,
    pub request: WalkRequest,
    pub surface: Surface,
    pub seed: u64,
    /// The robot measured on (the calibration's own: nominal).
    #[serde(default)]
    pub body: BodyVariant,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArcMeasurement {
    pub requested: WalkRequest,
    /// The average speeds in the body frame, from the localized start and end poses.
    pub measured: WalkRequest,
    pub walked_s: f64,
    pub start: Pose2,
    pub end: Pose2,
}
