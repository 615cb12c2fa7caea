//! The parameter set of the walking engine: exactly the parameters of the paper's Table 1.
//!
//! Lengths are millimetres in the robot's body frame (x forward, y left, z up). Foot positions
//! are the neutral (resting) position of a left foot; right feet mirror y. Front feet are
//! relative to the middle between the front shoulders (the J1 axes), hind feet to the middle
//! between the hind hips. Every parameter has physical bounds; a set outside them, or holding a
//! NaN or an infinity, is refused by [`GaitParams::validate`] with the parameter's name.

use serde::{Deserialize, Serialize};

/// One gait: the genes the evolution works on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaitParams {
    /// Front foot, forward of the front shoulders (mm).
    pub x_f: f64,
    /// Front foot, lateral distance from the body's midline (mm).
    pub y_f: f64,
    /// Front foot height relative to the shoulders (mm, negative: below).
    pub z_f: f64,
    /// Hind foot, forward of the hind hips (mm).
    pub x_h: f64,
    /// Hind foot, lateral distance from the body's midline (mm).
    pub y_h: f64,
    /// Hind foot height relative to the hips (mm, negative: below).
    pub z_h: f64,
    /// Highest lift of a front foot during its swing (mm).
    pub h_f: f64,
    /// Highest lift of a hind foot during its swing (mm).
    pub h_h: f64,
    /// Slant of the front rhomboid's lift and lowering edges: horizontal offset per unit of
    /// height, in the swing direction (dimensionless; 0 lifts vertically).
    pub tilt_f: f64,
    /// The same for the hind feet.
    pub tilt_h: f64,
    /// Fraction of a step a front foot is on the ground (the paper's gp_v).
    pub gp_f: f64,
    /// Fraction of a step a hind foot is on the ground (the paper's gp_h).
    pub gp_h: f64,
    /// When each leg lifts, as a fraction of the step: front left, front right, hind left,
    /// hind right. (0, 0.5, 0.5, 0) is the trot.
    pub lift_phase: [f64; 4],
    /// Duration of a full step in motor frames of 8 ms.
    pub step_frames: f64,
}

/// Names of the genes, in the order of [`GaitParams::genes`].
pub const GENE_NAMES: [&str; 17] = [
    "x_f", "y_f", "z_f", "x_h", "y_h", "z_h", "h_f", "h_h", "tilt_f", "tilt_h", "gp_f", "gp_h", "l_fl", "l_fr", "l_hl",
    "l_hr", "T",
];

