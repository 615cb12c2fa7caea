//! Specialised parameter sets made from an omnidirectional one (the paper's section 2.6).

use gaitfarm_protocol::GaitParams;

/// Fast turning on the spot: the omnidirectional set with the front and hind feet moved
/// `closer_mm` each toward the body's centre, so that the feet circle the centre of rotation
/// on a smaller radius and the same strokes turn the body faster.
pub fn fast_turning(omnidirectional: &GaitParams, closer_mm: f64) -> GaitParams {
    let mut genes = omnidirectional.genes();
    // x_f (gene 0) is forward of the centre, x_h (gene 3) behind it.
    genes[0] -= closer_mm;
    genes[3] += closer_mm;
    GaitParams::from_genes_clamped(genes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use gaitfarm_protocol::known_gait::known_gait;

    #[test]
    fn the_feet_move_toward_the_centre() {
        let known = known_gait();
        let turning = fast_turning(&known, 12.0);
        assert_eq!((turning.x_f, turning.x_h), (known.x_f - 12.0, known.x_h + 12.0));
        assert_eq!(turning.y_f, known.y_f);
        assert!(turning.validate().is_ok());
    }
}
