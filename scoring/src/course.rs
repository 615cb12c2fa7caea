//! The evaluation course (the paper's section 2.3 and figure 3): two paths fixed relative to the
//! pattern, each with the orientation the robot should have at every point of it, raced
//! against the clock.
//!
//! A part is a race: the robot starts at the path's start and is steered along it toward a
//! target that stays ahead of its own progress (see `controller`), so a faster gait covers more
//! of the path; the part ends when the robot reaches the path's end, or at its time limit (the
//! paper's 10 s). Its speed is the progress along the path per second of the part.
//!
//! The default: a forward part that walks diagonally toward the pattern, from 2.45 m to 0.95 m
//! away and from 350 mm right of its centre to 350 mm left, along a gentle arch, while the
//! orientation it asks for swings between -0.45 and +0.45 rad one and a half times, so that the
//! robot must strafe and turn to follow it; then a backward part straight back to 2.45 m with
//! the robot facing the pattern all along. The paths' curves are gentle (radius above 2 m), so
//! a target half a metre ahead does not cut them; the whole course stays 0.8 to 2.3 m from the
//! wall (camera to wall), where localization works from every point of it.

use gaitfarm_protocol::sensors::{Pose2, wrap_angle};
use serde::{Deserialize, Serialize};

/// A waypoint: where the path goes, and which way the robot should face there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Keyframe {
    pub x_mm: f64,
    pub y_mm: f64,
    pub theta_rad: f64,
}

