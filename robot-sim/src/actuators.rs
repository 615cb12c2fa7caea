//! The ERS-7's joint servos as the motion code drives them. Every 8 ms motor frame each joint's
//! reference moves toward its new target, but never faster than the joint can turn (Sony's
//! figures, `ers7::MAX_JOINT_SPEED`): a target the joint cannot reach within the frame is
//! reached late, as on the robot, and every joint and frame that had to wait is counted, as the
//! inverse kinematics counts its clamps. Within the frame the reference moves linearly, and the
//! servo is told that velocity too, so that its damping does not brake a joint that is on time.

use crate::ers7::{JOINTS, MAX_JOINT_SPEED};

/// What one servo is told for one physics step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoCommand {
    pub position: f64,
    pub velocity: f64,
}

#[derive(Debug, Clone)]
pub struct Actuators {
    references: [f64; JOINTS],
    speed_clamps: u64,
}

/// The references' path through one motor frame.
#[derive(Debug, Clone, Copy)]
pub struct Ramp {
    from: [f64; JOINTS],
    to: [f64; JOINTS],
    seconds: f64,
}

impl Actuators {
    /// Servos whose references start at `angles` (the joints' measured angles).
    pub fn new(angles: [f64; JOINTS]) -> Self {
        Self { references: angles, speed_clamps: 0 }
    }

    /// Takes one motor frame's targets and returns the ramp the references follow during it.
    /// A target that is not a finite number leaves its joint's reference where it is.
    pub fn frame(&mut self, targets: &[f64; JOINTS], seconds: f64) -> Ramp {
        let from = self.references;
        for ((reference, &target), max_speed) in self.references.iter_mut().zip(targets).zip(MAX_JOINT_SPEED) {
            if !target.is_finite() {
                continue;
            }
            let most = max_speed * seconds;
            let change = target - *reference;
            if change.abs() > most {
                self.speed_clamps += 1;
            }
            *reference += change.clamp(-most, most);
        }
        Ramp { from, to: self.references, seconds }
    }

    /// Where the references are now.
    pub fn references(&self) -> [f64; JOINTS] {
        self.references
    }

    /// Joint-frames since the start in which a target could not be reached in time.
    pub fn speed_clamps(&self) -> u64 {
        self.speed_clamps
    }
}

impl Ramp {
    /// The commands at `fraction` (0 to 1) of the frame: where the references are then, and how
    /// fast they move.
    pub fn commands(&self, fraction: f64) -> [ServoCommand; JOINTS] {
        std::array::from_fn(|j| ServoCommand {
            position: self.from[j] + (self.to[j] - self.from[j]) * fraction,
            velocity: (self.to[j] - self.from[j]) / self.seconds,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ers7::{HEAD_PAN, J1_MAX_SPEED};

    #[test]
    fn a_far_target_is_approached_at_the_joint_speed_and_counted() {
        let mut servos = Actuators::new([0.0; JOINTS]);
        let mut targets = [0.0; JOINTS];
        targets[0] = 1.0;
        targets[HEAD_PAN] = 0.05;
        let ramp = servos.frame(&targets, 0.008);
        let end = ramp.commands(1.0);
        assert!((end[0].position - J1_MAX_SPEED * 0.008).abs() < 1e-12);
        assert!((end[0].velocity - J1_MAX_SPEED).abs() < 1e-9);
        assert!((ramp.commands(0.5)[0].position - J1_MAX_SPEED * 0.004).abs() < 1e-12);
        // The pan joint (10 rad/s) reaches 0.05 rad within the frame.
        assert_eq!(end[HEAD_PAN].position, 0.05);
        assert_eq!(servos.speed_clamps(), 1);
        // The reference keeps going until it arrives: 1 rad at 4.865 rad/s takes 26 frames.
        let positions: Vec<f64> = (1..30).map(|_| servos.frame(&targets, 0.008).commands(1.0)[0].position).collect();
        assert!((positions[23] - 25.0 * J1_MAX_SPEED * 0.008).abs() < 1e-9);
        assert_eq!(positions[24], 1.0);
        assert_eq!(servos.speed_clamps(), 25);
    }

    #[test]
    fn a_broken_target_holds_the_joint() {
        let mut servos = Actuators::new([0.3; JOINTS]);
        let mut targets = [0.3; JOINTS];
        targets[4] = f64::NAN;
        let end = servos.frame(&targets, 0.008).commands(1.0);
        assert_eq!(end[4], ServoCommand { position: 0.3, velocity: 0.0 });
        assert_eq!(servos.speed_clamps(), 0);
    }
}
