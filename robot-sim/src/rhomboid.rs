//! A foot's path through one step: a rhomboid (parallelogram) in the vertical plane of its
//! ground stroke. The bottom edge is the ground stroke; the lift and lowering edges are slanted
//! by `tilt` (horizontal run per unit of rise, in the swing direction); the top edge is the
//! swing at the step height.
//!
//! The swing's time is shared between the lift edge, the top edge and the lowering edge as
//! `shares` says; the engine gives each edge the share its joints need (see `gait`), so that a
//! long stroke is not squeezed into a fixed half of the swing.

use nalgebra::{Vector2, Vector3};

#[derive(Debug, Clone, Copy)]
pub struct Rhomboid {
    /// Where the paw rests when the robot stands (relative to its J1 pivot, mm).
    pub neutral: Vector3<f64>,
    /// The paw's displacement relative to the body while on the ground (mm, horizontal).
    pub stroke: Vector2<f64>,
    /// Highest lift above the ground stroke (mm).
    pub height: f64,
    pub tilt: f64,
    /// Fraction of a step on the ground (gp).
    pub ground_fraction: f64,
    /// Shares of the swing's time for the lift edge, the top edge and the lowering edge
    /// (summing to 1).
    pub shares: [f64; 3],
}

impl Rhomboid {
    /// The lift edge: from lift-off to the top of the step.
    fn rise(&self) -> Vector3<f64> {
        let swing_direction = if self.stroke.norm() > 1e-9 { -self.stroke.normalize() } else { Vector2::zeros() };
        Vector3::new(
            swing_direction.x * self.tilt * self.height,
            swing_direction.y * self.tilt * self.height,
            self.height,
        )
    }

    /// The swing's corners: lift-off, the top of the lift edge, the top of the lowering edge,
    /// touch-down.
    pub fn corners(&self) -> [Vector3<f64>; 4] {
        let half = Vector3::new(self.stroke.x, self.stroke.y, 0.0) * 0.5;
        let (lift_off, touch_down) = (self.neutral + half, self.neutral - half);
        let rise = self.rise();
        [lift_off, lift_off + rise, touch_down + rise, touch_down]
    }

    /// The share of a step (0..1 since lift-off) where the carry at the step height begins and
    /// ends.
    pub fn carry_span(&self) -> (f64, f64) {
        let swing = 1.0 - self.ground_fraction;
        (swing * self.shares[0], swing * (self.shares[0] + self.shares[1]))
    }

    /// The paw position at `since_lift`, the fraction of a step since this leg last lifted
    /// (0..1), and whether the paw is meant to be on the ground then.
    pub fn at(&self, since_lift: f64) -> (Vector3<f64>, bool) {
        let u = since_lift.rem_euclid(1.0);
        let [lift_off, top_start, top_end, touch_down] = self.corners();
        let swing = 1.0 - self.ground_fraction;
        if u >= swing {
            let s = (u - swing) / self.ground_fraction;
            return (touch_down + (lift_off - touch_down) * s, true);
        }
        // Through the swing's three edges, each in its share of the time.
        let mut s = u / swing;
        for (share, (from, to)) in
            self.shares.iter().zip([(lift_off, top_start), (top_start, top_end), (top_end, touch_down)])
        {
            if s < *share {
                return (from + (to - from) * (s / share), false);
            }
            s -= share;
        }
        (touch_down, false)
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
            shares: [0.25, 0.5, 0.25],
        }
    }

    #[test]
    fn corners_form_a_parallelogram_slanted_by_tilt() {
        let r = sample();
        let (lift_off, on_ground) = r.at(0.0);
        assert!(!on_ground);
        assert!((lift_off - Vector3::new(-10.0, 12.0, -90.0)).norm() < 1e-9);
        // Top of the lift edge: up by the height, forward (the swing direction) by tilt * height.
        let (top, _) = r.at(r.carry_span().0);
        assert!((top - Vector3::new(0.0, 12.0, -70.0)).norm() < 1e-9);
        let (end_of_carry, _) = r.at(r.carry_span().1);
        assert!((end_of_carry - Vector3::new(40.0, 12.0, -70.0)).norm() < 1e-9);
        let (touch_down, on_ground) = r.at(0.4);
        assert!(on_ground);
        assert!((touch_down - Vector3::new(30.0, 12.0, -90.0)).norm() < 1e-9);
    }

    #[test]
    fn each_edge_takes_its_share_of_the_swing() {
        let r = Rhomboid { shares: [0.1, 0.7, 0.2], ..sample() };
        // The swing is 0.4 of the step: the carry from 0.04 to 0.32, at constant speed.
        let (start, end) = r.carry_span();
        assert!((start - 0.04).abs() < 1e-12 && (end - 0.32).abs() < 1e-12);
        let (a, _) = r.at(0.04 + 0.07);
        let (b, _) = r.at(0.04 + 0.14);
        assert!((b - a - Vector3::new(40.0 * 0.25, 0.0, 0.0)).norm() < 1e-9, "{:?}", b - a);
        let (lowering, _) = r.at(0.4 * 0.9);
        assert!((lowering - Vector3::new(35.0, 12.0, -80.0)).norm() < 1e-9, "{lowering:?}");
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
