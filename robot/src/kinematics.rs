//! Leg kinematics: paw-centre position relative to the leg's J1 pivot (body frame, mm) from and
//! to the three joint angles.
//!
//! Convention: J1 turns about the body's -y axis (positive swings the paw forward), J2 about the
//! leg's outward x axis (positive spreads the paw away from the body), J3 about -y times the
//! knee sign (positive bends the knee). With all angles zero the leg hangs straight down.

use crate::ers7::{J1_LIMITS, J2_LIMITS, J3_LIMITS, Leg, UPPER_LEG};
use nalgebra::Vector3;

/// The least knee bend (rad) the inverse kinematics uses.
pub const MIN_KNEE_BEND: f64 = 0.1;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegAngles {
    pub j1: f64,
    pub j2: f64,
    pub j3: f64,
}

/// What the inverse kinematics had to do to a target.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IkOutcome {
    Exact,
    /// The target was out of reach (too far or too close) and was moved to the nearest
    /// reachable distance.
    ClampedReach,
    /// A joint angle fell outside its limits and was clamped.
    ClampedLimits,
}

/// Paw centre relative to J1 for the given angles.
pub fn forward(leg: Leg, angles: LegAngles) -> Vector3<f64> {
    let (l1, l2, s) = (UPPER_LEG, leg.lower_leg(), leg.knee_sign());
    // In the leg plane (after J2), before J1.
    let vx = s * l2 * angles.j3.sin();
    let vz = -l1 - l2 * angles.j3.cos();
    // J2 spreads outward; mirrored for the right legs.
    let y = -vz * angles.j2.sin() * leg.side();
    let w = vz * angles.j2.cos();
    // J1 rotates (vx, w) in the x-z plane; positive moves the paw forward.
    let (s1, c1) = angles.j1.sin_cos();
    Vector3::new(vx * c1 - w * s1, y, vx * s1 + w * c1)
}

/// Joint angles that put the paw centre at `target` (relative to J1), and what had to give.
pub fn inverse(leg: Leg, target: Vector3<f64>) -> (LegAngles, IkOutcome) {
    let (l1, l2, s) = (UPPER_LEG, leg.lower_leg(), leg.knee_sign());
    let mut outcome = IkOutcome::Exact;
    let mut p = target;
    if !p.iter().all(|v| v.is_finite()) {
        p = Vector3::new(0.0, 0.0, -(l1 + l2) * 0.7);
        outcome = IkOutcome::ClampedReach;
    }
    // Reachable distances: from fully bent (J3 at its upper limit) to nearly straight (a
    // straight knee is singular: the paw could not be moved along the leg).
    let reach = |knee: f64| (l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * knee.cos()).sqrt();
    let (min_reach, max_reach) = (reach(J3_LIMITS.1), reach(MIN_KNEE_BEND));
    let distance = p.norm();
    if distance > max_reach || distance < min_reach {
        let wanted = distance.clamp(min_reach, max_reach);
        p = if distance > 1e-9 { p * (wanted / distance) } else { Vector3::new(0.0, 0.0, -wanted) };
        outcome = IkOutcome::ClampedReach;
    }
    let distance2 = p.norm_squared();
    let cos_knee = ((distance2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)).clamp(-1.0, 1.0);
    let j3 = cos_knee.acos();
    let vx = s * l2 * j3.sin();
    let vz = -l1 - l2 * j3.cos();
    let lateral = p.y * leg.side();
    let j2 = (lateral / -vz).clamp(-1.0, 1.0).asin();
    let w = -(vz * vz - lateral * lateral).max(0.0).sqrt();
    let j1 = p.z.atan2(p.x) - w.atan2(vx);
    let j1 = wrap_angle(j1);
    let clamped = LegAngles {
        j1: j1.clamp(J1_LIMITS.0, J1_LIMITS.1),
        j2: j2.clamp(J2_LIMITS.0, J2_LIMITS.1),
        j3: j3.clamp(J3_LIMITS.0, J3_LIMITS.1),
    };
    if outcome == IkOutcome::Exact && (clamped.j1 != j1 || clamped.j2 != j2 || clamped.j3 != j3) {
        outcome = IkOutcome::ClampedLimits;
    }
    (clamped, outcome)
}

