//! What a parameter set can step: the largest part of a request whose foot paths the ERS-7's
//! legs can follow. Two things bound it. The ground stroke: no longer than [`MAX_STROKE_MM`],
//! within the legs' reach. And the joints' speed: the swing's three edges, each at its joints'
//! top speed, must fit into [`SPEED_SHARE`] of the swing's time, and along the stance no joint
//! may have to turn faster than that share of its top speed, or the foot would land late and
//! the step go astray.
//!
//! When a request is too much, its translation gives way and its turn is kept, so that the
//! robot holds its heading at the cost of pace; a turn too fast on its own is scaled with the
//! rest.

use crate::ers7::{Leg, MAX_JOINT_SPEED};
use crate::gait::foot_path_and_swing_need;
use crate::kinematics;
use gaitfarm_protocol::{GaitParams, WalkRequest};

/// The longest ground stroke (mm) the legs can make.
pub const MAX_STROKE_MM: f64 = 110.0;
/// Share of a joint's top speed a planned foot path may use: the rest is the servo's lag.
pub const SPEED_SHARE: f64 = 0.9;
/// Points along the stance at which the joint angles are checked.
const PATH_POINTS: usize = 4;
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

/// Whether every leg's stroke is within reach and its joints can follow its foot path.
pub fn fits(params: &GaitParams, request: &WalkRequest) -> bool {
    Leg::ALL.iter().all(|&leg| leg_fits(params, leg, request))
}

fn leg_fits(params: &GaitParams, leg: Leg, request: &WalkRequest) -> bool {
    let (path, swing_need) = foot_path_and_swing_need(params, leg, request, 1.0);
    if path.stroke.norm() > MAX_STROKE_MM {
        return false;
    }
    let step_s = params.step_seconds();
    // The swing, its edges each in the share of the time it needs.
    if swing_need > SPEED_SHARE * (1.0 - path.ground_fraction) * step_s {
        return false;
    }
    // The stance: from touch-down back to lift-off along the ground.
    let [lift_off, .., touch_down] = path.corners();
    let angles = |paw| {
        let (a, _) = kinematics::inverse(leg, paw);
        [a.j1, a.j2, a.j3]
    };
    let joints: [[f64; 3]; PATH_POINTS + 1] =
        std::array::from_fn(|k| angles(touch_down + (lift_off - touch_down) * (k as f64 / PATH_POINTS as f64)));
    let seconds = path.ground_fraction * step_s / PATH_POINTS as f64;
    let speeds = &MAX_JOINT_SPEED[3 * leg.index()..3 * leg.index() + 3];
    joints.windows(2).all(|w| (0..3).all(|j| (w[1][j] - w[0][j]).abs() <= SPEED_SHARE * speeds[j] * seconds))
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
    fn a_request_beyond_the_joints_keeps_its_direction_and_its_turn() {
        let request = WalkRequest { forward_mm_s: 800.0, left_mm_s: 200.0, turn_rad_s: 0.3 };
        let limited = steppable(&known_gait(), request);
        assert!(limited.forward_mm_s < 800.0 && limited.forward_mm_s > 100.0, "{limited:?}");
        assert!((limited.left_mm_s / limited.forward_mm_s - 0.25).abs() < 1e-9);
        assert_eq!(limited.turn_rad_s, 0.3);
        assert!(fits(&known_gait(), &limited));
        // A little more would not fit.
        let more =
            WalkRequest { forward_mm_s: limited.forward_mm_s * 1.01, left_mm_s: limited.left_mm_s * 1.01, ..limited };
        assert!(!fits(&known_gait(), &more));
    }

    #[test]
    fn a_longer_swing_steps_faster() {
        // The same stroke in a longer carry needs slower joints: less ground time, more speed.
        let known = known_gait();
        let shorter_stance = GaitParams { gp_f: known.gp_f - 0.1, gp_h: known.gp_h - 0.1, ..known };
        let fast = WalkRequest { forward_mm_s: 800.0, ..WalkRequest::STAND };
        let top = |p: &GaitParams| steppable(p, fast).forward_mm_s;
        assert!(top(&shorter_stance) > 1.2 * top(&known), "{} vs {}", top(&shorter_stance), top(&known));
    }

    #[test]
    fn a_turn_too_fast_on_its_own_is_scaled_with_the_rest() {
        let spin = WalkRequest { forward_mm_s: 100.0, left_mm_s: 0.0, turn_rad_s: 6.0 };
        let limited = steppable(&known_gait(), spin);
        assert!(limited.turn_rad_s < 6.0);
        assert!((limited.forward_mm_s / limited.turn_rad_s - 100.0 / 6.0).abs() < 1e-9);
    }
}
