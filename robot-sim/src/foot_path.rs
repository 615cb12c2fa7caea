//! Where each foot goes for a walk request: its neutral point under the parameter set, and the
//! rhomboid its paw follows, with the wheel model's ground stroke. The walking engine plays
//! these paths; the step limits check that the legs can reach them.

use crate::ers7::{Leg, RECOMMENDED_JOINT_SPEED};
use crate::kinematics;
use crate::rhomboid::Rhomboid;
use crate::wheel;
use gaitfarm_protocol::{GaitParams, WalkRequest};
use nalgebra::{Vector2, Vector3};

/// Neutral paw position of a leg: in the body frame (for the wheel model) and relative to its
/// J1 pivot (for the kinematics).
pub(crate) fn neutral(params: &GaitParams, leg: Leg) -> (Vector2<f64>, Vector3<f64>) {
    let p = params;
    let (x, y, z) = if leg.is_front() { (p.x_f, p.y_f, p.z_f) } else { (p.x_h, p.y_h, p.z_h) };
    let shoulder = leg.shoulder();
    let body = Vector2::new(shoulder[0] + x, leg.side() * y);
    let relative = Vector3::new(x, leg.side() * y - shoulder[1], z);
    (body, relative)
}

/// A leg's foot path for a request: the rhomboid whose ground stroke is the wheel model's, at
/// `lift` (0 to 1) of the step height, its swing's time shared between its edges by what each
/// needs with the joints at Sony's recommended speeds.
pub(crate) fn foot_path(params: &GaitParams, leg: Leg, request: &WalkRequest, lift: f64) -> Rhomboid {
    let (body_position, relative) = neutral(params, leg);
    let p = params;
    let front = leg.is_front();
    let ground_fraction = if front { p.gp_f } else { p.gp_h };
    let mut path = Rhomboid {
        neutral: relative,
        stroke: wheel::ground_stroke(request, body_position, ground_fraction * p.step_seconds()),
        height: lift * if front { p.h_f } else { p.h_h },
        tilt: if front { p.tilt_f } else { p.tilt_h },
        ground_fraction,
        shares: [0.25, 0.5, 0.25],
    };
    let needs = edge_needs(leg, &path);
    let total: f64 = needs.iter().sum();
    if total > 1e-12 {
        path.shares = needs.map(|need| need / total);
    }
    path
}

/// The time (s) each edge of the swing (lift, top, lowering) needs with every joint at its
/// recommended speed: the slowest joint's angle change over its speed. The top edge is measured through its
/// midpoint, since a straight paw path is not a straight path in joint angles.
fn edge_needs(leg: Leg, path: &Rhomboid) -> [f64; 3] {
    let [lift_off, top_start, top_end, touch_down] = path.corners();
    let angles = |paw| {
        let (a, _) = kinematics::inverse(leg, paw);
        [a.j1, a.j2, a.j3]
    };
    let leg_speeds = &RECOMMENDED_JOINT_SPEED[3 * leg.index()..3 * leg.index() + 3];
    let time = |points: &[Vector3<f64>]| {
        let joints: Vec<[f64; 3]> = points.iter().map(|&p| angles(p)).collect();
        (0..3)
            .map(|j| joints.windows(2).map(|w| (w[1][j] - w[0][j]).abs()).sum::<f64>() / leg_speeds[j])
            .fold(0.0, f64::max)
    };
    [
        time(&[lift_off, top_start]),
        time(&[top_start, (top_start + top_end) * 0.5, top_end]),
        time(&[top_end, touch_down]),
    ]
}
