//! The Sony Aibo ERS-7 apart from its physics: what a worker that drives a robot, simulated or
//! real, must know of it.
//!
//! [`ers7`] holds the robot's dimensions, joint limits and speeds;
//! [`kinematics`] places the legs and the head camera; [`lens`] is the camera's optics and
//! [`camera`] renders what it sees of the [`pattern`], the bar code the robot localizes
//! from; [`client`] drives one robot over zenoh. `gaitfarm-robot-sim` adds the body in
//! rapier3d and the walking engine.

pub mod camera;
pub mod client;
pub mod ers7;
pub mod kinematics;
pub mod lens;
pub mod pattern;
