//! How closely the simulated ERS-7 matches a real one, and what the evolution's sets do on it.
//!
//! Other teams' real walks, top speeds at every step period, localization against the paper's
//! errors, the rectangle on odometry, the production solver against a fine reference, and
//! evolved sets raced again on fresh seeds and on other robots. Run as `gaitfarm bench NAME`;
//! docs/benchmarks.md has the figures.
//!
//! Each benchmark's robots are worlds of their own, so they run side by side on every core
//! (rayon's pool; `RAYON_NUM_THREADS` gives it fewer) and come back in order: the numbers are
//! the same on one thread as on many (tests/threads.rs).

pub mod body_args;
pub mod fidelity;
pub mod localization;
pub mod median;
pub mod period_sweep;
pub mod real_walks;
pub mod rectangle;
pub mod reevaluate;
pub mod top_speeds;
pub mod transfer;
pub mod vibration;
