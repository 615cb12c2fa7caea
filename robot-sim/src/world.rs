//! The physics scene: a floor and one ERS-7 built from multibody joints with force-based
//! position servos. A pure builder plus the few accessors the robot needs; the loop that steps
//! it lives in `robot`.
//!
//! Units here are rapier's: metres, kilograms, seconds; the world frame has z up.

use crate::actuators::MotorSetting;
use crate::ers7::{self, Leg, LegPoint, Servo};
use crate::surface;
use gaitfarm_protocol::body::BodyVariant;
use gaitfarm_protocol::client_to_robot::Surface;
use gaitfarm_protocol::sensors::Pose2;
use rapier3d::prelude::*;

const MM: f32 = 0.001;
const GRAVITY: f32 = -9.81;

/// Physics step and solver effort. The walk depends on them, so the production settings were
/// chosen against a fine reference (see `docs/benchmarks.md`), not by speed alone.
///
/// rapier's solver splits each physics step into `iterations` substeps and rebuilds and
/// factorises the multibody's mass matrix at each: about two fifths of the physics' cost even
/// with the vendored patch that does it along the kinematic tree (vendor/README.md), so the time
/// resolution is `substeps * iterations` per motor frame. Friction and the servos converge in
/// the projected Gauss-Seidel passes within a substep, which are cheap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverSettings {
    /// Physics steps per 8 ms motor frame (collision detection runs once per step).
    pub substeps: u32,
    /// rapier's solver substeps per physics step.
    pub iterations: usize,
    /// Gauss-Seidel passes in each solver substep. One leaves four stance legs' friction
    /// unconverged, and a standing robot creeps forward by 30 mm/s; two hold it still, but
    /// also hold up a gait that falls under the fine reference (docs/benchmarks.md, "Fidelity").
    pub pgs_iterations: usize,
}

impl SolverSettings {
    pub const PRODUCTION: SolverSettings = SolverSettings { substeps: 1, iterations: 2, pgs_iterations: 1 };
    pub const REFERENCE: SolverSettings = SolverSettings { substeps: 16, iterations: 4, pgs_iterations: 1 };

    pub fn dt(&self) -> f32 {
        (gaitfarm_protocol::walk::MOTOR_FRAME_SECONDS / self.substeps as f64) as f32
    }

    /// The solver's time step: a physics step's share for each of its substeps.
    pub fn solver_dt(&self) -> f64 {
        gaitfarm_protocol::walk::MOTOR_FRAME_SECONDS / (self.substeps as usize * self.iterations) as f64
    }
}

impl std::fmt::Display for SolverSettings {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} physics step(s) per 8 ms frame, {} solver substep(s) of {:.2} ms each, {} Gauss-Seidel pass(es)",
            self.substeps,
            self.iterations,
            self.solver_dt() * 1e3,
            self.pgs_iterations
        )
    }
}

/// Handles of one leg's three joints, J1 to J3.
#[derive(Debug, Clone, Copy)]
struct LegJoints([MultibodyJointHandle; 3]);

pub struct World {
    physics: PhysicsWorld,
    floor: ColliderHandle,
    torso: RigidBodyHandle,
    torso_collider: ColliderHandle,
    head: RigidBodyHandle,
    legs: [LegJoints; 4],
    paws: [ColliderHandle; 4],
    /// Each lower leg's shell beyond the paw (`lower_leg_shell`).
    shells: [Vec<ColliderHandle>; 4],
    neck_tilt: MultibodyJointHandle,
    head_pan: MultibodyJointHandle,
}

fn v(x: f64, y: f64, z: f64) -> Vector {
    Vector::new(x as f32 * MM, y as f32 * MM, z as f32 * MM)
}

/// A link body's mass: a point-like mass with a small inertia so that the tiny links stay well
/// conditioned.
fn link_mass(kg: f64, com: Vector, radius_m: f32) -> MassProperties {
    let kg = kg as f32;
    let inertia = 0.4 * kg * radius_m * radius_m;
    MassProperties::new(com, kg, Vector::splat(inertia))
}

