//! The walking engine: every 8 ms motor frame it turns the current walk request and the
//! parameter set into paw targets (wheel model, rhomboids) and those into joint targets
//! (inverse kinematics). A change of request is blended in over several frames, and the engine
//! keeps the odometry: the motion it believes it made. With a calibration table, every request
//! is first turned into the step sizes that really walk it (and, where the table has sets of
//! its own, into an interpolated parameter set); the odometry then believes the request.

use crate::ers7::Leg;
use crate::foot_path::foot_path;
use crate::kinematics::{self, IkOutcome, LegAngles};
use crate::step_limits;
use gaitfarm_protocol::calibration::CalibrationTable;
use gaitfarm_protocol::sensors::Pose2;
use gaitfarm_protocol::walk::MOTOR_FRAME_SECONDS;
use gaitfarm_protocol::{GaitParams, WalkRequest};

/// Blending limits: how fast the executed request may change, per second.
const MAX_LINEAR_ACCEL_MM_S2: f64 = 1500.0;
const MAX_TURN_ACCEL_RAD_S2: f64 = 8.0;

/// Joint targets for one motor frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorFrame {
    pub legs: [LegAngles; 4],
    /// Which paws the gait means to have on the ground.
    pub stance: [bool; 4],
}

#[derive(Debug, Clone)]
pub struct GaitEngine {
    params: GaitParams,
    /// The request as the client gave it, limited to what this gait can step.
    target: WalkRequest,
    /// The request being executed, moving toward `target`.
    current: WalkRequest,
    /// Motor frames since the parameter set was last changed, and the step phase then: the
    /// phase is computed afresh each frame from these, so that it never drifts.
    frames: u64,
    phase_base: f64,
    /// How much of the step height is used: 0 standing, 1 walking.
    lift: f64,
    odometry: Pose2,
    ik_clamps: u64,
    calibration: Option<Box<CalibrationTable>>,
    /// The parameter set the calibration's sets fall back on.
    base: GaitParams,
    /// With a calibration, the motion the engine believes it makes: the calibrated request,
    /// blended in like the executed one; the odometry integrates it.
    believed_target: WalkRequest,
    believed: WalkRequest,
}

impl GaitEngine {
    pub fn new(params: GaitParams, start: Pose2) -> Self {
        Self {
            params,
            target: WalkRequest::STAND,
            current: WalkRequest::STAND,
            frames: 0,
            phase_base: 0.0,
            lift: 0.0,
            odometry: start,
            ik_clamps: 0,
            calibration: None,
            base: params,
            believed_target: WalkRequest::STAND,
            believed: WalkRequest::STAND,
        }
    }

    /// Applies `table` to every request from now on (validated by the caller).
    pub fn with_calibration(mut self, table: Option<Box<CalibrationTable>>) -> Self {
        self.calibration = table;
        self
    }

    pub fn params(&self) -> &GaitParams {
        &self.params
    }

    fn phase(&self) -> f64 {
        self.phase_base + self.frames as f64 / self.params.step_frames
    }

    /// Switches to another parameter set, keeping the step phase, the request and the odometry.
    pub fn set_params(&mut self, params: GaitParams) {
        self.base = params;
        self.switch_params(params);
    }

    fn switch_params(&mut self, params: GaitParams) {
        if params == self.params {
            return;
        }
        self.phase_base = self.phase();
        self.frames = 0;
        self.params = params;
        self.target = self.limited(self.target);
    }

    /// Takes a new request, calibrated if there is a table; it is limited to what this gait can
    /// step (`step_limits`).
    pub fn set_request(&mut self, request: WalkRequest) {
        let Some(table) = &self.calibration else {
            self.target = self.limited(request);
            return;
        };
        let calibrated = table.apply(&request);
        let params = table.gait_for(&request, &self.base);
        self.switch_params(params);
        self.target = self.limited(calibrated.command);
        self.believed_target = calibrated.expected;
    }

    /// The request being executed now (after blending and limiting).
    pub fn executed(&self) -> WalkRequest {
        self.current
    }

    pub fn odometry(&self) -> Pose2 {
        self.odometry
    }

