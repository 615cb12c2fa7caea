//! The ERS-7's joint servos as the motion code drives them. Every 8 ms motor frame each joint
//! gets a new target, as OPEN-R hands one to the servo per frame, and the servo pushes toward
//! it as its motor can ([`Servo`]): a spring within its band, full voltage beyond it, less
//! torque the faster it turns. Nothing refuses a target that is too far: the joint gets there
//! late, and every joint and frame whose servo was at full duty is counted (as the inverse
//! kinematics counts its clamps).
//!
//! The law is applied once per physics step as one of two implicit motor settings that agree
//! where they meet (at the edge of the band), so a stiff spring on a 40 g link stays stable.
//! The rotor's inertia and the gear train's friction are the joint's own (`world`), and the
//! targets reach the servos through OPEN-R's buffers ([`ers7::CommandPipeline`]), late by
//! their depth.

use crate::ers7::{self, Drive, JOINTS, Leg, Servo};
use std::collections::VecDeque;

/// How one joint's motor is driven for one physics step: the torque is
/// `stiffness * (target - angle) + damping * (velocity - speed)`, with `stiffness` zero at full
/// duty.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorSetting {
    pub target: f64,
    pub velocity: f64,
    pub stiffness: f64,
    pub damping: f64,
    /// The most the motor can give either way (N m).
    pub max_torque: f64,
}

/// `servo`'s motor setting toward `reference` from `angle`, and whether it is at full duty.
pub fn setting(servo: &Servo, reference: f64, angle: f64) -> (MotorSetting, bool) {
    let error = reference - angle;
    let damping = servo.damping();
    let max_torque = 2.0 * servo.stall_torque;
    if error.abs() <= servo.band || !error.is_finite() {
        let target = if reference.is_finite() { reference } else { angle };
        (MotorSetting { target, velocity: 0.0, stiffness: servo.stiffness(), damping, max_torque }, false)
    } else {
        // Full duty: stall_torque - damping * speed = damping * (no_load_speed - speed).
        let velocity = error.signum() * servo.no_load_speed;
        (MotorSetting { target: angle, velocity, stiffness: 0.0, damping, max_torque }, true)
    }
}

#[derive(Debug, Clone)]
pub struct Actuators {
    servos: [Servo; JOINTS],
    /// Targets the engine has computed that OPEN-R has not handed to the servos yet, oldest
    /// first: always the pipeline's depth of them.
    queued: VecDeque<[f64; JOINTS]>,
    references: [f64; JOINTS],
    /// Which joints were at full duty in the current motor frame.
    saturated: [bool; JOINTS],
    saturations: u64,
}

impl Actuators {
    /// `drive`'s servos and pipeline, the references and the queued targets starting at
    /// `angles` (the joints' measured angles).
    pub fn new(angles: [f64; JOINTS], drive: &Drive) -> Self {
        Self {
            servos: drive.servos,
            queued: std::iter::repeat_n(angles, drive.delay_frames()).collect(),
            references: angles,
            saturated: [false; JOINTS],
            saturations: 0,
        }
    }

    /// Takes one motor frame's targets from the engine; the servos take the oldest queued
    /// frame's. A target that is not a finite number leaves its joint's reference where it is.
    pub fn frame(&mut self, targets: &[f64; JOINTS]) {
        self.saturations += self.saturated.iter().filter(|&&s| s).count() as u64;
        self.saturated = [false; JOINTS];
        self.queued.push_back(*targets);
        let targets = self.queued.pop_front().unwrap_or(*targets);
        for (reference, &target) in self.references.iter_mut().zip(&targets) {
            if target.is_finite() {
                *reference = target;
            }
        }
        // Sony's software limits: how far a leg may turn inward depends on its swing.
        for leg in Leg::ALL {
            let j1 = self.references[3 * leg.index()].to_degrees();
            let least = ers7::j2_inward_limit_deg(leg.is_front(), j1).to_radians();
            let j2 = &mut self.references[3 * leg.index() + 1];
            *j2 = j2.max(least);
        }
    }

