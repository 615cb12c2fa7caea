//! The Sony Aibo ERS-7 as built here, from `shared/reference/ers7.md`. Lengths in millimetres,
//! masses in kilograms, angles in radians.
//!
//! A leg's geometry is Sony's (OPEN-R Model Information, as Tekkotsu's `ERS-7.kin` and
//! rUNSWift 2005's `legsGeometry.cc` give it), in the leg's own plane: `along` the leg down from
//! its J1 pivot, and `bend`, the way its knee swings the lower leg (forward for the front legs,
//! backward for the hind). J1 and J2 share one pivot; the knee sits 69.5 mm down and 9 mm
//! toward the bend, and 4.7 mm outward ([`KNEE_OUTWARD`]); the paw's 26 mm ball sits on the
//! lower leg a little behind its line.
//! The head has two joints, neck tilt and pan (tilt2, the nod, is held at zero).

use std::f64::consts::PI;

pub const fn deg(d: f64) -> f64 {
    d * PI / 180.0
}

/// J1 pivots relative to the body centre: x = +-65 mm, y = +-62.5 mm.
pub const SHOULDER_X: f64 = 65.0;
pub const SHOULDER_Y: f64 = 62.5;

/// A point in a leg's plane: `bend` toward the knee's swing, `along` down the leg (mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegPoint {
    pub bend: f64,
    pub along: f64,
}

/// The knee relative to the J1/J2 pivot (both leg kinds).
pub const KNEE: LegPoint = LegPoint { bend: 9.0, along: 69.5 };
/// How far outward of the pivot the knee and everything below it sit (mm).
pub const KNEE_OUTWARD: f64 = 4.7;
/// The paw ball's centre relative to the knee, at knee angle 0: Tekkotsu's foot frames, 65.434 mm
/// at 4.4088 degrees (front) and 67.647 mm at 11.537 degrees (hind) behind the upper leg's line.
pub const PAW_FRONT: LegPoint = LegPoint { bend: -5.030, along: 65.240 };
pub const PAW_HIND: LegPoint = LegPoint { bend: -13.526, along: 66.281 };
/// The paw ball's radius (its diameter is 26 mm).
pub const PAW_RADIUS: f64 = 13.0;
/// The back of the front lower leg (its plastic cowling) is an arc of this radius about this
/// centre, relative to the knee: rUNSWift's measurement, which their walks stand on.
pub const FOREARM_ARC_CENTRE: LegPoint = LegPoint { bend: 40.0, along: 40.0 };
pub const FOREARM_ARC_RADIUS: f64 = 65.0;
/// The point of the hind lower leg in front of the paw that rUNSWift's walks put on the floor
/// (their `bbLegToesGnd`, measured 11 June 2005), relative to the knee.
pub const HIND_TOES: LegPoint = LegPoint { bend: -35.0, along: 50.0 };
/// The legs' bodies above the paws, from Tekkotsu's meshes of the ERS-7 (touretzkyds/Tekkotsu,
/// `tools/mirage/media/ERS-7/*Elvtr.mesh` and `*Knee.mesh`), as capsules. The upper leg's body
/// is 35 mm fore and aft from 15 mm above its pivot to 55 mm below it, where a narrow bracket
/// carries the knee: a capsule from `THIGH_TOP` to `THIGH_BOTTOM`, relative to the pivot.
pub const THIGH_TOP: LegPoint = LegPoint { bend: 0.0, along: 2.0 };
pub const THIGH_BOTTOM: LegPoint = LegPoint { bend: 0.0, along: 38.0 };
pub const THIGH_RADIUS: f64 = 17.0;
/// The lower leg's housing reaches 14 mm from the knee's axis toward the other leg and is 37 to
/// 45 mm thick below it: a capsule from the knee's axis to the paw's centre. 13 mm, not 14, so
/// that NormalWalk's knees, 26.5 mm apart at their closest on this robot without the bodies,
/// pass as they did on the real one.
pub const SHANK_RADIUS: f64 = 13.0;

/// Torso box half extents (mm); the outer width is 134.4 mm.
pub const TORSO_HALF: [f64; 3] = [95.0, 55.0, 40.0];
/// Neck base (tilt joint) relative to the body centre.
pub const NECK_BASE: [f64; 3] = [70.0, 0.0, 59.5];
/// Tilt joint to pan joint.
pub const NECK_LENGTH: f64 = 80.0;
/// Camera relative to the pan joint, in the head frame: 81.06 mm forward, 14.6 mm up.
pub const CAMERA_OFFSET: [f64; 3] = [81.06, 0.0, 14.6];