/// Physical bounds of each gene, in the order of [`GENE_NAMES`], with the reason in the docs
/// below. Feet must stay within the legs' reach (upper leg 69.5 mm, lower 77-83 mm) and clear
/// of the body; phases are fractions; T from 80 ms to 1 s.
pub const GENE_BOUNDS: [(f64, f64); 17] = [
    (-40.0, 70.0),   // x_f
    (45.0, 110.0),   // y_f
    (-135.0, -60.0), // z_f
    (-70.0, 40.0),   // x_h
    (45.0, 110.0),   // y_h
    (-140.0, -60.0), // z_h
    (0.0, 50.0),     // h_f
    (0.0, 50.0),     // h_h
    (-1.0, 1.0),     // tilt_f
    (-1.0, 1.0),     // tilt_h
    (0.3, 0.9),      // gp_f
    (0.3, 0.9),      // gp_h
    (0.0, 1.0),      // l_fl
    (0.0, 1.0),      // l_fr
    (0.0, 1.0),      // l_hl
    (0.0, 1.0),      // l_hr
    (10.0, 125.0),   // T
];

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("gait parameter {name} = {value} is not a finite number")]
    NotFinite { name: &'static str, value: f64 },
    #[error("gait parameter {name} = {value} is outside its bounds [{min}, {max}]")]
    OutOfBounds { name: &'static str, value: f64, min: f64, max: f64 },
    #[error("a gait parameter set has {expected} genes, got {got}")]
    WrongLength { expected: usize, got: usize },
    #[error("robot body {name} = {value} must be a number in [{min}, {max}]")]
    Body { name: &'static str, value: f64, min: f64, max: f64 },
}

impl GaitParams {
    /// The genes as a flat vector, in the order of [`GENE_NAMES`].
    pub fn genes(&self) -> [f64; 17] {
        let l = self.lift_phase;
        [
            self.x_f,
            self.y_f,
            self.z_f,
            self.x_h,
            self.y_h,
            self.z_h,
            self.h_f,
            self.h_h,
            self.tilt_f,
            self.tilt_h,
            self.gp_f,
            self.gp_h,
            l[0],
            l[1],
            l[2],
            l[3],
            self.step_frames,
        ]
    }

    /// Rebuilds a set from genes and validates it.
    pub fn from_genes(genes: &[f64]) -> Result<Self, ParamError> {
        let g: [f64; 17] = genes.try_into().map_err(|_| ParamError::WrongLength { expected: 17, got: genes.len() })?;
        let params = Self {
            x_f: g[0],
            y_f: g[1],
            z_f: g[2],
            x_h: g[3],
            y_h: g[4],
            z_h: g[5],
            h_f: g[6],
            h_h: g[7],
            tilt_f: g[8],
            tilt_h: g[9],
            gp_f: g[10],
            gp_h: g[11],
            lift_phase: [g[12], g[13], g[14], g[15]],
            step_frames: g[16],
        };
        params.validate()?;
        Ok(params)
    }

    /// Checks every gene against its bounds; the error names the first one outside.
    pub fn validate(&self) -> Result<(), ParamError> {
        for ((name, value), (min, max)) in GENE_NAMES.iter().zip(self.genes()).zip(GENE_BOUNDS) {
            if !value.is_finite() {
                return Err(ParamError::NotFinite { name, value });
            }
            if value < min || value > max {
                return Err(ParamError::OutOfBounds { name, value, min, max });
            }
        }
        Ok(())
    }

    /// The same set with every gene moved into its bounds (NaN goes to the lower bound).
    pub fn clamped(&self) -> Self {
        Self::from_genes_clamped(self.genes())
    }

    /// A set from genes moved into their bounds (NaN goes to the lower bound): what genetic
    /// operators and perturbations use, since their results may stray outside.
    pub fn from_genes_clamped(mut genes: [f64; 17]) -> Self {
        for (gene, (min, max)) in genes.iter_mut().zip(GENE_BOUNDS) {
            *gene = if gene.is_nan() { min } else { gene.clamp(min, max) };
        }
        Self::from_genes(&genes).expect("clamped genes are within bounds")
    }

    /// The step duration in seconds.
    pub fn step_seconds(&self) -> f64 {
        self.step_frames * crate::walk::MOTOR_FRAME_SECONDS
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> GaitParams {
        GaitParams::from_genes(&GENE_BOUNDS.map(|(lo, hi)| 0.5 * (lo + hi))).unwrap()
    }

    #[test]
    fn genes_round_trip() {
        let p = sample();
        assert_eq!(GaitParams::from_genes(&p.genes()).unwrap(), p);
    }

    #[test]
    fn out_of_bounds_names_the_parameter() {
        let mut p = sample();
        p.gp_h = 1.5;
        let error = p.validate().unwrap_err();
        assert_eq!(error.to_string(), "gait parameter gp_h = 1.5 is outside its bounds [0.3, 0.9]");
        p.gp_h = f64::NAN;
        assert!(matches!(p.validate(), Err(ParamError::NotFinite { name: "gp_h", .. })));
        p.gp_h = 0.5;
        p.step_frames = f64::INFINITY;
        assert!(matches!(p.validate(), Err(ParamError::NotFinite { name: "T", .. })));
    }

    #[test]
    fn clamping_lands_inside() {
        let mut p = sample();
        p.h_f = 1e9;
        p.tilt_h = f64::NAN;
        let c = p.clamped();
        assert!(c.validate().is_ok());
        assert_eq!(c.h_f, 50.0);
        assert_eq!(c.tilt_h, -1.0);
    }

    #[test]
    fn wrong_gene_count_is_refused() {
        assert!(matches!(GaitParams::from_genes(&[1.0; 3]), Err(ParamError::WrongLength { got: 3, .. })));
    }
}
