//! The hand-tuned parameter set that walks well in this simulation: the paper's "known
//! parameter set" that the evolution starts from.

use crate::GaitParams;

/// A trot (front left with hind right, then the other pair) on the paws, body pitched nose-down
/// by about 6 degrees: front paws 30 mm ahead of the shoulders and hind paws 25 mm behind the
/// hips, shoulders about 125 mm and hips 138 mm above the floor (paw centres 13 mm up), 0.448 s
/// per step, each foot half the step on the ground and lifted 24 mm. Tuned by hand on the
/// simulated ERS-7 as a team's walk of the year before would be (docs/robot-model.md, "The
/// known gait"): about 300 mm/s straight forward, its fastest direction, 245 backward, 100
/// sideways, 1.8 rad/s turning; the evolution and the calibration are there to improve it.
pub fn known_gait() -> GaitParams {
    GaitParams {
        x_f: 30.0,
        y_f: 78.0,
        z_f: -112.0,
        x_h: -25.0,
        y_h: 82.0,
        z_h: -125.0,
        h_f: 24.0,
        h_h: 24.0,
        tilt_f: -0.2,
        tilt_h: 0.15,
        gp_f: 0.5,
        gp_h: 0.5,
        lift_phase: [0.0, 0.5, 0.5, 0.0],
        step_frames: 56.0,
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_known_gait_is_within_bounds() {
        assert!(super::known_gait().validate().is_ok());
    }
}