/// Masses; together 1.6 kg, the figure with battery.
pub const TORSO_MASS: f64 = 0.97;
pub const HIP_MASS: f64 = 0.02;
pub const UPPER_LEG_MASS: f64 = 0.06;
pub const LOWER_LEG_MASS: f64 = 0.04;
pub const NECK_MASS: f64 = 0.05;
pub const HEAD_MASS: f64 = 0.10;

/// Joint limits in this crate's convention (see `kinematics`): J1 positive swings the paw
/// forward, J2 positive spreads it outward, J3 positive bends the knee.
pub const J1_LIMITS: (f64, f64) = (deg(-115.0), deg(130.0));
pub const J2_LIMITS: (f64, f64) = (deg(-10.0), deg(88.0));
pub const J3_LIMITS: (f64, f64) = (deg(-25.0), deg(122.0));

/// Sony's recommended top speeds of the joints (rad/s), as Tekkotsu's ERS7Info.h gives them
/// ("recommended maximum joint velocities", not enforced). The walking engine shares a swing's
/// time between its edges by them; what a joint really does is the servo's (below).
pub const J1_RECOMMENDED_SPEED: f64 = 4.865;
pub const J2_RECOMMENDED_SPEED: f64 = 5.280;
pub const J3_RECOMMENDED_SPEED: f64 = 5.280;
pub const NECK_TILT_RECOMMENDED_SPEED: f64 = 3.185;
pub const HEAD_PAN_RECOMMENDED_SPEED: f64 = 10.057;

/// The servo-driven joints in the order every per-joint array uses: J1, J2, J3 of each leg (in
/// [`Leg::ALL`]'s order), then neck tilt and head pan.
pub const JOINTS: usize = 14;
pub const NECK_TILT: usize = 12;
pub const HEAD_PAN: usize = 13;

/// The share of the joints' motor frames over `seconds` of a robot's time in which a servo was
/// at full duty, from the count of such joint-frames (`SensorFrame::speed_clamps`).
pub fn full_duty_share(joint_frames_at_full_duty: u64, seconds: f64) -> f64 {
    joint_frames_at_full_duty as f64 / (seconds / gaitfarm_protocol::walk::MOTOR_FRAME_SECONDS * JOINTS as f64)
}

/// Each joint's recommended speed, in the order of [`JOINTS`].
pub const RECOMMENDED_JOINT_SPEED: [f64; JOINTS] = per_joint([
    J1_RECOMMENDED_SPEED,
    J2_RECOMMENDED_SPEED,
    J3_RECOMMENDED_SPEED,
    NECK_TILT_RECOMMENDED_SPEED,
    HEAD_PAN_RECOMMENDED_SPEED,
]);

/// A value per joint from one for J1, J2 and J3 (every leg alike), neck tilt and head pan.
pub const fn per_joint<T: Copy>(values: [T; 5]) -> [T; JOINTS] {
    let mut out = [values[0]; JOINTS];
    let mut leg = 0;
    while leg < 4 {
        out[3 * leg] = values[0];
        out[3 * leg + 1] = values[1];
        out[3 * leg + 2] = values[2];
        leg += 1;
    }
    out[NECK_TILT] = values[3];
    out[HEAD_PAN] = values[4];
    out
}

/// A joint's servo: a geared DC motor under a proportional position controller.
///
/// The controller's duty is the position error over `band`, at most full: within the band the
/// servo is a spring of `stall_torque / band`; beyond it the motor is at full voltage. The
/// motor's torque is `stall_torque * (duty - speed / no_load_speed)`: the faster it turns, the
/// less it pushes (its back-EMF), and it cannot turn faster than `no_load_speed` unloaded. So a
/// joint asked to move faster than it can lags behind its target, and more so under load.
///
/// Through its gear the motor also makes the joint heavier and stickier: its rotor's inertia
/// seen at the joint (`armature`, the rotor's inertia times the gear ratio squared), and the
/// gear train's viscous and dry friction. Each must be paid at every reversal of a step, so
/// they are what makes quick steps dear.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Servo {
    /// Torque at full duty, standing still (N m).
    pub stall_torque: f64,
    /// The motor's speed at full duty with no load, at the joint, before the gear train's
    /// friction (rad/s).
    pub no_load_speed: f64,
    /// Position error at which the duty is full (rad).
    pub band: f64,
    /// The rotor's inertia reflected through the gear (kg m^2).
    pub armature: f64,
    /// The gear train's viscous friction (N m s / rad).
    pub viscous_friction: f64,
    /// The gear train's dry (Coulomb) friction (N m).
    pub dry_friction: f64,
}