    /// Every joint's motor setting for the next physics step, from the joints' angles now.
    pub fn settings(&mut self, angles: &[f64; JOINTS]) -> [MotorSetting; JOINTS] {
        std::array::from_fn(|j| {
            let (setting, saturated) = setting(&self.servos[j], self.references[j], angles[j]);
            self.saturated[j] |= saturated;
            setting
        })
    }

    /// Where the references are now.
    pub fn references(&self) -> [f64; JOINTS] {
        self.references
    }

    /// Joint-frames since the start, up to the last completed frame, in which a servo was at
    /// full duty: asked for more than it could give.
    pub fn saturations(&self) -> u64 {
        self.saturations
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ers7::{CommandPipeline, LEG_SERVO, ServoGains};

    #[test]
    fn within_the_band_the_servo_is_a_spring_and_beyond_it_a_motor_at_full_voltage() {
        let servo = LEG_SERVO;
        let (spring, saturated) = setting(&servo, 0.02, 0.0);
        assert!(!saturated);
        assert_eq!((spring.target, spring.velocity), (0.02, 0.0));
        assert!((spring.stiffness - servo.stall_torque / servo.band).abs() < 1e-12);
        let (motor, saturated) = setting(&servo, -1.0, 0.0);
        assert!(saturated);
        assert_eq!((motor.stiffness, motor.velocity), (0.0, -servo.no_load_speed));
        // At the edge of the band both give the same torque, at any speed.
        for speed in [-3.0, 0.0, 4.0] {
            let torque =
                |s: MotorSetting, angle: f64| s.stiffness * (s.target - angle) + s.damping * (s.velocity - speed);
            let angle = 0.3;
            let (inside, _) = setting(&servo, angle + servo.band, angle);
            let (outside, _) = setting(&servo, angle + servo.band * 1.000001, angle);
            assert!((torque(inside, angle) - torque(outside, angle)).abs() < 1e-4, "at {speed} rad/s");
        }
    }

    #[test]
    fn a_broken_target_holds_the_joint_and_saturation_is_counted_per_frame() {
        let direct = Drive::new(ServoGains::Standard, CommandPipeline::DIRECT);
        let mut servos = Actuators::new([0.3; JOINTS], &direct);
        let mut targets = [0.3; JOINTS];
        targets[4] = f64::NAN;
        targets[0] = 1.0;
        servos.frame(&targets);
        assert_eq!(servos.references()[4], 0.3);
        let settings = servos.settings(&[0.3; JOINTS]);
        servos.settings(&[0.3; JOINTS]);
        assert_eq!(settings[4].target, 0.3);
        servos.frame(&targets);
        assert_eq!(servos.saturations(), 1, "joint 0 was at full duty in one frame");
    }

    #[test]
    fn the_servos_take_each_target_as_many_frames_late_as_open_r_queues() {
        let drive = Drive::new(ServoGains::Standard, CommandPipeline::TEKKOTSU);
        assert_eq!(CommandPipeline::TEKKOTSU.delay_frames(), 4, "32 ms");
        assert_eq!(CommandPipeline::RUNSWIFT_2005.delay_frames(), 1);
        let mut servos = Actuators::new([0.0; JOINTS], &drive);
        for frame in 1..=8 {
            servos.frame(&[frame as f64 * 0.01; JOINTS]);
            let taken = if frame > 4 { (frame - 4) as f64 * 0.01 } else { 0.0 };
            assert!((servos.references()[0] - taken).abs() < 1e-12, "frame {frame}");
        }
    }

    #[test]
    fn weak_gains_widen_the_band() {
        let standard = ServoGains::Standard.servos();
        let weak = ServoGains::Weak.servos();
        assert!((weak[0].band / standard[0].band - 28.0 / 16.0).abs() < 1e-12);
        assert!((weak[1].band / standard[1].band - 2.0).abs() < 1e-12);
        assert_eq!(weak[crate::ers7::NECK_TILT], standard[crate::ers7::NECK_TILT]);
    }
}
