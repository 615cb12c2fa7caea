//! One evaluation run (the paper's section 2.3): the robot races the course's forward part
//! with the forward gait and its backward part with the backward gait, steered toward a target
//! that runs ahead of it, localizing itself from the pattern; each part ends at the path's end
//! or its time limit and is scored by the paper's fitness. A run whose running score falls
//! below the threshold, or whose robot falls, is aborted with what was measured, and the robot
//! goes back to the start.

use crate::controller::gaze;
use crate::course::Part;
use crate::fitness::{Scorer, Terms};
use crate::link::{LinkError, RobotLink};
use crate::localizer::Localizer;
use crate::smoothing::{Gains, Smoother};
use gaitfarm_protocol::client_to_robot::RobotConfig;
pub use gaitfarm_protocol::evaluation::{Abort, Job, Outcome, PartName};
use gaitfarm_protocol::sensors::{Pose2, SensorFrame};
use gaitfarm_protocol::walk::CAMERA_FPS;
use gaitfarm_robot::ers7::full_duty_share;
pub use gaitfarm_scoring::settings::{Settings, SettingsError};
use serde::Serialize;
use std::time::Instant;

/// One row of the trajectory, for plots: never used in the fitness.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrajectoryRow {
    pub part: PartName,
    pub t_s: f64,
    /// Where the controller steered the robot.
    pub target: Pose2,
    /// The path's point at the robot's progress, facing the way the course asks there.
    pub on_path: Pose2,
    pub estimate: Option<Pose2>,
    pub truth: Pose2,
    /// The robot's count of joint-frames at full duty so far (`SensorFrame::speed_clamps`).
    pub servo_saturations: u64,
}

/// Frames in a row the accelerometer must say "fallen" before the run is aborted: a single
/// frame can be an impact, not a fall.
const FALLEN_FRAMES: u32 = 8;

/// Whether the accelerometer says the body is on its side or back (gravity more than 60
/// degrees off the body's z).
fn tipped(frame: &SensorFrame) -> bool {
    let n = frame.accel.len().max(1) as f64;
    let (x, y, z) = frame
        .accel
        .iter()
        .fold((0.0, 0.0, 0.0), |(x, y, z), a| (x + a[0] as f64 / n, y + a[1] as f64 / n, z + a[2] as f64 / n));
    let norm = (x * x + y * y + z * z).sqrt();
    norm > 1.0 && z / norm < 0.5
}

