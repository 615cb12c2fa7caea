//! The evaluation course (the paper's section 2.3 and figure 3): target poses over time, in the
//! world frame, start and end fixed relative to the pattern.
//!
//! The default: a forward part of 10 s that walks diagonally toward the pattern, from 2.2 m to
//! 1.0 m away and from 300 mm right of its centre to 300 mm left, along a gentle S while the
//! desired heading swings between -0.45 and +0.45 rad, so that the robot must strafe and turn
//! to follow it; then a backward part of 10 s back to the start with the heading held at 0
//! (facing the pattern). The whole course stays 0.9 to 2.4 m from the wall, where localization
//! works from every point of it.

use gaitfarm_protocol::sensors::Pose2;
use serde::{Deserialize, Serialize};

/// One target: where the robot should be, and facing which way, at a time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Keyframe {
    pub t_s: f64,
    pub x_mm: f64,
    pub y_mm: f64,
    pub theta_rad: f64,
}

/// A part of the course: keyframes in increasing time, linearly interpolated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Part {
    pub keyframes: Vec<Keyframe>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Course {
    pub forward: Part,
    pub backward: Part,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CourseError {
    #[error("the {part} part needs at least two keyframes")]
    TooShort { part: &'static str },
    #[error("the {part} part's keyframe {index} is not finite or not later than the one before")]
    BadKeyframe { part: &'static str, index: usize },
    #[error("the backward part must start where the forward part ends")]
    Disjoint,
}

impl Part {
    pub fn duration_s(&self) -> f64 {
        match (self.keyframes.first(), self.keyframes.last()) {
            (Some(a), Some(b)) => b.t_s - a.t_s,
            _ => 0.0,
        }
    }

    /// The target at `t_s` seconds into the part (held at the ends).
    pub fn at(&self, t_s: f64) -> Pose2 {
        let k = &self.keyframes;
        let t = t_s + k[0].t_s;
        let i = k.partition_point(|f| f.t_s <= t).clamp(1, k.len() - 1);
        let (a, b) = (k[i - 1], k[i]);
        let s = ((t - a.t_s) / (b.t_s - a.t_s)).clamp(0.0, 1.0);
        Pose2 {
            x_mm: a.x_mm + (b.x_mm - a.x_mm) * s,
            y_mm: a.y_mm + (b.y_mm - a.y_mm) * s,
            theta_rad: a.theta_rad + (b.theta_rad - a.theta_rad) * s,
        }
    }

    /// The path's length (mm).
    pub fn length_mm(&self) -> f64 {
        self.keyframes.windows(2).map(|w| (w[1].x_mm - w[0].x_mm).hypot(w[1].y_mm - w[0].y_mm)).sum()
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
            let finite = f.t_s.is_finite() && f.x_mm.is_finite() && f.y_mm.is_finite() && f.theta_rad.is_finite();
            if !finite || (index > 0 && f.t_s <= self.keyframes[index - 1].t_s) {
                return Err(CourseError::BadKeyframe { part, index });
            }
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
        self.forward.at(0.0)
    }

    /// The default course described at the top of this module.
    pub fn paper() -> Self {
        let (start, end) = ((-2200.0, -300.0), (-1000.0, 300.0));
        let steps = 20;
        let forward = (0..=steps)
            .map(|i| {
                let s = i as f64 / steps as f64;
                let along = (start.0 + (end.0 - start.0) * s, start.1 + (end.1 - start.1) * s);
                // The S: up to 150 mm off the straight line, perpendicular to it.
                let bend = 150.0 * (std::f64::consts::TAU * s).sin();
                let (ux, uy) = (-(end.1 - start.1), end.0 - start.0);
                let norm = ux.hypot(uy);
                Keyframe {
                    t_s: 10.0 * s,
                    x_mm: along.0 + bend * ux / norm,
                    y_mm: along.1 + bend * uy / norm,
                    theta_rad: 0.45 * (std::f64::consts::TAU * 1.5 * s).sin(),
                }
            })
            .collect();
        let backward = vec![
            Keyframe { t_s: 0.0, x_mm: end.0, y_mm: end.1, theta_rad: 0.0 },
            Keyframe { t_s: 10.0, x_mm: start.0, y_mm: start.1, theta_rad: 0.0 },
        ];
        Self { forward: Part { keyframes: forward }, backward: Part { keyframes: backward } }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_course_is_valid_and_joined() {
        let course = Course::paper();
        course.validate().unwrap();
        assert_eq!(course.forward.duration_s(), 10.0);
        assert_eq!(course.backward.duration_s(), 10.0);
        let end = course.forward.at(10.0);
        let start = course.backward.at(0.0);
        assert!((end.x_mm - start.x_mm).abs() < 1e-9 && (end.y_mm - start.y_mm).abs() < 1e-9);
        // The forward part turns; the backward part does not.
        let headings: Vec<f64> = (0..100).map(|i| course.forward.at(i as f64 * 0.1).theta_rad).collect();
        assert!(headings.iter().cloned().fold(f64::MIN, f64::max) > 0.4);
        assert!(headings.iter().cloned().fold(f64::MAX, f64::min) < -0.4);
        assert!((0..100).all(|i| course.backward.at(i as f64 * 0.1).theta_rad == 0.0));
    }

    #[test]
    fn projection_finds_the_distance_along_and_off_the_path() {
        let part = Part {
            keyframes: vec![
                Keyframe { t_s: 0.0, x_mm: 0.0, y_mm: 0.0, theta_rad: 0.0 },
                Keyframe { t_s: 1.0, x_mm: 100.0, y_mm: 0.0, theta_rad: 0.0 },
                Keyframe { t_s: 2.0, x_mm: 100.0, y_mm: 100.0, theta_rad: 0.0 },
            ],
        };
        assert_eq!(part.length_mm(), 200.0);
        let (along, off) = part.project(50.0, 10.0);
        assert!((along - 50.0).abs() < 1e-9 && (off - 10.0).abs() < 1e-9);
        let (along, off) = part.project(120.0, 60.0);
        assert!((along - 160.0).abs() < 1e-9 && (off - 20.0).abs() < 1e-9);
        assert_eq!(part.at(1.5).y_mm, 50.0);
    }

    #[test]
    fn broken_courses_are_refused() {
        let mut course = Course::paper();
        course.backward.keyframes[0].x_mm += 50.0;
        assert_eq!(course.validate(), Err(CourseError::Disjoint));
        let mut course = Course::paper();
        course.forward.keyframes[3].t_s = f64::NAN;
        assert!(matches!(course.validate(), Err(CourseError::BadKeyframe { index: 3, .. })));
    }
}
