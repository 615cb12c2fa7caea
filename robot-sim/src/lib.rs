//! A simulated Sony Aibo ERS-7 served over zenoh: the paper's walking engine driving a rapier3d
//! body that carries the head camera.
//!
//! Data flows top-down: a walk request enters the [`gait`] engine, which limits it to what the
//! legs can reach ([`step_limits`]) and uses [`wheel`], [`rhomboid`] and [`kinematics`] to make
//! joint targets; [`actuators`] drive each joint's motor toward them as the ERS-7's servos do,
//! late where a target is too far; [`world`] steps the physics; [`camera`] renders the [`pattern`] through the ERS-7's
//! optics ([`lens`]); [`robot`] ties one robot together; [`pipeline`] steps it as a controller
//! across a link does (targets take effect a frame later); [`server`] serves robots over zenoh.
//! [`real_walks`] are other teams' walks, driving the same body joint by joint.

// The robot apart from its physics is a crate of its own, which the worker shares.
pub use gaitfarm_robot::{camera, client, ers7, kinematics, lens, pattern};

pub mod actuators;
pub mod foot_path;
pub mod gait;
pub mod motion;
pub mod pipeline;
pub mod real_walks;
pub mod rhomboid;
pub mod robot;
pub mod server;
pub mod special_gaits;
pub mod step_limits;
pub mod surface;
pub mod wheel;
pub mod world;