/// A solid box's mass properties from its half extents.
fn box_mass(kg: f64, half: Vector) -> MassProperties {
    let kg = kg as f32;
    let h2 = half * half;
    let inertia = Vector::new(h2.y + h2.z, h2.x + h2.z, h2.x + h2.y) * (kg / 3.0);
    MassProperties::new(Vector::ZERO, kg, inertia)
}

/// A revolute joint driven by a force-based motor (its setting comes each physics step, from
/// `actuators`).
fn servo_joint(axis: Vector, anchor1: Vector, anchor2: Vector, limits: (f64, f64)) -> RevoluteJointBuilder {
    RevoluteJointBuilder::new(axis)
        .local_anchor1(anchor1)
        .local_anchor2(anchor2)
        .limits([limits.0 as f32, limits.1 as f32])
        .motor_model(MotorModel::ForceBased)
}

/// A point of a leg's plane (`ers7::LegPoint`) in the frame of a link of `leg` at zero angles
/// (metres).
pub fn leg_vector(leg: Leg, point: LegPoint) -> Vector {
    v(leg.knee_sign() * point.bend, 0.0, -point.along)
}

/// How close a collider must be to the floor to touch it (metres).
const TOUCH_DISTANCE: f32 = 0.001;

/// The knee relative to the J1/J2 pivot, in the upper leg's frame (metres).
pub fn knee_anchor(leg: Leg) -> Vector {
    leg_vector(leg, ers7::KNEE) + v(0.0, leg.side() * ers7::KNEE_OUTWARD, 0.0)
}

/// Friction of the paws' rubber and of the lower legs' plastic against a floor that grips
/// fully; the floor's own friction is the lesser (`surface`).
const PAW_FRICTION: f32 = 1.0;
const COWLING_FRICTION: f32 = 0.5;

/// Each leg's collision group. Everything else (the floor, the torso) is only in `GROUP_1`
/// (`SOLIDS`; rapier would put it in every group); the paws and shells are in it too and meet
/// everything, while a leg's bodies (`leg_bodies`) are only in their leg's group and meet only
/// the other legs.
fn leg_group(leg: Leg) -> Group {
    Group::from_bits_truncate(Group::GROUP_2.bits() << leg.index())
}

const SOLIDS: InteractionGroups = InteractionGroups::new(Group::GROUP_1, Group::ALL, InteractionTestMode::And);

fn all_legs() -> Group {
    Leg::ALL.iter().fold(Group::NONE, |groups, &leg| groups | leg_group(leg))
}

impl World {
    /// Builds the floor and the robot standing at `start`, legs straight, torso level and high
    /// enough for the paws to clear the floor; the servos then lower it into the gait's crouch.
    /// Each joint carries its servo's rotor inertia and gear friction; `body` scales the links'
    /// masses and the friction between the legs and the floor.
    pub fn build(
        surface: Surface,
        start: Pose2,
        settings: SolverSettings,
        servos: &[Servo; ers7::JOINTS],
        body: &BodyVariant,
    ) -> Self {
        let grip = body.paw_friction as f32;
        let mass = |kg: f64| kg * body.mass;
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vector::new(0.0, 0.0, GRAVITY);
        physics.integration_parameters.dt = settings.dt();
        physics.integration_parameters.num_solver_iterations = settings.iterations;
        physics.integration_parameters.num_internal_pgs_iterations = settings.pgs_iterations;
        // No continuous collision detection: rapier swept every link it found moving fast
        // for its size (the paws, often), 2 % of the physics, and never clamped one. A paw
        // moves millimetres in an 8 ms step; the floor is 10 cm thick.
        physics.integration_parameters.max_ccd_substeps = 0;

        let ground = physics.insert_body(RigidBodyBuilder::fixed());
        let floor = physics.insert_collider(
            ColliderBuilder::cuboid(20.0, 20.0, 0.05)
                .translation(Vector::new(0.0, 0.0, -0.05))
                .friction(surface::friction(surface) * grip)
                .friction_combine_rule(CoefficientCombineRule::Min)
                .collision_groups(SOLIDS),
            Some(ground),
        );

        let leg_length = Leg::ALL.iter().map(|leg| ers7::KNEE.along + leg.paw().along).fold(0.0, f64::max) as f32 * MM;
        let height = leg_length + ers7::PAW_RADIUS as f32 * MM + 0.005;
        let rotation = Rotation::from_rotation_z(start.theta_rad as f32);
        let origin = Vector::new(start.x_mm as f32 * MM, start.y_mm as f32 * MM, height);
        let place = |offset: Vector| Pose::from_parts(origin + rotation * offset, rotation);

        let half = ers7::TORSO_HALF;
        let torso = physics.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(place(Vector::ZERO))
                .additional_mass_properties(box_mass(mass(ers7::TORSO_MASS), v(half[0], half[1], half[2])))
                .can_sleep(false),
        );
        let torso_collider = physics.insert_collider(
            ColliderBuilder::cuboid(half[0] as f32 * MM, half[1] as f32 * MM, half[2] as f32 * MM)
                .density(0.0)
                .friction(0.5)
                .collision_groups(SOLIDS),
            Some(torso),
        );

