//! What the calibration report draws, read from a calibration's store: the calibration is
//! rebuilt from its setup and measurements, as `calibrate --resume` does, which gives the
//! table, the error of every round and each boundary point's last measurement.

use anyhow::Context;
use gaitfarm_coordinator::calibration::run::{MeasureId, speed_error};
use gaitfarm_coordinator::calibration::setup::Setup;
use gaitfarm_coordinator::calibration::store::CalibrationStore;
use gaitfarm_protocol::calibration::CalibrationTable;
use gaitfarm_protocol::measurement::ArcMeasurement;
use gaitfarm_protocol::walk_polar::BoundaryPoint;
use std::path::Path;

pub struct CalibrationData {
    pub table: CalibrationTable,
    /// The mean speed error of every round: before any adjustment, then after each.
    pub errors: Vec<f64>,
    pub unmeasured: Vec<usize>,
    /// Every boundary point of the last round with its measurement (`None`: not measurable).
    pub last_round: Vec<(BoundaryPoint, Option<ArcMeasurement>)>,
    /// Whether the table interpolates several parameter sets (specialised turning or backward).
    pub several_sets: bool,
    pub setup_json: serde_json::Value,
}

impl CalibrationData {
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let store =
            CalibrationStore::open(path).with_context(|| format!("cannot read the calibration {}", path.display()))?;
        let setup_json = store.setup()?;
        let setup: Setup =
            serde_json::from_value(setup_json.clone()).context("the stored calibration setup cannot be read")?;
        let mut calibration = setup.calibration();
        let measurements = store.measurements()?;
        let last = measurements
            .iter()
            .filter_map(|(id, _)| match id {
                MeasureId::Point { round, .. } => Some(*round),
                MeasureId::Sweep { .. } => None,
            })
            .max();
        let last_round = measurements
            .iter()
            .filter_map(|(id, m)| match id {
                MeasureId::Point { point, round } if Some(*round) == last => Some((*point, *m)),
                _ => None,
            })
            .collect();
        for (id, measured) in measurements {
            calibration.submit(id, measured);
        }
        let table = calibration.table().clone();
        let several_sets = table.headings.iter().flatten().any(|boundary| boundary.gait.is_some());
        Ok(Self {
            errors: calibration.errors().to_vec(),
            unmeasured: calibration.unmeasured().to_vec(),
            table,
            last_round,
            several_sets,
            setup_json,
        })
    }

    /// The last round's remaining error of a measured point, normalised as the rounds' mean.
    pub fn remaining_error(&self, measured: &ArcMeasurement) -> f64 {
        speed_error(&measured.requested, &measured.measured, &self.table.normalisation)
    }

    pub fn label(&self) -> &'static str {
        if self.several_sets { "several parameter sets" } else { "one parameter set" }
    }
}