    pub fn ik_clamps(&self) -> u64 {
        self.ik_clamps
    }

    fn limited(&self, request: WalkRequest) -> WalkRequest {
        step_limits::steppable(&self.params, request)
    }

    /// Advances one 8 ms motor frame and returns its joint targets.
    pub fn next_frame(&mut self) -> MotorFrame {
        let dt = MOTOR_FRAME_SECONDS;
        self.current = blend(self.current, self.target, dt);
        let walking = self.target != WalkRequest::STAND || self.current != WalkRequest::STAND;
        let lift_rate = dt / self.params.step_seconds();
        self.lift = if walking { (self.lift + lift_rate).min(1.0) } else { (self.lift - lift_rate).max(0.0) };
        self.frames += 1;
        let phase = self.phase();
        self.integrate_odometry(dt);

        let mut frame = MotorFrame { legs: [LegAngles { j1: 0.0, j2: 0.0, j3: 0.0 }; 4], stance: [true; 4] };
        for leg in Leg::ALL {
            let rhomboid = foot_path(&self.params, leg, &self.current, self.lift);
            let (paw, on_ground) = rhomboid.at(phase - self.params.lift_phase[leg.index()]);
            let (angles, outcome) = kinematics::inverse(leg, paw);
            if outcome != IkOutcome::Exact {
                self.ik_clamps += 1;
            }
            frame.legs[leg.index()] = angles;
            frame.stance[leg.index()] = on_ground || self.lift == 0.0;
        }
        frame
    }

    fn integrate_odometry(&mut self, dt: f64) {
        let (s, c) = self.odometry.theta_rad.sin_cos();
        let v = if self.calibration.is_some() {
            self.believed = blend(self.believed, self.believed_target, dt);
            self.believed
        } else {
            self.current
        };
        self.odometry.x_mm += (c * v.forward_mm_s - s * v.left_mm_s) * dt;
        self.odometry.y_mm += (s * v.forward_mm_s + c * v.left_mm_s) * dt;
        self.odometry.theta_rad += v.turn_rad_s * dt;
    }
}

