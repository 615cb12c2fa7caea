//! The odometry calibration served as jobs: the [`run`] over the 127 boundary points, what it
//! starts from ([`setup`]), its [`store`] of measurements, and the [`board`] the service
//! serves.

pub mod board;
pub mod run;
pub mod setup;
pub mod store;
