//! What a parameter set can step: the largest part of a request whose foot paths lie within the
//! legs' reach. Every corner of every leg's rhomboid must be a place the leg can put its paw,
//! with its joints inside their limits.
//!
//! How fast the joints would have to turn is not checked, as the paper's engine does not: a
//! servo asked for more than it can give lags behind (`actuators`), and the step comes out
//! shorter, lower or late, as it does on the robot. The fitness scores what follows.
//!
//! When a request is too much, its translation gives way and its turn is kept, so that the
//! robot holds its heading at the cost of pace; a turn too far on its own is scaled with the
//! rest.

use crate::ers7::Leg;
use crate::foot_path::foot_path;
use crate::kinematics::{self, IkOutcome};
use gaitfarm_protocol::{GaitParams, WalkRequest};

/// Halvings of the search for the largest steppable share of a request.
const SEARCH_STEPS: usize = 12;

/// `request` limited to what `params` can step.
pub fn steppable(params: &GaitParams, request: WalkRequest) -> WalkRequest {
    if fits(params, &request) {
        return request;
    }
    let turn_only = WalkRequest { forward_mm_s: 0.0, left_mm_s: 0.0, turn_rad_s: request.turn_rad_s };
    let keep_turn = fits(params, &turn_only);
    let scaled = |share: f64| WalkRequest {
        forward_mm_s: request.forward_mm_s * share,
        left_mm_s: request.left_mm_s * share,
        turn_rad_s: if keep_turn { request.turn_rad_s } else { request.turn_rad_s * share },
    };
    let (mut low, mut high) = (0.0, 1.0);
    for _ in 0..SEARCH_STEPS {
        let middle = 0.5 * (low + high);
        if fits(params, &scaled(middle)) {
            low = middle;
        } else {
            high = middle;
        }
    }
    scaled(low)
}

/// Whether every leg can reach every corner of its foot path.
pub fn fits(params: &GaitParams, request: &WalkRequest) -> bool {
    Leg::ALL.iter().all(|&leg| {
        foot_path(params, leg, request, 1.0)
            .corners()
            .iter()
            .all(|&corner| kinematics::inverse(leg, corner).1 == IkOutcome::Exact)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use gaitfarm_protocol::known_gait::known_gait;

    #[test]
    fn a_modest_request_passes_unchanged() {
        let request = WalkRequest { forward_mm_s: 60.0, left_mm_s: 10.0, turn_rad_s: 0.1 };
        assert_eq!(steppable(&known_gait(), request), request);
    }

    #[test]
    fn a_request_beyond_the_reach_keeps_its_direction_and_its_turn() {
        let request = WalkRequest { forward_mm_s: 3000.0, left_mm_s: 750.0, turn_rad_s: 0.3 };
        let limited = steppable(&known_gait(), request);
        assert!(limited.forward_mm_s < 3000.0 && limited.forward_mm_s > 100.0, "{limited:?}");
        assert!((limited.left_mm_s / limited.forward_mm_s - 0.25).abs() < 1e-9);
        assert_eq!(limited.turn_rad_s, 0.3);
        assert!(fits(&known_gait(), &limited));
        // A little more would not fit.
        let more =
            WalkRequest { forward_mm_s: limited.forward_mm_s * 1.01, left_mm_s: limited.left_mm_s * 1.01, ..limited };
        assert!(!fits(&known_gait(), &more));
    }

    #[test]
    fn the_joints_speed_does_not_limit_the_request() {
        // A step period of 80 ms asks the joints for several times what they can do; the reach
        // alone decides, so a short step plans the same stroke per step as a long one.
        let quick = GaitParams { step_frames: 10.0, ..known_gait() };
        let fast = WalkRequest { forward_mm_s: 3000.0, ..WalkRequest::STAND };
        let stroke = |p: &GaitParams| steppable(p, fast).forward_mm_s * p.step_seconds();
        assert!((stroke(&quick) / stroke(&known_gait()) - 1.0).abs() < 0.01);
    }

    #[test]
    fn a_turn_too_far_on_its_own_is_scaled_with_the_rest() {
        let spin = WalkRequest { forward_mm_s: 100.0, left_mm_s: 0.0, turn_rad_s: 30.0 };
        let limited = steppable(&known_gait(), spin);
        assert!(limited.turn_rad_s < 30.0);
        assert!((limited.forward_mm_s / limited.turn_rad_s - 100.0 / 30.0).abs() < 1e-9);
    }
}