pub async fn evaluate(
    robot: &mut impl RobotLink,
    job: &Job,
    settings: &Settings,
    mut trajectory: Option<&mut Vec<TrajectoryRow>>,
) -> Result<Outcome, LinkError> {
    let started = Instant::now();
    let start = settings.course.start();
    let config = RobotConfig {
        gait: job.forward_gait,
        surface: job.surface,
        seed: job.seed,
        start,
        calibration: None,
        body: job.body,
    };
    robot.configure(config).await?;
    let mut state = RunState::starting_at(start, 0);
    let mut aborted = None;
    let mut scores: Vec<Terms> = Vec::new();
    for (name, part, gait) in [
        (PartName::Forward, &settings.course.forward, job.forward_gait),
        (PartName::Backward, &settings.course.backward, job.backward_gait),
    ] {
        if name == PartName::Backward {
            if aborted.is_some() {
                // Two populations: the backward individual still gets its run, from the
                // backward part's start, as if the forward part had ended there.
                let start = part.start();
                let config = RobotConfig {
                    gait,
                    surface: job.surface,
                    seed: job.seed,
                    start,
                    calibration: None,
                    body: job.body,
                };
                robot.configure(config).await?;
                state = RunState::starting_at(start, state.frames);
            } else {
                // The forward part ends with the robot racing toward the wall; the backward
                // part races the other way. The robot first stops, unscored, so that the
                // track knows it stands rather than guessing from a stale velocity.
                stop(robot, &mut state).await?;
                robot.set_gait(gait).await?;
            }
        }
        let (terms, abort) = run_part(robot, name, part, settings, &mut state, trajectory.as_deref_mut()).await?;
        scores.push(terms);
        if abort.is_some() && aborted.is_none() {
            aborted = abort;
        }
        if aborted.is_some() && !(name == PartName::Forward && job.always_run_backward) {
            break;
        }
    }
    if aborted.is_some() {
        robot.reset().await?;
    }
    let forward = scores[0];
    let backward = scores.get(1).copied();
    let w = settings.forward_weight;
    let combined = w * forward.fitness + (1.0 - w) * backward.map_or(settings.abort_below, |b| b.fitness);
    Ok(Outcome {
        forward,
        backward,
        combined,
        aborted,
        frames: state.frames,
        simulated_s: state.time_s,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// What the robot knows of itself so far in a run, and the run's clock.
struct RunState {
    /// One localizer for the whole run: its filtered "up" carries over between the parts, where
    /// a fresh one would start from a single accelerometer sample taken mid-stride.
    localizer: Localizer,
    smoother: Smoother,
    time_s: f64,
    frames: u64,
}

impl RunState {
    /// A run (re)started at `start`, which is the prior of the track.
    fn starting_at(start: Pose2, frames: u64) -> Self {
        let mut smoother = Smoother::new(Gains::default());
        smoother.update(0.0, Some(start));
        Self { localizer: Localizer::new(), smoother, time_s: 0.0, frames }
    }

    /// Takes a frame into the localization and the track; returns the single-frame pose.
    fn observe(&mut self, frame: &SensorFrame) -> Option<Pose2> {
        self.frames += 1;
        self.time_s = frame.time_s;
        let seen = self.localizer.localize(frame);
        self.smoother.update(self.time_s, seen);
        seen
    }
}

/// How long the robot stands between the parts (s).
pub const STOP_BETWEEN_PARTS_S: f64 = 0.5;

/// Stands for [`STOP_BETWEEN_PARTS_S`], still localizing, and tells the track it stands.
async fn stop(robot: &mut impl RobotLink, state: &mut RunState) -> Result<(), LinkError> {
    for _ in 0..(STOP_BETWEEN_PARTS_S * CAMERA_FPS).round() as u64 {
        let head = state.smoother.predict(state.time_s).map(gaze).unwrap_or_default();
        let frame = robot.step(gaitfarm_protocol::WalkRequest::STAND, head).await?;
        state.observe(&frame);
    }
    state.smoother.halt();
    Ok(())
}

async fn run_part(
    robot: &mut impl RobotLink,
    name: PartName,
    part: &Part,
    settings: &Settings,
    state: &mut RunState,
    mut trajectory: Option<&mut Vec<TrajectoryRow>>,
) -> Result<(Terms, Option<Abort>), LinkError> {
    let mut scorer = Scorer::new(part.clone(), settings.weights);
    let part_start = state.time_s;
    let count = (part.time_limit_s * CAMERA_FPS).round() as u64;
    let mut tipped_frames = 0;
    for _ in 0..count {
        let believed = state.smoother.predict(state.time_s).unwrap_or(part.start());
        let pace = state.smoother.speed_mm_s();
        let target = settings.controller.target(part, believed, pace);
        let frame = robot.step(settings.controller.walk(believed, target), gaze(believed)).await?;
        let seen = state.observe(&frame);
        let t = state.time_s - part_start;
        let estimate = state.smoother.predict(state.time_s);
        scorer.frame(t, seen.is_some(), estimate, frame.accel.iter().map(|a| a[2] as f64));
        if let Some(rows) = trajectory.as_deref_mut() {
            rows.push(TrajectoryRow {
                part: name,
                t_s: t,
                target,
                on_path: part.point_at(scorer.progress_mm()),
                estimate,
                truth: frame.ground_truth.planar,
                servo_saturations: frame.speed_clamps,
            });
        }
        tipped_frames = if tipped(&frame) { tipped_frames + 1 } else { 0 };
        let reason = if tipped_frames >= FALLEN_FRAMES {
            Some("the robot fell".to_owned())
        } else if t >= settings.abort_after_s && scorer.terms().fitness < settings.abort_below {
            Some(format!("running fitness {:.1} below {:.1}", scorer.terms().fitness, settings.abort_below))
        } else {
            None
        };
        if let Some(reason) = reason {
            return Ok((scorer.terms(), Some(Abort { part: name, at_s: t, reason })));
        }
        if scorer.finished() {
            break;
        }
    }
    Ok((scorer.terms(), None))
}

/// Per part: the joint-frames at full duty (a servo asked to turn faster than its motor can)
/// and their share of the part's joint-frames.
pub fn servo_saturations(rows: &[TrajectoryRow]) -> Vec<(PartName, u64, f64)> {
    let mut before = 0;
    rows.chunk_by(|a, b| a.part == b.part)
        .map(|part| {
            let (first, last) = (&part[0], &part[part.len() - 1]);
            // The count goes on across the stop between the parts, unless the robot was put
            // back at the start (after an abort), which counts from zero again.
            let start = if first.servo_saturations >= before { before } else { 0 };
            before = last.servo_saturations;
            let count = last.servo_saturations - start;
            (first.part, count, full_duty_share(count, part.len() as f64 / CAMERA_FPS))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use gaitfarm_robot::ers7::JOINTS;

    fn row(part: PartName, servo_saturations: u64) -> TrajectoryRow {
        let p = Pose2::default();
        TrajectoryRow { part, t_s: 0.0, target: p, on_path: p, estimate: None, truth: p, servo_saturations }
    }

    #[test]
    fn each_part_counts_its_own_saturations_whether_or_not_the_robot_was_put_back() {
        // 30 frames a part: 30 / 30 Hz / 8 ms = 125 motor frames of 14 joints.
        let go_on: Vec<TrajectoryRow> = (1..=30)
            .map(|i| row(PartName::Forward, i * 10))
            .chain((1..=30).map(|i| row(PartName::Backward, 400 + i)))
            .collect();
        let parts = servo_saturations(&go_on);
        assert_eq!(
            parts.iter().map(|p| (p.0, p.1)).collect::<Vec<_>>(),
            [(PartName::Forward, 300), (PartName::Backward, 130)]
        );
        assert!((parts[0].2 - 300.0 / (125.0 * JOINTS as f64)).abs() < 1e-9);
        // After an abort the robot is put back at the start and counts from zero.
        let put_back: Vec<TrajectoryRow> =
            [row(PartName::Forward, 50), row(PartName::Backward, 3), row(PartName::Backward, 7)].into();
        let counts: Vec<u64> = servo_saturations(&put_back).iter().map(|p| p.1).collect();
        assert_eq!(counts, [50, 7]);
    }
}
