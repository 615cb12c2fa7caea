//! Walk requests as the paper's figure 5 describes them: walk direction alpha, turn-walk ratio
//! delta and overall speed r, and the 127 boundary points of odometry calibration.
//!
//! Normalisation: forward and sideways speeds are divided by `linear_mm_s`, turning speed by
//! `turn_rad_s` (the [`Normalisation`]), giving a point (f, s, t). Then
//!
//! - r = sqrt(f^2 + s^2 + t^2), the overall speed (1 at the normalising speeds);
//! - alpha = atan2(s, f), the walk direction (0 forward, +pi/2 left, +-pi backward);
//! - delta = asin(t / r), the declination: 0 walks without turning, +-pi/2 turns on the spot
//!   (counter-clockwise positive), in between the turn-walk ratio tan(delta) = t / sqrt(f^2 + s^2).
//!
//! and back: f = r cos(delta) cos(alpha), s = r cos(delta) sin(alpha), t = r sin(delta).
//! Standing (r = 0) has alpha = delta = 0.
//!
//! The boundary points: standing; turning only, both ways at three speeds (6); and 8 walk
//! directions (every 45 degrees) x 5 declinations (-60, -30, 0, 30, 60 degrees) x 3 speeds
//! (small, medium, max) (120): 127 in all.

use crate::walk::WalkRequest;
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, FRAC_PI_6};

/// The speeds that count as 1 in a normalised request.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Normalisation {
    pub linear_mm_s: f64,
    pub turn_rad_s: f64,
}

impl Default for Normalisation {
    /// About the ERS-7's fastest omnidirectional walk and turn.
    fn default() -> Self {
        Self { linear_mm_s: 400.0, turn_rad_s: 3.0 }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PolarRequest {
    /// Walk direction, radians in (-pi, pi].
    pub alpha_rad: f64,
    /// Declination, radians in [-pi/2, pi/2]: the normalised turn-walk ratio.
    pub delta_rad: f64,
    /// Overall speed, normalised.
    pub r: f64,
}

impl PolarRequest {
    pub fn from_request(request: &WalkRequest, n: &Normalisation) -> Self {
        let f = request.forward_mm_s / n.linear_mm_s;
        let s = request.left_mm_s / n.linear_mm_s;
        let t = request.turn_rad_s / n.turn_rad_s;
        let walk = f.hypot(s);
        let r = walk.hypot(t);
        if r == 0.0 {
            return Self { alpha_rad: 0.0, delta_rad: 0.0, r: 0.0 };
        }
        let alpha_rad = if walk == 0.0 { 0.0 } else { s.atan2(f) };
        Self { alpha_rad, delta_rad: t.atan2(walk), r }
    }

    pub fn to_request(&self, n: &Normalisation) -> WalkRequest {
        let (sd, cd) = self.delta_rad.sin_cos();
        let (sa, ca) = self.alpha_rad.sin_cos();
        WalkRequest {
            forward_mm_s: self.r * cd * ca * n.linear_mm_s,
            left_mm_s: self.r * cd * sa * n.linear_mm_s,
            turn_rad_s: self.r * sd * n.turn_rad_s,
        }
    }
}

/// The eight walk directions of the boundary points, radians.
pub const DIRECTIONS: [f64; 8] =
    [0.0, FRAC_PI_4, 2.0 * FRAC_PI_4, 3.0 * FRAC_PI_4, 4.0 * FRAC_PI_4, -3.0 * FRAC_PI_4, -2.0 * FRAC_PI_4, -FRAC_PI_4];

/// The five declinations of the walking boundary points, radians; turning only is +-pi/2.
pub const DECLINATIONS: [f64; 5] = [-2.0 * FRAC_PI_6, -FRAC_PI_6, 0.0, FRAC_PI_6, 2.0 * FRAC_PI_6];

/// The three speed boundaries of each direction and declination.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Level {
    Small,
    Medium,
    Max,
}

pub const LEVELS: [Level; 3] = [Level::Small, Level::Medium, Level::Max];

/// Which way a boundary point moves, apart from its speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Heading {
    /// Walking in `DIRECTIONS[direction]`, turning at `DECLINATIONS[declination]`.
    Walk { direction: u8, declination: u8 },
    /// Turning on the spot, counter-clockwise when `left`.
    Turn { left: bool },
}

impl Heading {
    /// (alpha, delta) of this heading.
    pub fn angles(&self) -> (f64, f64) {
        match *self {
            Heading::Walk { direction, declination } => {
                (DIRECTIONS[direction as usize % 8], DECLINATIONS[declination as usize % 5])
            }
            Heading::Turn { left } => (0.0, if left { FRAC_PI_2 } else { -FRAC_PI_2 }),
        }
    }
}

/// One of the 127 points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BoundaryPoint {
    Stand,
    Moving { heading: Heading, level: Level },
}

/// Every heading: the 40 walking ones, then the two turning ones.
pub fn headings() -> Vec<Heading> {
    let mut all = Vec::with_capacity(42);
    for direction in 0..8 {
        for declination in 0..5 {
            all.push(Heading::Walk { direction, declination });
        }
    }
    all.extend([Heading::Turn { left: true }, Heading::Turn { left: false }]);
    all
}

/// The 127 boundary points: standing first, then each heading's three levels.
pub fn boundary_points() -> Vec<BoundaryPoint> {
    let mut points = vec![BoundaryPoint::Stand];
    for heading in headings() {
        points.extend(LEVELS.map(|level| BoundaryPoint::Moving { heading, level }));
    }
    points
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn there_are_127_distinct_boundary_points() {
        let points = boundary_points();
        assert_eq!(points.len(), 127);
        let distinct: std::collections::BTreeSet<_> = points.iter().collect();
        assert_eq!(distinct.len(), 127);
        let turning =
            points.iter().filter(|p| matches!(p, BoundaryPoint::Moving { heading: Heading::Turn { .. }, .. }));
        assert_eq!(turning.count(), 6);
    }

    #[test]
    fn the_named_directions_convert_as_documented() {
        let n = Normalisation::default();
        let left = PolarRequest { alpha_rad: FRAC_PI_2, delta_rad: 0.0, r: 0.5 }.to_request(&n);
        assert!((left.left_mm_s - 200.0).abs() < 1e-9 && left.forward_mm_s.abs() < 1e-9);
        let spin = PolarRequest::from_request(&WalkRequest { forward_mm_s: 0.0, left_mm_s: 0.0, turn_rad_s: -1.5 }, &n);
        assert!((spin.delta_rad + FRAC_PI_2).abs() < 1e-12 && (spin.r - 0.5).abs() < 1e-12);
        assert_eq!(PolarRequest::from_request(&WalkRequest::STAND, &n).r, 0.0);
    }

    proptest! {
        #[test]
        fn conversions_round_trip(f in -800.0..800.0f64, s in -800.0..800.0f64, t in -6.0..6.0f64) {
            let n = Normalisation::default();
            let request = WalkRequest { forward_mm_s: f, left_mm_s: s, turn_rad_s: t };
            let polar = PolarRequest::from_request(&request, &n);
            prop_assert!(polar.delta_rad.abs() <= FRAC_PI_2 + 1e-12);
            let back = polar.to_request(&n);
            prop_assert!((back.forward_mm_s - f).abs() < 1e-6);
            prop_assert!((back.left_mm_s - s).abs() < 1e-6);
            prop_assert!((back.turn_rad_s - t).abs() < 1e-9);
        }
    }
}