impl Servo {
    /// The spring within the band (N m / rad).
    pub fn stiffness(&self) -> f64 {
        self.stall_torque / self.band
    }
    /// The motor's own braking, from its back-EMF (N m s / rad).
    pub fn damping(&self) -> f64 {
        self.stall_torque / self.no_load_speed
    }
    /// How fast the joint turns at full duty with nothing but its gear train to drive
    /// (rad/s): the motor's no-load speed less what the friction takes.
    pub fn free_speed(&self) -> f64 {
        ((self.stall_torque - self.dry_friction) / (self.damping() + self.viscous_friction)).max(0.0)
    }
    /// The same servo under a controller whose gain is `factor` times this one's.
    pub fn with_gain(self, factor: f64) -> Self {
        Self { band: self.band / factor, ..self }
    }
}

/// The leg motors' no-load speed at the joint (rad/s): fitted, as docs/robot-model.md ("The
/// servos") tells, to rUNSWift 2005's racing walk at PG 22 on the real robot (410 mm/s).
/// With the gear train's friction the joint turns freely at 7.25 rad/s ([`Servo::free_speed`]),
/// 1.4 to 1.5 times Sony's recommended speeds.
pub const LEG_NO_LOAD_SPEED: f64 = 15.0;
/// The leg motors' rotor inertia at the joint (kg m^2): fitted to the step period at which
/// rUNSWift's learner found their racing walk fastest on real robots, PG 22.5 and 21.8
/// (`gaitfarm bench real-walks --period-sweep`): with less the walk is fastest at quicker
/// steps than a real ERS-7's, with more at slower ones (docs/robot-model.md).
pub const LEG_ARMATURE: f64 = 0.005;
/// The leg gear trains' viscous friction (N m s / rad): what the robot had as rapier's default
/// joint damping when the no-load speed was first fitted; the two trade against each other, so
/// only the free speed they give together is fitted.
pub const LEG_VISCOUS_FRICTION: f64 = 0.1;
/// The leg gear trains' dry friction (N m): no figure is published; a thirtieth of the stall
/// torque, chosen within what the robot does (more than 0.1 N m slows the racing walk by
/// more than the log's spread; docs/robot-model.md).
pub const LEG_DRY_FRICTION: f64 = 0.05;

/// The leg servos under Sony's "standard" gains. No torque figure for the ERS-7's leg motors is
/// published; the stall torque is bounded from what the robot does (docs/robot-model.md, "The
/// body and its servos"). The band gives the standard gains' stiffness, 30 N m / rad: the robot holds
/// its crouch within a degree or two.
pub const LEG_SERVO: Servo = Servo {
    stall_torque: 1.5,
    no_load_speed: LEG_NO_LOAD_SPEED,
    band: 0.05,
    armature: LEG_ARMATURE,
    viscous_friction: LEG_VISCOUS_FRICTION,
    dry_friction: LEG_DRY_FRICTION,
};
/// The head's servos: gentler motors, at Sony's recommended speeds.
pub const NECK_TILT_SERVO: Servo = Servo {
    stall_torque: 0.8,
    no_load_speed: NECK_TILT_RECOMMENDED_SPEED,
    band: 0.8 / 6.0,
    armature: 0.0,
    viscous_friction: LEG_VISCOUS_FRICTION,
    dry_friction: 0.0,
};
pub const HEAD_PAN_SERVO: Servo = Servo {
    stall_torque: 0.8,
    no_load_speed: HEAD_PAN_RECOMMENDED_SPEED,
    band: 0.8 / 6.0,
    armature: 0.0,
    viscous_friction: LEG_VISCOUS_FRICTION,
    dry_friction: 0.0,
};

/// Sony's two sets of servo gains (Model Information, 2.2). "Weak" has P 0x10 against 0x1C at
/// J1 and J3 and 0x0A against 0x14 at J2; rUNSWift walked on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ServoGains {
    #[default]
    Standard,
    Weak,
}

impl ServoGains {
    /// Every joint's servo under these gains, in the order of [`JOINTS`].
    pub fn servos(self) -> [Servo; JOINTS] {
        let (j1_j3, j2) = match self {
            ServoGains::Standard => (1.0, 1.0),
            ServoGains::Weak => (16.0 / 28.0, 10.0 / 20.0),
        };
        let leg = LEG_SERVO;
        per_joint([leg.with_gain(j1_j3), leg.with_gain(j2), leg.with_gain(j1_j3), NECK_TILT_SERVO, HEAD_PAN_SERVO])
    }
}