        let mut legs = Vec::with_capacity(4);
        let mut paws = Vec::with_capacity(4);
        let mut shells = Vec::with_capacity(4);
        for leg in Leg::ALL {
            let shoulder = leg.shoulder();
            let pivot = v(shoulder[0], shoulder[1], shoulder[2]);
            let knee = knee_anchor(leg);
            let paw_centre = leg_vector(leg, leg.paw());
            let hip = physics.insert_body(
                RigidBodyBuilder::dynamic().pose(place(pivot)).additional_mass_properties(link_mass(
                    mass(ers7::HIP_MASS),
                    Vector::ZERO,
                    0.01,
                )),
            );
            let upper = physics.insert_body(
                RigidBodyBuilder::dynamic().pose(place(pivot)).additional_mass_properties(link_mass(
                    mass(ers7::UPPER_LEG_MASS),
                    knee * 0.5,
                    0.02,
                )),
            );
            let shank = physics.insert_body(
                RigidBodyBuilder::dynamic().pose(place(pivot + knee)).additional_mass_properties(link_mass(
                    mass(ers7::LOWER_LEG_MASS),
                    paw_centre * 0.6,
                    0.02,
                )),
            );
            let meets_all =
                InteractionGroups::new(Group::GROUP_1 | leg_group(leg), Group::ALL, InteractionTestMode::And);
            let paw = physics.insert_collider(
                ColliderBuilder::ball(ers7::PAW_RADIUS as f32 * MM)
                    .translation(paw_centre)
                    .density(0.0)
                    .friction(PAW_FRICTION * grip)
                    .collision_groups(meets_all),
                Some(shank),
            );
            let shell = lower_leg_shell(leg)
                .into_iter()
                .map(|(a, b, radius)| {
                    physics.insert_collider(
                        ColliderBuilder::capsule_from_endpoints(a, b, radius)
                            .density(0.0)
                            .friction(COWLING_FRICTION * grip)
                            .collision_groups(meets_all),
                        Some(shank),
                    )
                })
                .collect();
            shells.push(shell);
            let meets_other_legs =
                InteractionGroups::new(leg_group(leg), all_legs() - leg_group(leg), InteractionTestMode::And);
            for (link, (a, b, radius)) in [upper, shank].into_iter().zip(leg_bodies(leg)) {
                physics.insert_collider(
                    ColliderBuilder::capsule_from_endpoints(a, b, radius)
                        .density(0.0)
                        .friction(COWLING_FRICTION)
                        .collision_groups(meets_other_legs),
                    Some(link),
                );
            }
            let side = leg.side() as f32;
            let j1 = servo_joint(Vector::new(0.0, -1.0, 0.0), pivot, Vector::ZERO, ers7::J1_LIMITS);
            let j2 = servo_joint(Vector::new(side, 0.0, 0.0), Vector::ZERO, Vector::ZERO, ers7::J2_LIMITS);
            let j3 = servo_joint(Vector::new(0.0, -leg.knee_sign() as f32, 0.0), knee, Vector::ZERO, ers7::J3_LIMITS);
            let joints = [
                physics.multibody_joints.insert(torso, hip, j1, true),
                physics.multibody_joints.insert(hip, upper, j2, true),
                physics.multibody_joints.insert(upper, shank, j3, true),
            ]
            .map(|handle| handle.expect("a fresh link joins the multibody"));
            legs.push(LegJoints(joints));
            paws.push(paw);
        }

