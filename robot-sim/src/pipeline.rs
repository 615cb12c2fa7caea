//! A simulated robot stepped as a controller across a link steps it: the frame a step answers
//! with was taken while the targets were on their way, and the targets take effect from the
//! next frame on.
//!
//! A real ERS-7 behaves this way (its camera and motion run on while the controller thinks
//! about the last image), and it lets a robot-sim process simulate frame k+1 while the worker
//! is still busy with frame k, instead of idling through the worker's share of every frame and
//! starting each frame on a cold core. In this process and through robot-sim the same
//! sequence of targets gives the same frames, bit for bit.

use crate::lens::CameraModel;
use crate::robot::SimRobot;
use crate::world::SolverSettings;
use gaitfarm_protocol::client_to_robot::RobotConfig;
use gaitfarm_protocol::sensors::SensorFrame;
use gaitfarm_protocol::{GaitParams, HeadRequest, ParamError, WalkRequest};

pub struct PipelinedRobot {
    robot: SimRobot,
    next: Next,
    /// Simulated time of the last frame delivered.
    delivered_s: f64,
}

/// What the robot holds between two steps: the targets of the frame to come, or that frame
/// once simulated.
enum Next {
    Targets(WalkRequest, HeadRequest),
    Frame(Box<SensorFrame>),
}

/// The first frame after a (re)start is taken standing.
const STANDING: Next = Next::Targets(WalkRequest::STAND, HeadRequest { tilt_rad: 0.0, pan_rad: 0.0 });

impl PipelinedRobot {
    pub fn new(config: RobotConfig, settings: SolverSettings) -> Result<Self, ParamError> {
        Self::with_camera(config, settings, CameraModel::ERS7)
    }

    /// A robot whose camera forms its images as `camera` says (for comparing camera models).
    pub fn with_camera(config: RobotConfig, settings: SolverSettings, camera: CameraModel) -> Result<Self, ParamError> {
        Ok(Self { robot: SimRobot::with_camera(config, settings, camera)?, next: STANDING, delivered_s: 0.0 })
    }

    /// Delivers the frame taken with the previous step's targets (standing, for the first step
    /// after a start) and keeps these targets for the next frame.
    pub fn step(&mut self, walk: WalkRequest, head: HeadRequest) -> SensorFrame {
        let frame = match std::mem::replace(&mut self.next, Next::Targets(walk, head)) {
            Next::Frame(frame) => *frame,
            Next::Targets(walk, head) => self.robot.step(walk, head),
        };
        self.delivered_s = frame.time_s;
        frame
    }

    /// Simulates the next frame now, so that the next step only delivers it. Calling it is
    /// never needed for the results, only for when the work is done.
    pub fn advance(&mut self) {
        if let Next::Targets(walk, head) = self.next {
            self.next = Next::Frame(Box::new(self.robot.step(walk, head)));
        }
    }

    /// Changes the gait from the frame after the one in progress: that frame was taken with
    /// the old gait, however far it has been simulated.
    pub fn set_gait(&mut self, gait: GaitParams) -> Result<(), ParamError> {
        self.advance();
        self.robot.set_gait(gait)
    }

    /// Back to the start, as a new robot of the same configuration.
    pub fn reset(&mut self) {
        self.robot.reset();
        self.next = STANDING;
        self.delivered_s = 0.0;
    }

    pub fn config(&self) -> &RobotConfig {
        self.robot.config()
    }

    /// Simulated seconds of the last frame delivered (the one in progress does not count).
    pub fn time_s(&self) -> f64 {
        self.delivered_s
    }

    /// The simulation itself, for a robot that runs in real time and so has no pipeline.
    pub fn free_running(&mut self) -> &mut SimRobot {
        &mut self.robot
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::default_config;

    fn walk(i: usize) -> WalkRequest {
        WalkRequest { forward_mm_s: 10.0 * i as f64, left_mm_s: 0.0, turn_rad_s: 0.02 * i as f64 }
    }

    fn without_timing(mut frame: SensorFrame) -> SensorFrame {
        frame.work_us = 0;
        frame
    }

    #[test]
    fn each_frame_is_taken_with_the_targets_of_the_step_before() {
        let mut pipelined = PipelinedRobot::new(default_config(), SolverSettings::PRODUCTION).unwrap();
        let mut direct = SimRobot::new(default_config(), SolverSettings::PRODUCTION).unwrap();
        let head = HeadRequest::default();
        let mut previous = WalkRequest::STAND;
        for i in 0..12 {
            if i % 3 == 0 {
                pipelined.advance();
            }
            let frame = pipelined.step(walk(i), head);
            assert_eq!(without_timing(frame), without_timing(direct.step(previous, head)), "frame {i}");
            assert_eq!(pipelined.time_s(), direct.time_s());
            previous = walk(i);
        }
    }

    #[test]
    fn advancing_early_changes_nothing_but_when_the_work_is_done() {
        let mut lazy = PipelinedRobot::new(default_config(), SolverSettings::PRODUCTION).unwrap();
        let mut eager = PipelinedRobot::new(default_config(), SolverSettings::PRODUCTION).unwrap();
        let mut faster = default_config().gait;
        faster.gp_f *= 0.9;
        for i in 0..8 {
            eager.advance();
            if i == 4 {
                lazy.set_gait(faster).unwrap();
                eager.set_gait(faster).unwrap();
            }
            let (a, b) = (lazy.step(walk(i), HeadRequest::default()), eager.step(walk(i), HeadRequest::default()));
            assert_eq!(without_timing(a), without_timing(b), "frame {i}");
        }
        lazy.reset();
        eager.advance();
        eager.reset();
        let first = lazy.step(walk(1), HeadRequest::default());
        assert_eq!(first.frame, 1);
        assert_eq!(lazy.time_s(), first.time_s);
        assert_eq!(without_timing(first), without_timing(eager.step(walk(1), HeadRequest::default())));
    }
}
