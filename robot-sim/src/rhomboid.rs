//! A foot's path through one step: a rhomboid (parallelogram) in the vertical plane of its
//! ground stroke. The bottom edge is the ground stroke; the lift and lowering edges are slanted
//! by `tilt` (horizontal run per unit of rise, in the swing direction); the top edge is the
//! swing at the step height.

use nalgebra::{Vector2, Vector3};

/// How the swing's time is shared: lift, carry at the step height, lower.
const LIFT_SHARE: f64 = 0.25;
const LOWER_SHARE: f64 = 0.25;

#[derive(Debug, Clone, Copy)]
pub struct Rhomboid {
    /// Where the paw rests when the robot stands (relative to its J1 pivot, mm).
    pub neutral: Vector3<f64>,
    /// The paw's displacement relative to the body while on the ground (mm, horizontal).
    pub stroke: Vector2<f64>,
    /// Highest lift above the ground stroke (mm).
    pub height: f64,
    pub tilt: f64,
    /// Fraction of the step on the ground (gp).
    pub ground_fraction: f64,
}

impl Rhomboid {
    /// The paw position at `since_lift`, the fraction of a step since this leg last lifted
    /// (0..1), and whether the paw is meant to be on the ground then.
    pub fn at(&self, since_lift: f64) -> (Vector3<f64>, bool) {
        let u = since_lift.rem_euclid(1.0);
        let half = Vector3::new(self.stroke.x, self.stroke.y, 0.0) * 0.5;
        let touch_down = self.neutral - half;
        let lift_off = self.neutral + half;
        let swing_direction = if self.stroke.norm() > 1e-9 { -self.stroke.normalize() } else { Vector2::zeros() };
        let rise = Vector3::new(
            swing_direction.x * self.tilt * self.height,
            swing_direction.y * self.tilt * self.height,
            self.height,
        );
        let swing = 1.0 - self.ground_fraction;
        if u >= swing {
            let s = (u - swing) / self.ground_fraction;
            return (touch_down + (lift_off - touch_down) * s, true);
        }
        let s = u / swing;
        let position = if s < LIFT_SHARE {
            lift_off + rise * (s / LIFT_SHARE)
        } else if s < 1.0 - LOWER_SHARE {
            let carry = (s - LIFT_SHARE) / (1.0 - LIFT_SHARE - LOWER_SHARE);
            lift_off + rise + (touch_down - lift_off) * carry
        } else {
            let lower = (s - (1.0 - LOWER_SHARE)) / LOWER_SHARE;
            touch_down + rise * (1.0 - lower)
        };
        (position, false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Rhomboid {
        Rhomboid {
            neutral: Vector3::new(10.0, 12.0, -90.0),
            stroke: Vector2::new(-40.0, 0.0),
            height: 20.0,
            tilt: 0.5,
            ground_fraction: 0.6,
        }
    }

    #[test]
    fn corners_form_a_parallelogram_slanted_by_tilt() {
        let r = sample();
        let (lift_off, on_ground) = r.at(0.0);
        assert!(!on_ground);
        assert!((lift_off - Vector3::new(-10.0, 12.0, -90.0)).norm() < 1e-9);
        // Top of the lift edge: up by the height, forward (the swing direction) by tilt * height.
        let (top, _) = r.at(0.4 * LIFT_SHARE);
        assert!((top - Vector3::new(0.0, 12.0, -70.0)).norm() < 1e-9);
        let (touch_down, on_ground) = r.at(0.4);
        assert!(on_ground);
        assert!((touch_down - Vector3::new(30.0, 12.0, -90.0)).norm() < 1e-9);
    }

    #[test]
    fn ground_contact_lasts_the_ground_fraction() {
        let r = sample();
        let samples = 10_000;
        let on_ground = (0..samples).filter(|i| r.at(*i as f64 / samples as f64).1).count();
        assert!((on_ground as f64 / samples as f64 - 0.6).abs() < 1e-3);
    }

    #[test]
    fn stance_moves_the_paw_by_the_stroke_at_constant_speed() {
        let r = sample();
        let (a, _) = r.at(0.5);
        let (b, _) = r.at(0.7);
        assert!((b - a - Vector3::new(-40.0 * 0.2 / 0.6, 0.0, 0.0)).norm() < 1e-9);
    }
}