/// How OPEN-R carries an engine's joint targets to the servos: the engine fills buffers of
/// `frames_per_buffer` motor frames, and `buffers` of them are queued, so a frame computed now
/// takes effect [`CommandPipeline::delay_frames`] frames later. An engine that reacts to what
/// it sees reacts that much later; an open-loop walk is only shifted in time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CommandPipeline {
    pub frames_per_buffer: u32,
    pub buffers: u32,
}

impl CommandPipeline {
    /// Tekkotsu's (Shared/ERS7Info.h, Motion/MotionCommand.h): 4 frames a buffer, two buffers,
    /// "about 32 ms" from command to effect. The paper's GermanTeam engine ran on OPEN-R as
    /// well; its buffering is not published, so the farm's robot uses Tekkotsu's.
    pub const TEKKOTSU: CommandPipeline = CommandPipeline { frames_per_buffer: 4, buffers: 2 };
    /// rUNSWift 2005's: 1 frame a buffer, two buffers.
    pub const RUNSWIFT_2005: CommandPipeline = CommandPipeline { frames_per_buffer: 1, buffers: 2 };
    /// Targets taken in the frame they are computed: no OPEN-R between (for comparing
    /// physics engines on the same targets).
    pub const DIRECT: CommandPipeline = CommandPipeline { frames_per_buffer: 1, buffers: 1 };

    /// Motor frames from the engine's computing a target to the servo's taking it: the buffers
    /// queued ahead of the one being filled.
    pub fn delay_frames(self) -> usize {
        (self.frames_per_buffer as usize) * (self.buffers.max(1) as usize - 1)
    }
}

/// Everything between an engine's joint targets and the joints: OPEN-R's pipeline and the
/// servos.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    pub servos: [Servo; JOINTS],
    pub pipeline: CommandPipeline,
    /// Motor frames the targets arrive later still than the pipeline says (a robot whose
    /// OPEN-R is slower to take them: `BodyVariant::extra_delay_frames`).
    pub extra_delay_frames: u32,
}

impl Drive {
    /// The farm's robot: Sony's standard gains, Tekkotsu's pipeline.
    pub fn paper() -> Self {
        Self::new(ServoGains::Standard, CommandPipeline::TEKKOTSU)
    }
    /// These gains through this pipeline.
    pub fn new(gains: ServoGains, pipeline: CommandPipeline) -> Self {
        Self { servos: gains.servos(), pipeline, extra_delay_frames: 0 }
    }
    /// Motor frames from the engine's computing a target to the servo's taking it.
    pub fn delay_frames(&self) -> usize {
        self.pipeline.delay_frames() + self.extra_delay_frames as usize
    }
    /// This drive on a robot whose body differs as `body` says: its leg servos' uncertain
    /// constants scaled, its targets later.
    pub fn with_body(self, body: &gaitfarm_protocol::body::BodyVariant) -> Self {
        let mut drive = self.with_leg_servos(|servo| {
            servo.stall_torque *= body.stall_torque;
            servo.no_load_speed *= body.no_load_speed;
            servo.armature *= body.armature;
            servo.dry_friction *= body.dry_friction;
        });
        drive.extra_delay_frames += body.extra_delay_frames;
        drive
    }
    /// The leg servos only (the head's stay), changed by `change`.
    pub fn with_leg_servos(mut self, change: impl Fn(&mut Servo)) -> Self {
        for servo in &mut self.servos[..3 * 4] {
            change(servo);
        }
        self
    }
}

impl Default for Drive {
    fn default() -> Self {
        Self::paper()
    }
}

/// The four legs, in the order every per-leg array uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Leg {
    FrontLeft,
    FrontRight,
    HindLeft,
    HindRight,
}

impl Leg {
    pub const ALL: [Leg; 4] = [Leg::FrontLeft, Leg::FrontRight, Leg::HindLeft, Leg::HindRight];

    pub fn index(self) -> usize {
        self as usize
    }
    pub fn is_front(self) -> bool {
        matches!(self, Leg::FrontLeft | Leg::FrontRight)
    }
    /// +1 for left legs, -1 for right legs.
    pub fn side(self) -> f64 {
        if matches!(self, Leg::FrontLeft | Leg::HindLeft) { 1.0 } else { -1.0 }
    }
    /// J1 pivot in the body frame.
    pub fn shoulder(self) -> [f64; 3] {
        let x = if self.is_front() { SHOULDER_X } else { -SHOULDER_X };
        [x, self.side() * SHOULDER_Y, 0.0]
    }
    /// The paw ball's centre relative to the knee (at knee angle 0).
    pub fn paw(self) -> LegPoint {
        if self.is_front() { PAW_FRONT } else { PAW_HIND }
    }
    /// Which way along the body's x the knee swings the lower leg: front knees point backward
    /// (a positive bend moves the paw forward), hind knees point forward.
    pub fn knee_sign(self) -> f64 {
        if self.is_front() { 1.0 } else { -1.0 }
    }
}

