//! The robot's position from the angles between three landmarks on a line, by the sine theorem
//! applied twice (the paper's figure 2c).
//!
//! Landmarks A, M and B lie on the wall x = 0 at y = -a, 0 and +b; the robot stands at x < 0.
//! alpha is the angle at the robot between A and M, beta between M and B. delta is the angle at
//! A between the wall and the line to the robot, and c the distance from A to the robot:
//!
//! - triangles A-P-M and M-P-B share P-M: a sin(delta) / sin(alpha) = b sin(alpha + beta + delta) / sin(beta),
//!   so tan(delta) = b sin(alpha) sin(alpha + beta) / (a sin(beta) - b sin(alpha) cos(alpha + beta));
//! - c = a sin(pi - alpha - delta) / sin(alpha);
//! - x = -c sin(delta), y = -a + c cos(delta).

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Position {
    pub x_mm: f64,
    pub y_mm: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ResectionError {
    #[error("angles alpha = {alpha}, beta = {beta} (rad) do not come from a point in front of the landmarks")]
    Degenerate { alpha: f64, beta: f64 },
}

/// The position from alpha and beta (radians) and the landmark distances a and b (mm).
pub fn resect(alpha: f64, beta: f64, a: f64, b: f64) -> Result<Position, ResectionError> {
    let degenerate = ResectionError::Degenerate { alpha, beta };
    if !(alpha.is_finite() && beta.is_finite()) || alpha <= 0.0 || beta <= 0.0 || alpha + beta >= std::f64::consts::PI {
        return Err(degenerate);
    }
    let delta = (b * alpha.sin() * (alpha + beta).sin()).atan2(a * beta.sin() - b * alpha.sin() * (alpha + beta).cos());
    let c = a * (std::f64::consts::PI - alpha - delta).sin() / alpha.sin();
    if !(c.is_finite() && c > 0.0 && delta > 0.0 && delta < std::f64::consts::PI) {
        return Err(degenerate);
    }
    Ok(Position { x_mm: -c * delta.sin(), y_mm: -a + c * delta.cos() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The exact angles a point sees the landmarks under.
    fn angles(x: f64, y: f64, a: f64, b: f64) -> (f64, f64) {
        let bearing = |ly: f64| (ly - y).atan2(-x);
        (bearing(0.0) - bearing(-a), bearing(b) - bearing(0.0))
    }

    proptest! {
        // Over the area the pattern serves (0.6 to 2.6 m from the wall, up to 45 degrees to
        // either side), noise-free angles give back the position exactly.
        #[test]
        fn resection_is_exact_on_noise_free_angles(distance in 600.0f64..2600.0, side in -1.0f64..1.0) {
            let (x, y) = (-distance, side * distance);
            let (alpha, beta) = angles(x, y, 200.0, 200.0);
            let p = resect(alpha, beta, 200.0, 200.0).unwrap();
            prop_assert!((p.x_mm - x).abs() < 1e-6 && (p.y_mm - y).abs() < 1e-6, "{p:?} for ({x}, {y})");
        }
    }

    #[test]
    fn unequal_landmark_distances_work_too() {
        let (alpha, beta) = angles(-900.0, 300.0, 150.0, 250.0);
        let p = resect(alpha, beta, 150.0, 250.0).unwrap();
        assert!((p.x_mm + 900.0).abs() < 1e-6 && (p.y_mm - 300.0).abs() < 1e-6);
    }

    #[test]
    fn impossible_angles_are_refused() {
        assert!(resect(0.0, 0.1, 200.0, 200.0).is_err());
        assert!(resect(f64::NAN, 0.1, 200.0, 200.0).is_err());
        assert!(resect(2.0, 1.5, 200.0, 200.0).is_err());
    }
}
