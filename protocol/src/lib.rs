//! Everything that crosses a gaitfarm process boundary: the messages, the zenoh key expressions
//! they travel on, the one codec that turns them into bytes, and the connection arguments every
//! role shares.
//!
//! Messages are grouped by direction (`client_to_robot`, `robot_to_client`); the types they carry
//! (gait parameters, walk requests, sensor frames) live in modules of their own.

pub mod client_to_robot;
pub mod codec;
pub mod connect;
pub mod gait_params;
pub mod ids;
pub mod keys;
pub mod robot_to_client;
pub mod sensors;
pub mod walk;

pub use codec::{CodecError, decode, encode};
pub use gait_params::{GaitParams, ParamError};
pub use ids::{ClientId, IdError, RobotId};
pub use walk::{HeadRequest, WalkRequest};