        let neck_base = v(ers7::NECK_BASE[0], ers7::NECK_BASE[1], ers7::NECK_BASE[2]);
        let neck =
            physics.insert_body(RigidBodyBuilder::dynamic().pose(place(neck_base)).additional_mass_properties(
                link_mass(mass(ers7::NECK_MASS), v(0.0, 0.0, ers7::NECK_LENGTH / 2.0), 0.02),
            ));
        let pan_point = v(0.0, 0.0, ers7::NECK_LENGTH);
        let head = physics.insert_body(
            RigidBodyBuilder::dynamic().pose(place(neck_base + pan_point)).additional_mass_properties(link_mass(
                mass(ers7::HEAD_MASS),
                v(40.0, 0.0, 10.0),
                0.03,
            )),
        );
        let tilt_limits = gaitfarm_protocol::walk::HEAD_TILT_RANGE;
        let pan_limits = gaitfarm_protocol::walk::HEAD_PAN_RANGE;
        let neck_tilt = physics
            .multibody_joints
            .insert(torso, neck, servo_joint(Vector::new(0.0, -1.0, 0.0), neck_base, Vector::ZERO, tilt_limits), true)
            .expect("the neck joins the multibody");
        let head_pan = physics
            .multibody_joints
            .insert(neck, head, servo_joint(Vector::Z, pan_point, Vector::ZERO, pan_limits), true)
            .expect("the head joins the multibody");

