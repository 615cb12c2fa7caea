//! How one robot's eye differs from what its localization assumes: the worker undistorts every
//! image with one calibrated ERS-7's lens (Tekkotsu's) and turns bearings with the head's joint
//! readings, while each real ERS-7's camera differs from that calibration and each joint
//! sensor reads with an offset of its own (docs/robot-model.md, "What the eye gets wrong").

use crate::gait_params::ParamError;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EyeVariant {
    /// Factor on the lens's focal lengths, both axes.
    pub focal: f64,
    /// Where the principal point lies from the calibrated one (px: right, down).
    pub principal_px: [f64; 2],
    /// Added to the lens's first radial distortion coefficient.
    pub k1: f64,
    /// What the neck-tilt and head-pan sensors read less the joints' angles (rad).
    pub reading_offsets_rad: [f64; 2],
}

/// The half-widths of what another ERS-7 may differ by, as far as the sources bound them, before
/// [`EYE_SPREAD`]:
/// - focal 0.75 %: the one calibration's own fx and fy (198.8 and 200.3 px) differ by that on
///   a sensor with square pixels, so that is how well a calibration pins the focal length;
/// - principal point 5 px: the calibrated robot's lies (-1.3, +5.0) px from the image centre;
///   another lens, mounted within the same tolerance, can be off by as much the other way;
/// - k1 0.03, a fifth of the calibrated -0.147: the calibration gives k1 and k2 (0.385)
///   together, and a change in one is largely made up by the other;
/// - readings 1 degree: OPEN-R's joint values come from potentiometers on the joints, whose
///   zeros no team's code takes as exact (rUNSWift fits the head's tilt per robot).
pub const EYE_HALF_WIDTHS: EyeVariant =
    EyeVariant { focal: 0.0075, principal_px: [5.0, 5.0], k1: 0.03, reading_offsets_rad: [0.01745, 0.01745] };

/// The one constant fitted to the paper's localization: the factor on [`EYE_HALF_WIDTHS`] that
/// makes the typical robot's single images err by the paper's 38 mm along the pattern's wall
/// (`gaitfarm bench localization`; docs/benchmarks.md, "Localization"). Every other figure
/// of the localization is measured with it.
pub const EYE_SPREAD: f64 = 2.5;

impl EyeVariant {
    /// A robot whose eye is the calibration: what the localization assumes, exactly.
    pub const CALIBRATED: EyeVariant =
        EyeVariant { focal: 1.0, principal_px: [0.0, 0.0], k1: 0.0, reading_offsets_rad: [0.0, 0.0] };

    /// The farm's robot when no other is drawn: every deviation at the root mean square of its
    /// range (a uniform draw within +-h has h / sqrt(3)), with signs of no meaning but fixed.
    pub const TYPICAL: EyeVariant = {
        const RMS: f64 = 0.577_350_269_189_625_8;
        Self::within_range([RMS, RMS, -RMS, RMS, -RMS, RMS])
    };

    /// The eye with every deviation a fraction `u` (each in -1..=1) of its range.
    pub const fn within_range(u: [f64; 6]) -> EyeVariant {
        let h = EYE_HALF_WIDTHS;
        let s = EYE_SPREAD;
        EyeVariant {
            focal: 1.0 + s * u[0] * h.focal,
            principal_px: [s * u[1] * h.principal_px[0], s * u[2] * h.principal_px[1]],
            k1: s * u[3] * h.k1,
            reading_offsets_rad: [s * u[4] * h.reading_offsets_rad[0], s * u[5] * h.reading_offsets_rad[1]],
        }
    }

    /// Refuses what is not a number or beyond any camera that could still be called an ERS-7's.
    pub fn validate(&self) -> Result<(), ParamError> {
        let checks: [(&'static str, f64, f64); 6] = [
            ("eye.focal", self.focal, 0.2),
            ("eye.principal_px[0]", self.principal_px[0], 40.0),
            ("eye.principal_px[1]", self.principal_px[1], 40.0),
            ("eye.k1", self.k1, 0.3),
            ("eye.reading_offsets_rad[0]", self.reading_offsets_rad[0], 0.2),
            ("eye.reading_offsets_rad[1]", self.reading_offsets_rad[1], 0.2),
        ];
        for (name, value, half_width) in checks {
            let centre = if name == "eye.focal" { 1.0 } else { 0.0 };
            let (min, max) = (centre - half_width, centre + half_width);
            if !(value.is_finite() && (min..=max).contains(&value)) {
                return Err(ParamError::Body { name, value, min, max });
            }
        }
        Ok(())
    }
}

impl Default for EyeVariant {
    fn default() -> Self {
        Self::TYPICAL
    }
}

impl std::fmt::Display for EyeVariant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [px, py] = self.principal_px;
        let [tilt, pan] = self.reading_offsets_rad.map(f64::to_degrees);
        write!(
            f,
            "eye: focal x{:.4}, centre {px:+.1}/{py:+.1} px, k1 {:+.3}, tilt/pan read {tilt:+.1}/{pan:+.1} deg off",
            self.focal, self.k1
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_typical_eye_lies_within_its_ranges_and_is_valid() {
        let typical = EyeVariant::TYPICAL;
        assert!(typical.validate().is_ok());
        let corner = EyeVariant::within_range([1.0; 6]);
        assert!((typical.focal - 1.0).abs() < corner.focal - 1.0);
        assert!(typical.k1.abs() < corner.k1);
        assert_eq!(EyeVariant::within_range([0.0; 6]), EyeVariant::CALIBRATED);
    }

    #[test]
    fn nonsense_is_refused_with_its_name() {
        let blurred = EyeVariant { focal: 2.0, ..EyeVariant::CALIBRATED };
        assert!(blurred.validate().unwrap_err().to_string().contains("eye.focal"));
        let broken = EyeVariant { reading_offsets_rad: [0.0, f64::NAN], ..EyeVariant::CALIBRATED };
        assert!(broken.validate().unwrap_err().to_string().contains("reading_offsets"));
    }
}
