//! How runs are scored, as one setting: the course, the fitness weights, the controller, how
//! the two parts combine and when a run is aborted. A run's configuration holds it, and it
//! travels to the workers with every job.

use crate::controller::Controller;
use crate::course::Course;
use crate::fitness::Weights;
use serde::{Deserialize, Serialize};

/// How runs are scored; the paper's values as default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Settings {
    pub course: Course,
    pub weights: Weights,
    pub controller: Controller,
    /// When the two parts are scored as one: forward and backward weights (summing to 1).
    pub forward_weight: f64,
    /// A part whose running fitness falls below this after `abort_after_s` aborts the run.
    pub abort_below: f64,
    pub abort_after_s: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            course: Course::paper(),
            weights: Weights::default(),
            controller: Controller::default(),
            forward_weight: 2.0 / 3.0,
            abort_below: -150.0,
            abort_after_s: 3.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SettingsError {
    #[error("bad course: {0}")]
    Course(#[from] crate::course::CourseError),
    #[error("{name} = {value} must be {rule}")]
    Value { name: &'static str, value: f64, rule: &'static str },
}

impl Settings {
    pub fn validate(&self) -> Result<(), SettingsError> {
        self.course.validate()?;
        let check = |name: &'static str, value: f64, ok: bool, rule: &'static str| {
            if value.is_finite() && ok { Ok(()) } else { Err(SettingsError::Value { name, value, rule }) }
        };
        let w = &self.weights;
        for (name, value) in [
            ("weights.per_lateral_mm", w.per_lateral_mm),
            ("weights.per_heading_rad", w.per_heading_rad),
            ("weights.per_vibration", w.per_vibration),
            ("weights.per_blind", w.per_blind),
        ] {
            check(name, value, value >= 0.0, "finite and not negative")?;
        }
        check("weights.vibration_offset", w.vibration_offset, true, "finite")?;
        check("forward_weight", self.forward_weight, (0.0..=1.0).contains(&self.forward_weight), "between 0 and 1")?;
        check("abort_below", self.abort_below, true, "finite")?;
        check("abort_after_s", self.abort_after_s, self.abort_after_s >= 0.0, "finite and not negative")?;
        let c = &self.controller;
        check("controller.lookahead_s", c.lookahead_s, c.lookahead_s > 0.0, "positive")?;
        check("controller.race_pace_mm_s", c.race_pace_mm_s, c.race_pace_mm_s > 0.0, "positive")?;
        for (name, value) in [
            ("controller.max_forward_mm_s", c.max_forward_mm_s),
            ("controller.max_sideways_mm_s", c.max_sideways_mm_s),
            ("controller.max_turn_rad_s", c.max_turn_rad_s),
        ] {
            check(name, value, value > 0.0, "positive")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_settings_are_valid_and_bad_ones_are_named() {
        Settings::default().validate().unwrap();
        let bad = Settings { forward_weight: 1.5, ..Settings::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("forward_weight"));
        let mut nan = Settings::default();
        nan.controller.lookahead_s = f64::NAN;
        assert!(nan.validate().unwrap_err().to_string().contains("lookahead_s"));
        // A partial file fills the rest with the defaults.
        let partial: Settings = serde_json::from_str(r#"{"forward_weight": 0.8}"#).unwrap();
        assert_eq!(partial.course, Course::paper());
    }
}