        let mut world = Self {
            physics,
            floor,
            torso,
            torso_collider,
            head,
            legs: legs.try_into().unwrap_or_else(|_| unreachable!("four legs")),
            paws: paws.try_into().unwrap_or_else(|_| unreachable!("four paws")),
            shells: shells.try_into().unwrap_or_else(|_| unreachable!("four shells")),
            neck_tilt,
            head_pan,
        };
        world.set_joint_dynamics(servos);
        world
    }

    /// Each joint's rotor inertia, viscous and dry friction, as rapier's per-DoF armature,
    /// damping and friction (MuJoCo's `armature`, `damping` and `frictionloss`). rapier gives
    /// every angular DoF a damping of 0.1 by default, the free torso's too, which would brake
    /// the body's turning and rocking in the air: the torso's is zero, the joints' are their
    /// gear trains'.
    fn set_joint_dynamics(&mut self, servos: &[Servo; ers7::JOINTS]) {
        let dofs: Vec<(usize, Servo)> = self
            .joints()
            .into_iter()
            .zip(servos)
            .filter_map(|(joint, servo)| {
                let (multibody, link) = self.physics.multibody_joints.get(joint)?;
                Some((multibody.link(link)?.assembly_id(), *servo))
            })
            .collect();
        assert_eq!(dofs.len(), ers7::JOINTS, "every servo drives a joint of the multibody");
        let Some((multibody, _)) = self.physics.multibody_joints.get_mut(self.neck_tilt) else {
            unreachable!("the neck is a multibody joint")
        };
        multibody.damping_mut().fill(0.0);
        for (dof, servo) in dofs {
            multibody.armature_mut()[dof] = servo.armature as f32;
            multibody.damping_mut()[dof] = servo.viscous_friction as f32;
            multibody.frictions_mut()[dof] = servo.dry_friction as f32;
        }
    }

    pub fn step(&mut self) {
        self.physics.step();
    }

    /// The servo-driven joints in the order of `ers7::JOINTS`.
    fn joints(&self) -> [MultibodyJointHandle; ers7::JOINTS] {
        std::array::from_fn(|j| match j {
            ers7::NECK_TILT => self.neck_tilt,
            ers7::HEAD_PAN => self.head_pan,
            _ => self.legs[j / 3].0[j % 3],
        })
    }

    /// Drives every joint's motor as `settings` say for the next physics step.
    pub fn set_motors(&mut self, settings: &[MotorSetting; ers7::JOINTS]) {
        for (joint, setting) in self.joints().into_iter().zip(settings) {
            if let Some((multibody, link)) = self.physics.multibody_joints.get_mut(joint) {
                if let Some(link) = multibody.link_mut(link) {
                    let data = &mut link.joint.data;
                    data.set_motor(
                        JointAxis::AngX,
                        setting.target as f32,
                        setting.velocity as f32,
                        setting.stiffness as f32,
                        setting.damping as f32,
                    );
                    data.set_motor_max_force(JointAxis::AngX, setting.max_torque as f32);
                }
            }
        }
    }

    fn angle(&self, joint: MultibodyJointHandle) -> f32 {
        self.physics
            .multibody_joints
            .get(joint)
            .and_then(|(multibody, link)| multibody.link(link))
            .map(|link| link.joint.coords()[3])
            .unwrap_or(f32::NAN)
    }

    fn velocity(&self, joint: MultibodyJointHandle) -> f32 {
        self.physics
            .multibody_joints
            .get(joint)
            .and_then(|(multibody, id)| Some(multibody.joint_velocity(multibody.link(id)?)))
            .and_then(|velocity| velocity.get(0).copied())
            .unwrap_or(f32::NAN)
    }

    /// Measured joint angles: per leg J1..J3, then neck tilt and head pan.
    pub fn joint_angles(&self) -> ([[f32; 3]; 4], f32, f32) {
        let legs = self.legs.map(|joints| joints.0.map(|joint| self.angle(joint)));
        (legs, self.angle(self.neck_tilt), self.angle(self.head_pan))
    }

    /// Every joint's angle (rad) in the order of `ers7::JOINTS`.
    pub fn joint_positions(&self) -> [f64; ers7::JOINTS] {
        self.joints().map(|joint| self.angle(joint) as f64)
    }

    /// Every joint's angular velocity (rad/s) in the order of `ers7::JOINTS`.
    pub fn joint_velocities(&self) -> [f64; ers7::JOINTS] {
        self.joints().map(|joint| self.velocity(joint) as f64)
    }

    pub fn paw_contacts(&self) -> [bool; 4] {
        self.paws.map(|paw| self.touches_floor(paw))
    }

    /// Whether `collider` touches the floor: rapier also keeps predicted contacts up to 20 mm
    /// away, so a touch is a contact point within a millimetre.
    fn touches_floor(&self, collider: ColliderHandle) -> bool {
        self.physics
            .narrow_phase
            .contact_pair(collider, self.floor)
            .and_then(|pair| pair.find_deepest_contact())
            .is_some_and(|(_, contact)| contact.dist <= TOUCH_DISTANCE)
    }

    /// Whether each lower leg touches the floor with its shell (the front cowling, the hind toes)
    /// rather than, or besides, its paw.
    pub fn shell_contacts(&self) -> [bool; 4] {
        std::array::from_fn(|leg| self.shells[leg].iter().any(|&collider| self.touches_floor(collider)))
    }

    pub fn torso_touches_floor(&self) -> bool {
        self.touches_floor(self.torso_collider)
    }

    pub fn torso_pose(&self) -> Pose {
        *self.physics.bodies[self.torso].position()
    }

    pub fn torso_velocity(&self) -> Vector {
        self.physics.bodies[self.torso].linvel()
    }

    pub fn head_pose(&self) -> Pose {
        *self.physics.bodies[self.head].position()
    }

    /// World position of a paw centre, for checks against the kinematics.
    pub fn paw_position(&self, leg: Leg) -> Vector {
        self.physics.colliders[self.paws[leg.index()]].position().translation
    }

    pub fn gravity(&self) -> Vector {
        self.physics.gravity
    }
}

