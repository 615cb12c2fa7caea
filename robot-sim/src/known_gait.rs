//! The hand-tuned parameter set that walks well in this simulation: the paper's "known
//! parameter set" that the evolution starts from.

use gaitfarm_protocol::GaitParams;

/// A trot (front left with hind right, then the other pair) in a low crouch: shoulders 100 mm
/// and hips 132 mm above the floor, as the ERS-7 stands while walking, 0.32 s per step.
pub fn known_gait() -> GaitParams {
    GaitParams {
        x_f: 10.0,
        y_f: 72.0,
        z_f: -87.0,
        x_h: -12.0,
        y_h: 75.0,
        z_h: -119.0,
        h_f: 18.0,
        h_h: 20.0,
        tilt_f: 0.2,
        tilt_h: 0.2,
        gp_f: 0.6,
        gp_h: 0.6,
        lift_phase: [0.0, 0.5, 0.5, 0.0],
        step_frames: 40.0,
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_known_gait_is_within_bounds() {
        assert!(super::known_gait().validate().is_ok());
    }
}