fn blend(current: WalkRequest, target: WalkRequest, dt: f64) -> WalkRequest {
    let step = |from: f64, to: f64, rate: f64| from + (to - from).clamp(-rate * dt, rate * dt);
    WalkRequest {
        forward_mm_s: step(current.forward_mm_s, target.forward_mm_s, MAX_LINEAR_ACCEL_MM_S2),
        left_mm_s: step(current.left_mm_s, target.left_mm_s, MAX_LINEAR_ACCEL_MM_S2),
        turn_rad_s: step(current.turn_rad_s, target.turn_rad_s, MAX_TURN_ACCEL_RAD_S2),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gaitfarm_protocol::known_gait::known_gait;

    fn walking_engine(request: WalkRequest) -> GaitEngine {
        let mut engine = GaitEngine::new(known_gait(), Pose2::default());
        engine.set_request(request);
        for _ in 0..200 {
            engine.next_frame();
        }
        engine
    }

    #[test]
    fn contact_fractions_and_lift_phases_match_the_parameters() {
        let mut params = known_gait();
        params.gp_f = 0.7;
        params.gp_h = 0.55;
        params.lift_phase = [0.0, 0.5, 0.25, 0.75];
        params.step_frames = 50.0;
        let mut engine = GaitEngine::new(params, Pose2::default());
        engine.set_request(WalkRequest { forward_mm_s: 150.0, ..WalkRequest::STAND });
        for _ in 0..500 {
            engine.next_frame();
        }
        // Record ten steps, frame by frame; the phase is 500/50 = 10 steps here, so frame k of
        // the recording is at phase 10 + (k + 1) / 50.
        let frames: Vec<MotorFrame> = (0..500).map(|_| engine.next_frame()).collect();
        for leg in Leg::ALL {
            let on_ground = frames.iter().filter(|f| f.stance[leg.index()]).count() as f64 / 500.0;
            let gp = if leg.is_front() { params.gp_f } else { params.gp_h };
            assert!((on_ground - gp).abs() < 0.021, "{leg:?} on ground {on_ground}, gp {gp}");
            // The first frame of each swing comes right after the leg's lift phase.
            let lift_frames: Vec<usize> =
                (1..500).filter(|&k| frames[k - 1].stance[leg.index()] && !frames[k].stance[leg.index()]).collect();
            assert_eq!(lift_frames.len(), 10, "{leg:?}");
            for k in lift_frames {
                let phase = ((k + 1) as f64 / 50.0).fract();
                let distance = (phase - params.lift_phase[leg.index()]).rem_euclid(1.0);
                assert!(distance < 1.0 / 50.0 + 1e-9, "{leg:?} lifted at phase {phase}");
            }
        }
    }

    #[test]
    fn requests_blend_in_and_are_limited_to_what_the_gait_can_step() {
        let mut engine = GaitEngine::new(known_gait(), Pose2::default());
        engine.set_request(WalkRequest { forward_mm_s: 300.0, ..WalkRequest::STAND });
        engine.next_frame();
        let first = engine.executed().forward_mm_s;
        assert!(first > 0.0 && first <= MAX_LINEAR_ACCEL_MM_S2 * MOTOR_FRAME_SECONDS + 1e-9);
        let fast = WalkRequest { forward_mm_s: 2000.0, ..WalkRequest::STAND };
        let engine = walking_engine(fast);
        assert_eq!(engine.executed(), step_limits::steppable(&known_gait(), fast));
    }

    #[test]
    fn a_calibration_table_changes_the_steps_but_not_the_belief() {
        use gaitfarm_protocol::walk_polar::Normalisation;
        let mut table = CalibrationTable::uncalibrated(Normalisation::default());
        // Ask for half again the forward speed and half the turning speed, everywhere at once
        // (a correction of 50 mm/s and -0.15 rad/s at the request below).
        for levels in &mut table.headings {
            for boundary in levels.iter_mut() {
                boundary.correction = [50.0 / 400.0, 0.0, -0.15 / 3.0];
            }
        }
        let request = WalkRequest { forward_mm_s: 100.0, left_mm_s: 0.0, turn_rad_s: 0.3 };
        let mut engine = GaitEngine::new(known_gait(), Pose2::default()).with_calibration(Some(Box::new(table)));
        engine.set_request(request);
        for _ in 0..200 {
            engine.next_frame();
        }
        // The legs step 150 mm/s and 0.15 rad/s; the odometry believes 100 mm/s and 0.3 rad/s.
        let executed = engine.executed();
        assert!((executed.forward_mm_s - 150.0).abs() < 1e-6 && (executed.turn_rad_s - 0.15).abs() < 1e-6);
        let plain = walking_engine(request);
        assert!((engine.odometry().theta_rad - plain.odometry().theta_rad).abs() < 0.02);
        assert!((engine.odometry().x_mm - plain.odometry().x_mm).abs() < 3.0);
    }

    #[test]
    fn odometry_integrates_the_executed_request() {
        let engine = walking_engine(WalkRequest { turn_rad_s: 1.0, ..WalkRequest::STAND });
        // 200 frames = 1.6 s; the ramp to 1 rad/s takes 0.125 s, losing 0.0625 rad.
        assert!((engine.odometry().theta_rad - (1.6 - 0.0625)).abs() < 0.01);
    }

    #[test]
    fn a_new_parameter_set_keeps_the_phase_and_the_request() {
        let mut engine = walking_engine(WalkRequest { forward_mm_s: 100.0, ..WalkRequest::STAND });
        let before = engine.phase();
        let request = engine.executed();
        let mut slower = known_gait();
        slower.step_frames = 64.0;
        engine.set_params(slower);
        assert_eq!(engine.phase(), before);
        engine.next_frame();
        assert!((engine.phase() - before - 1.0 / 64.0).abs() < 1e-12);
        assert_eq!(engine.executed(), request);
    }

    #[test]
    fn standing_puts_all_paws_down() {
        let mut engine = GaitEngine::new(known_gait(), Pose2::default());
        let frame = engine.next_frame();
        assert_eq!(frame.stance, [true; 4]);
        assert_eq!(engine.ik_clamps(), 0);
    }
}
