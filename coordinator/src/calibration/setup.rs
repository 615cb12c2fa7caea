//! What a calibration starts from, kept in its store so that `--resume` starts it again and
//! the report knows what was calibrated.

use super::run::{CalibrationPlan, CalibrationRun};
use gaitfarm_protocol::GaitParams;
use gaitfarm_protocol::calibration::CalibrationTable;
use gaitfarm_protocol::client_to_robot::Surface;
use serde::{Deserialize, Serialize};

/// The store's file name inside a calibration's directory.
pub const STORE_FILE: &str = "calibration.sqlite";

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Setup {
    pub plan: CalibrationPlan,
    /// The table the first pass starts from (uncalibrated, or the one continued).
    pub start: CalibrationTable,
    pub gait: GaitParams,
    pub surface: Surface,
    /// Seed of the robots' sensor noise.
    pub seed: u64,
}

impl Setup {
    pub fn calibration(&self) -> CalibrationRun {
        CalibrationRun::new(self.plan.clone(), self.start.clone(), self.gait, self.surface, self.seed)
    }
}
