//! What gaitfarm's processes say to each other: the messages, the zenoh keys they travel on, and
//! the one codec that turns them into bytes.
//!
//! Messages are grouped by direction (`client_to_robot`, `robot_to_client`,
//! `worker_to_coordinator`, `coordinator_to_worker`); the types they carry (gait parameters,
//! walk requests, sensor frames, jobs and outcomes) live in modules of their own, and
//! `run_stream` holds what a coordinator publishes in JSON.

pub mod body;
pub mod calibration;
pub mod client_to_robot;
pub mod codec;
pub mod coordinator_to_worker;
pub mod evaluation;
pub mod eye;
pub mod gait_params;
pub mod ids;
pub mod keys;
pub mod known_gait;
pub mod measurement;
pub mod robot_to_client;
pub mod run_stream;
pub mod sensors;
pub mod walk;
pub mod walk_polar;
pub mod worker_to_coordinator;

pub use codec::{CodecError, decode, encode};
pub use gait_params::{GaitParams, ParamError};
pub use ids::{CampaignId, ClientId, IdError, RobotId, RunId};
pub use walk::{HeadRequest, WalkRequest};
