//! The worker's side of an evaluation: localization from the pattern, the run through the course,
//! and the worker process that takes a coordinator's jobs.
//!
//! What a robot can know from its own sensors: first, localization from the bar-code pattern
//! (the paper's section 2.2). [`undistort`] undoes the lens's distortion and the vignetting,
//! [`pattern_detector`] finds the landmark edges in the pixels, [`bearings`] turns them into
//! horizontal directions with the head's joint angles and the accelerometer's gravity,
//! [`resection`] applies the sine theorem, and [`smoothing`] steadies the estimates;
//! [`localizer`] ties them together. The [`course`], the [`controller`] and the [`fitness`]
//! make one [`evaluation`] run through a robot [`link`]; [`job_loop`] takes such runs from a
//! coordinator until the run is finished, and [`serving`] is the worker process around it
//! (claiming a robot, or one job).

// How a run is scored lives in its own crate, which the coordinator shares.
pub use gaitfarm_scoring::{controller, course, fitness};

pub mod arc_measurement;
pub mod backoff;
pub mod bearings;
pub mod evaluation;
#[cfg(feature = "in-process")]
pub mod in_process;
pub mod job_loop;
pub mod link;
pub mod localizer;
pub mod pattern_detector;
pub mod resection;
pub mod serving;
pub mod smoothing;
pub mod undistort;