/// A part of the course: waypoints joined by straight segments, the orientation interpolated
/// along them, and the part's time limit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Part {
    pub keyframes: Vec<Keyframe>,
    pub time_limit_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Course {
    pub forward: Part,
    pub backward: Part,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CourseError {
    #[error("the {part} part needs at least two keyframes")]
    TooShort { part: &'static str },
    #[error("the {part} part's keyframe {index} is not finite or does not move on from the one before")]
    BadKeyframe { part: &'static str, index: usize },
    #[error("the {part} part's time_limit_s = {value} must be positive and at most 600")]
    BadTimeLimit { part: &'static str, value: f64 },
    #[error("the backward part must start where the forward part ends")]
    Disjoint,
}

/// The robot has finished a part when its progress is this close to the path's end (mm).
pub const FINISH_TOLERANCE_MM: f64 = 5.0;

impl Part {
    pub fn start(&self) -> Pose2 {
        self.point_at(0.0)
    }

    /// The path's length (mm).
    pub fn length_mm(&self) -> f64 {
        self.keyframes.windows(2).map(|w| (w[1].x_mm - w[0].x_mm).hypot(w[1].y_mm - w[0].y_mm)).sum()
    }

    /// The point `along_mm` along the path, facing the way the course asks there. Beyond the
    /// end the path goes on straight along its last segment, facing as at the end, so that a
    /// target ahead of a robot near the finish still lies ahead of it.
    pub fn point_at(&self, along_mm: f64) -> Pose2 {
        let k = &self.keyframes;
        let mut walked = 0.0;
        for (i, w) in k.windows(2).enumerate() {
            let (a, b) = (w[0], w[1]);
            let length = (b.x_mm - a.x_mm).hypot(b.y_mm - a.y_mm);
            let last = i + 2 == k.len();
            if along_mm <= walked + length || last {
                let s = ((along_mm - walked) / length).max(0.0);
                let turn = if s <= 1.0 { s } else { 1.0 };
                return Pose2 {
                    x_mm: a.x_mm + (b.x_mm - a.x_mm) * s,
                    y_mm: a.y_mm + (b.y_mm - a.y_mm) * s,
                    theta_rad: a.theta_rad + wrap_angle(b.theta_rad - a.theta_rad) * turn,
                };
            }
            walked += length;
        }
        Pose2 { x_mm: k[0].x_mm, y_mm: k[0].y_mm, theta_rad: k[0].theta_rad }
    }

    /// The closest point of the path to (x, y): distance along the path (mm) and distance from it.
    pub fn project(&self, x: f64, y: f64) -> (f64, f64) {
        let mut along = 0.0;
        let mut best = (0.0, f64::INFINITY);
        for w in self.keyframes.windows(2) {
            let (ax, ay, bx, by) = (w[0].x_mm, w[0].y_mm, w[1].x_mm, w[1].y_mm);
            let (dx, dy) = (bx - ax, by - ay);
            let length = dx.hypot(dy);
            let s =
                if length > 1e-9 { (((x - ax) * dx + (y - ay) * dy) / (length * length)).clamp(0.0, 1.0) } else { 0.0 };
            let (px, py) = (ax + dx * s, ay + dy * s);
            let distance = (x - px).hypot(y - py);
            if distance < best.1 {
                best = (along + s * length, distance);
            }
            along += length;
        }
        best
    }

    fn validate(&self, part: &'static str) -> Result<(), CourseError> {
        if self.keyframes.len() < 2 {
            return Err(CourseError::TooShort { part });
        }
        for (index, f) in self.keyframes.iter().enumerate() {
            let finite = f.x_mm.is_finite() && f.y_mm.is_finite() && f.theta_rad.is_finite();
            let moves = index == 0 || {
                let before = self.keyframes[index - 1];
                (f.x_mm - before.x_mm).hypot(f.y_mm - before.y_mm) > 1e-6
            };
            if !finite || !moves {
                return Err(CourseError::BadKeyframe { part, index });
            }
        }
        let limit = self.time_limit_s;
        if !(limit.is_finite() && limit > 0.0 && limit <= 600.0) {
            return Err(CourseError::BadTimeLimit { part, value: limit });
        }
        Ok(())
    }
}

impl Course {
    pub fn validate(&self) -> Result<(), CourseError> {
        self.forward.validate("forward")?;
        self.backward.validate("backward")?;
        let (end, start) = (self.forward.keyframes[self.forward.keyframes.len() - 1], self.backward.keyframes[0]);
        if (end.x_mm - start.x_mm).hypot(end.y_mm - start.y_mm) > 1.0 {
            return Err(CourseError::Disjoint);
        }
        Ok(())
    }

    pub fn start(&self) -> Pose2 {
        self.forward.start()
    }

    /// The default course described at the top of this module.
    pub fn paper() -> Self {
        let (start, end) = ((-2450.0, -350.0), (-950.0, 350.0));
        let steps = 24;
        let forward = (0..=steps)
            .map(|i| {
                let s = i as f64 / steps as f64;
                let along = (start.0 + (end.0 - start.0) * s, start.1 + (end.1 - start.1) * s);
                // The arch: up to 100 mm to the left of the straight line.
                let bend = 100.0 * (std::f64::consts::PI * s).sin();
                let (ux, uy) = (-(end.1 - start.1), end.0 - start.0);
                let norm = ux.hypot(uy);
                Keyframe {
                    x_mm: along.0 + bend * ux / norm,
                    y_mm: along.1 + bend * uy / norm,
                    theta_rad: 0.45 * (std::f64::consts::TAU * 1.5 * s).sin(),
                }
            })
            .collect();
        let backward = vec![
            Keyframe { x_mm: end.0, y_mm: end.1, theta_rad: 0.0 },
            Keyframe { x_mm: -2450.0, y_mm: 100.0, theta_rad: 0.0 },
        ];
        Self {
            forward: Part { keyframes: forward, time_limit_s: 10.0 },
            backward: Part { keyframes: backward, time_limit_s: 10.0 },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_course_is_valid_and_joined() {
        let course = Course::paper();
        course.validate().unwrap();
        assert_eq!(course.forward.time_limit_s, 10.0);
        assert_eq!(course.backward.time_limit_s, 10.0);
        let end = course.forward.point_at(course.forward.length_mm());
        let start = course.backward.start();
        assert!((end.x_mm - start.x_mm).abs() < 1e-9 && (end.y_mm - start.y_mm).abs() < 1e-9);
        // Longer than any ERS-7 walks in the time limit at the course's mix of directions
        // would make the finish rare; shorter than the known gait's 10 s would make it common.
        assert!((1500.0..2000.0).contains(&course.forward.length_mm()), "{}", course.forward.length_mm());
        // The forward part turns; the backward part does not.
        let length = course.forward.length_mm();
        let headings: Vec<f64> =
            (0..100).map(|i| course.forward.point_at(length * i as f64 / 100.0).theta_rad).collect();
        assert!(headings.iter().cloned().fold(f64::MIN, f64::max) > 0.4);
        assert!(headings.iter().cloned().fold(f64::MAX, f64::min) < -0.4);
        assert!((0..100).all(|i| course.backward.point_at(i as f64 * 15.0).theta_rad == 0.0));
    }

    #[test]
    fn points_along_the_path_and_beyond_its_end() {
        let part = Part {
            keyframes: vec![
                Keyframe { x_mm: 0.0, y_mm: 0.0, theta_rad: 0.0 },
                Keyframe { x_mm: 100.0, y_mm: 0.0, theta_rad: 0.2 },
                Keyframe { x_mm: 100.0, y_mm: 100.0, theta_rad: 0.4 },
            ],
            time_limit_s: 10.0,
        };
        assert_eq!(part.length_mm(), 200.0);
        let (along, off) = part.project(50.0, 10.0);
        assert!((along - 50.0).abs() < 1e-9 && (off - 10.0).abs() < 1e-9);
        let (along, off) = part.project(120.0, 60.0);
        assert!((along - 160.0).abs() < 1e-9 && (off - 20.0).abs() < 1e-9);
        let middle = part.point_at(150.0);
        assert!((middle.y_mm - 50.0).abs() < 1e-9 && (middle.theta_rad - 0.3).abs() < 1e-12);
        let beyond = part.point_at(260.0);
        assert!((beyond.x_mm - 100.0).abs() < 1e-9 && (beyond.y_mm - 160.0).abs() < 1e-9);
        assert!((beyond.theta_rad - 0.4).abs() < 1e-12);
        assert_eq!(part.point_at(-5.0), Pose2 { x_mm: 0.0, y_mm: 0.0, theta_rad: 0.0 });
    }

    #[test]
    fn broken_courses_are_refused() {
        let mut course = Course::paper();
        course.backward.keyframes[0].x_mm += 50.0;
        assert_eq!(course.validate(), Err(CourseError::Disjoint));
        let mut course = Course::paper();
        course.forward.keyframes[3].y_mm = f64::NAN;
        assert!(matches!(course.validate(), Err(CourseError::BadKeyframe { index: 3, .. })));
        let mut course = Course::paper();
        course.backward.time_limit_s = 0.0;
        assert!(matches!(course.validate(), Err(CourseError::BadTimeLimit { part: "backward", .. })));
        // A course file of the time-keyed format names the field it no longer knows.
        let old = r#"{"x_mm": 0.0, "y_mm": 0.0, "theta_rad": 0.0, "t_s": 1.0}"#;
        assert!(serde_json::from_str::<Keyframe>(old).unwrap_err().to_string().contains("t_s"));
    }
}
