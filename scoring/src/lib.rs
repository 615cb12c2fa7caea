//! How an evaluation run is judged, apart from any robot.
//!
//! The [`course`] the robot races, the
//! [`controller`] that steers it toward where the target will be 0.85 s later, the paper's
//! [`fitness`] F(P), and the [`settings`] that hold them. The worker runs them against a robot;
//! the coordinator only keeps and checks the settings, so it needs no robot to do so.

pub mod controller;
pub mod course;
pub mod fitness;
pub mod settings;