/// The camera's pose in the body frame (mm) for the given neck tilt and head pan: the head's
/// chain from the neck base through the tilt joint (about -y), the 80 mm neck, the pan joint
/// (about the neck's z) to the camera. A real ERS-7 knows these from its joint angles.
pub fn camera_in_body(tilt: f64, pan: f64) -> nalgebra::Isometry3<f64> {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    let base = crate::ers7::NECK_BASE;
    let offset = crate::ers7::CAMERA_OFFSET;
    Isometry3::from_parts(
        Translation3::new(base[0], base[1], base[2]),
        UnitQuaternion::from_axis_angle(&-Vector3::y_axis(), tilt),
    ) * Isometry3::from_parts(
        Translation3::new(0.0, 0.0, crate::ers7::NECK_LENGTH),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), pan),
    ) * Translation3::new(offset[0], offset[1], offset[2])
}

fn wrap_angle(a: f64) -> f64 {
    let wrapped = gaitfarm_protocol::sensors::wrap_angle(a);
    if wrapped.is_finite() { wrapped } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn legs() -> impl Strategy<Value = Leg> {
        prop_oneof![Just(Leg::FrontLeft), Just(Leg::FrontRight), Just(Leg::HindLeft), Just(Leg::HindRight)]
    }

    proptest! {
        // Over the reachable workspace (every in-limit pose with a bent knee, which is the branch
        // the IK picks), IK followed by FK lands within 0.1 mm of the target.
        #[test]
        fn inverse_then_forward_returns_the_target(
            leg in legs(),
            j1 in J1_LIMITS.0..J1_LIMITS.1,
            j2 in J2_LIMITS.0..J2_LIMITS.1,
            j3 in MIN_KNEE_BEND..J3_LIMITS.1,
        ) {
            let target = forward(leg, LegAngles { j1, j2, j3 });
            let (angles, outcome) = inverse(leg, target);
            let reached = forward(leg, angles);
            prop_assert!((reached - target).norm() < 0.1, "{leg:?}: {target:?} -> {reached:?}");
            prop_assert_eq!(outcome, IkOutcome::Exact);
        }
    }

    #[test]
    fn straight_leg_hangs_down_and_joints_move_the_documented_way() {
        let zero = LegAngles { j1: 0.0, j2: 0.0, j3: 0.0 };
        let p = forward(Leg::FrontLeft, zero);
        assert!((p - Vector3::new(0.0, 0.0, -(UPPER_LEG + Leg::FrontLeft.lower_leg()))).norm() < 1e-9);
        let forward_swing = forward(Leg::HindRight, LegAngles { j1: 0.3, ..zero });
        assert!(forward_swing.x > 0.0);
        let spread_left = forward(Leg::FrontLeft, LegAngles { j2: 0.3, ..zero });
        let spread_right = forward(Leg::FrontRight, LegAngles { j2: 0.3, ..zero });
        assert!(spread_left.y > 0.0 && spread_right.y < 0.0);
    }

    #[test]
    fn out_of_reach_is_clamped_and_counted() {
        let (angles, outcome) = inverse(Leg::FrontLeft, Vector3::new(0.0, 0.0, -500.0));
        assert_eq!(outcome, IkOutcome::ClampedReach);
        assert!(forward(Leg::FrontLeft, angles).z > -(UPPER_LEG + Leg::FrontLeft.lower_leg()));
        assert!((angles.j3 - MIN_KNEE_BEND).abs() < 1e-9);
        let (_, outcome) = inverse(Leg::FrontLeft, Vector3::new(f64::NAN, 0.0, -100.0));
        assert_eq!(outcome, IkOutcome::ClampedReach);
        // Reachable, but only by spreading the leg inward past J2's -10 degree limit.
        let (_, outcome) = inverse(Leg::FrontLeft, Vector3::new(0.0, -60.0, -100.0));
        assert_eq!(outcome, IkOutcome::ClampedLimits);
    }
}
