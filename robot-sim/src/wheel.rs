//! The wheel model (the paper's section 2.1, after Hengst et al.): a walk request is a rotation
//! about a common centre; every foot steps tangentially to its circle around that centre, with
//! the speed a wheel would have there.

use gaitfarm_protocol::WalkRequest;
use nalgebra::Vector2;

/// Turning slower than this (rad/s) is treated as straight walking: the centre is at infinity.
const STRAIGHT_TURN: f64 = 1e-9;

/// The common centre of rotation in the body frame (mm), or `None` for a pure translation.
pub fn centre_of_rotation(request: &WalkRequest) -> Option<Vector2<f64>> {
    let w = request.turn_rad_s;
    (w.abs() > STRAIGHT_TURN).then(|| Vector2::new(-request.left_mm_s / w, request.forward_mm_s / w))
}

/// The velocity (mm/s, body frame) the body has at the point `at` when it moves as requested:
/// the wheel's velocity there. For a turn it is `w x (at - centre)`, tangential to the circle
/// through `at` around the centre and proportional to its radius.
pub fn wheel_velocity(request: &WalkRequest, at: Vector2<f64>) -> Vector2<f64> {
    match centre_of_rotation(request) {
        Some(centre) => {
            let radius = at - centre;
            request.turn_rad_s * Vector2::new(-radius.y, radius.x)
        }
        None => Vector2::new(request.forward_mm_s, request.left_mm_s),
    }
}

/// The ground stroke of a foot whose neutral position is `at`: how far the paw moves relative
/// to the body while it stands on the ground for `stance_s` seconds. It moves against the
/// wheel, so that the body moves with it.
pub fn ground_stroke(request: &WalkRequest, at: Vector2<f64>, stance_s: f64) -> Vector2<f64> {
    -wheel_velocity(request, at) * stance_s
}

#[cfg(test)]
mod tests {
    use super::*;

    const FEET: [[f64; 2]; 4] = [[70.0, 75.0], [70.0, -75.0], [-70.0, 80.0], [-70.0, -80.0]];

    #[test]
    fn pure_turn_strokes_are_perpendicular_to_the_radius_and_proportional_to_it() {
        let turn = WalkRequest { turn_rad_s: 1.2, ..WalkRequest::STAND };
        let centre = centre_of_rotation(&turn).unwrap();
        assert!(centre.norm() < 1e-9, "a pure turn rotates about the body centre");
        for foot in FEET.map(|f| Vector2::new(f[0], f[1])) {
            let stroke = ground_stroke(&turn, foot, 0.2);
            let radius = foot - centre;
            assert!(stroke.dot(&radius).abs() < 1e-9 * radius.norm() * stroke.norm());
            assert!((stroke.norm() / radius.norm() - 1.2 * 0.2).abs() < 1e-12);
        }
    }

    #[test]
    fn pure_translation_strokes_are_equal_and_parallel() {
        let walk = WalkRequest { forward_mm_s: 150.0, left_mm_s: -60.0, turn_rad_s: 0.0 };
        let strokes: Vec<_> = FEET.iter().map(|f| ground_stroke(&walk, Vector2::new(f[0], f[1]), 0.2)).collect();
        for stroke in &strokes {
            assert!((stroke - strokes[0]).norm() < 1e-12);
        }
        assert!((strokes[0] - Vector2::new(-30.0, 12.0)).norm() < 1e-12);
    }

    #[test]
    fn walking_and_turning_circles_a_centre_to_the_side() {
        // Forward while turning left: the centre lies to the left, at v / w.
        let arc = WalkRequest { forward_mm_s: 200.0, left_mm_s: 0.0, turn_rad_s: 0.5 };
        let centre = centre_of_rotation(&arc).unwrap();
        assert!((centre - Vector2::new(0.0, 400.0)).norm() < 1e-9);
        // The outer (right) feet move faster than the inner ones, like the wheels of a car.
        let inner = wheel_velocity(&arc, Vector2::new(0.0, 75.0)).norm();
        let outer = wheel_velocity(&arc, Vector2::new(0.0, -75.0)).norm();
        assert!(outer > inner);
        assert!((wheel_velocity(&arc, Vector2::zeros()) - Vector2::new(200.0, 0.0)).norm() < 1e-9);
    }
}
