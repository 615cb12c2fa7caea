//! The hand-tuned parameter set that walks well in this simulation: the paper's "known
//! parameter set" that the evolution starts from.

use crate::GaitParams;

/// A trot (front left with hind right, then the other pair) in the ERS-7's walking crouch:
/// shoulders about 110 mm and hips 135 mm above the floor (paw centres 13 mm up), body pitched
/// nose-down, 0.448 s per step, each foot half the step on the ground and lifted 15 mm. Tuned by
/// hand in the simulation at the ERS-7's joint speeds: a quicker step or a higher lift needs
/// faster knees than the robot has. A cautious walk (about 150 mm/s at most straight forward),
/// which the evolution and the calibration are there to improve.
pub fn known_gait() -> GaitParams {
    GaitParams {
        x_f: 20.0,
        y_f: 72.0,
        z_f: -97.0,
        x_h: -20.0,
        y_h: 75.0,
        z_h: -122.0,
        h_f: 15.0,
        h_h: 15.0,
        tilt_f: 0.2,
        tilt_h: 0.2,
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