/// The lower leg's shell beyond its paw ball, as capsules (end, end, radius) in the lower leg's
/// frame: the front legs' curved cowling, on which rUNSWift's walks stand, along its arc from
/// near the paw to near the knee; the hind legs' underside from the paw to the toes rUNSWift
/// stands on. Each capsule's surface lies on the measured outline.
pub fn lower_leg_shell(leg: Leg) -> Vec<(Vector, Vector, f32)> {
    const RADIUS: f64 = 8.0;
    let at = |p: LegPoint| leg_vector(leg, p);
    if leg.is_front() {
        // The arc moved inward by the capsules' radius, in short chords from 25 degrees toward
        // the paw (where the paw ball takes over) to 25 toward the knee (0 is rUNSWift's ground
        // point), so that the shell rolls on the floor as the cowling does.
        let centre = ers7::FOREARM_ARC_CENTRE;
        let inner = ers7::FOREARM_ARC_RADIUS - RADIUS;
        let arc = |degrees: f64| {
            let (s, c) = degrees.to_radians().sin_cos();
            at(LegPoint { bend: centre.bend - inner * c, along: centre.along - inner * s })
        };
        let r = RADIUS as f32 * MM;
        let chords = 5;
        (0..chords)
            .map(|k| {
                let from = -25.0 + 50.0 * k as f64 / chords as f64;
                (arc(from), arc(from + 50.0 / chords as f64), r)
            })
            .collect()
    } else {
        let paw = leg.paw();
        let toes = ers7::HIND_TOES;
        let (du, dd) = (toes.bend - paw.bend, toes.along - paw.along);
        let length = du.hypot(dd);
        let end = LegPoint { bend: toes.bend - du / length * RADIUS, along: toes.along - dd / length * RADIUS };
        vec![(at(paw), at(end), RADIUS as f32 * MM)]
    }
}

/// A leg's bodies above its paw as capsules (end, end, radius): the upper leg's in its frame
/// (from the J1/J2 pivot), the lower leg's in the lower leg's (from the knee). They meet only
/// the other legs: without them a front and a hind leg on one side, whose knees point toward
/// each other, pass through each other. Neither meets the floor: the real walks' knees are not
/// known to have touched it, and the paws and shells are what rUNSWift's walks were measured
/// standing on.
pub fn leg_bodies(leg: Leg) -> [(Vector, Vector, f32); 2] {
    let thigh = (leg_vector(leg, ers7::THIGH_TOP), leg_vector(leg, ers7::THIGH_BOTTOM), ers7::THIGH_RADIUS as f32 * MM);
    let shank = (Vector::ZERO, leg_vector(leg, leg.paw()), ers7::SHANK_RADIUS as f32 * MM);
    [thigh, shank]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The vendored rapier's patch (vendor/README.md) factorises the ERS-7's mass matrix along
    /// its DoF tree. Were it to fall back on the dense LU, the robot would walk the same and
    /// its physics cost half as much again, without a word.
    #[test]
    fn the_mass_matrix_is_factorised_along_the_dof_tree_and_the_joints_carry_their_servos() {
        let mut world = World::build(
            Surface::Carpet,
            Pose2 { x_mm: 0.0, y_mm: 0.0, theta_rad: 0.0 },
            SolverSettings::PRODUCTION,
            &ers7::ServoGains::Standard.servos(),
            &BodyVariant::NOMINAL,
        );
        for _ in 0..50 {
            world.step();
        }
        let (multibody, _) =
            world.physics.multibody_joints.get(world.neck_tilt).expect("the neck is a multibody joint");
        assert_eq!(multibody.ndofs(), 20, "a free torso, four legs of three joints, neck and head");
        let root_damping: Vec<f32> = multibody.damping().iter().take(6).copied().collect();
        assert_eq!(root_damping, vec![0.0; 6], "rapier's default damping is off the free torso");
        let j1 = world.physics.multibody_joints.get(world.legs[0].0[0]).and_then(|(m, l)| m.link(l)).unwrap();
        let dof = j1.assembly_id();
        assert_eq!(multibody.armature()[dof], ers7::LEG_ARMATURE as f32);
        assert_eq!(multibody.damping()[dof], ers7::LEG_VISCOUS_FRICTION as f32);
        assert_eq!(multibody.frictions()[dof], ers7::LEG_DRY_FRICTION as f32);
        assert!(
            matches!(multibody.inv_augmented_mass(), MassFactorization::Tree(_)),
            "the ERS-7's mass matrix was factorised densely: is the [patch.crates-io] of vendor/rapier3d in effect?"
        );
    }
}