/// The least J2 (most inward) Sony's software limits allow at a J1 angle (both in degrees, in
/// this crate's convention): beyond -10 degrees only with the leg near upright, since a leg
/// swung far forward or back would strike the body (Model Information, 2.1.2).
pub fn j2_inward_limit_deg(front: bool, j1_deg: f64) -> f64 {
    // (J1 from, J1 to, least J2), Sony's table.
    const FRONT: [(f64, f64, f64); 18] = [
        (-115.0, -76.0, -1.0),
        (-75.0, -54.0, -2.0),
        (-55.0, -46.0, -3.0),
        (-45.0, -36.0, -4.0),
        (-35.0, -31.0, -5.0),
        (-30.0, -26.0, -6.0),
        (-25.0, -21.0, -7.0),
        (-20.0, -16.0, -8.0),
        (-15.0, -11.0, -9.0),
        (-10.0, 20.0, -10.0),
        (21.0, 25.0, -9.0),
        (26.0, 30.0, -8.0),
        (29.0, 40.0, -7.0),
        (41.0, 45.0, -6.0),
        (46.0, 50.0, -5.0),
        (51.0, 55.0, -4.0),
        (56.0, 65.0, -3.0),
        (64.0, 130.0, -2.0),
    ];
    const REAR: [(f64, f64, f64); 21] = [
        (71.0, 115.0, 0.0),
        (61.0, 70.0, -1.0),
        (51.0, 60.0, -2.0),
        (46.0, 50.0, -3.0),
        (41.0, 45.0, -4.0),
        (36.0, 40.0, -5.0),
        (31.0, 35.0, -6.0),
        (26.0, 30.0, -7.0),
        (21.0, 25.0, -8.0),
        (16.0, 20.0, -9.0),
        (-10.0, 15.0, -10.0),
        (-15.0, -11.0, -9.0),
        (-20.0, -16.0, -8.0),
        (-25.0, -21.0, -7.0),
        (-30.0, -26.0, -6.0),
        (-35.0, -31.0, -5.0),
        (-40.0, -36.0, -4.0),
        (-45.0, -41.0, -3.0),
        (-55.0, -46.0, -2.0),
        (-70.0, -56.0, -1.0),
        (-130.0, -71.0, 0.0),
    ];
    let table: &[(f64, f64, f64)] = if front { &FRONT } else { &REAR };
    // The table's ranges are whole degrees with gaps between them: each range reaches to the
    // next one's start.
    table
        .iter()
        .filter(|(from, to, _)| j1_deg >= from.min(*to) - 1.0 && j1_deg <= from.max(*to) + 1.0)
        .map(|&(_, _, least)| least)
        .fold(f64::NAN, f64::max)
        .max(-10.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use gaitfarm_protocol::body::BodyVariant;

    #[test]
    fn a_body_scales_the_leg_servos_alone_and_delays_the_targets() {
        let body = BodyVariant {
            stall_torque: 0.8,
            no_load_speed: 1.3,
            armature: 0.7,
            dry_friction: 2.0,
            extra_delay_frames: 3,
            ..BodyVariant::NOMINAL
        };
        let (paper, varied) = (Drive::paper(), Drive::paper().with_body(&body));
        for (nominal, servo) in paper.servos[..12].iter().zip(&varied.servos[..12]) {
            assert_eq!(servo.stall_torque, nominal.stall_torque * 0.8);
            assert_eq!(servo.no_load_speed, nominal.no_load_speed * 1.3);
            assert_eq!(servo.armature, nominal.armature * 0.7);
            assert_eq!(servo.dry_friction, nominal.dry_friction * 2.0);
            assert_eq!(servo.band, nominal.band, "the band is the controller's, the stiffness the motor's");
        }
        assert_eq!(varied.servos[12..], paper.servos[12..], "the head's servos are not the legs'");
        assert_eq!(varied.delay_frames(), paper.delay_frames() + 3);
        assert_eq!(Drive::paper().with_body(&BodyVariant::NOMINAL), paper);
    }
}
