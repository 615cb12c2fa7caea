//! An evaluation run's job and its outcome: what a coordinator asks of a worker and what comes
//! back. Both travel in bincode inside the job messages and as JSON on the live streams.

use crate::body::BodyVariant;
use crate::client_to_robot::Surface;
use crate::gait_params::GaitParams;
use serde::{Deserialize, Serialize};

/// What to evaluate: one individual of each population (the same one twice with a single
/// population), and the noise seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Job {
    pub forward_gait: GaitParams,
    pub backward_gait: GaitParams,
    pub seed: u64,
    pub surface: Surface,
    /// Two populations: the backward individual is scored even when the forward one aborts
    /// (the robot is put at the backward part's start), since it is a different individual.
    #[serde(default)]
    pub always_run_backward: bool,
    /// The robot's body for this job (robust evaluation draws one per job; nominal otherwise).
    #[serde(default)]
    pub body: BodyVariant,
}

/// Every term of the paper's fitness for one part, and the fitness they make.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Terms {
    pub xdot_mm_s: f64,
    pub dy_mm: f64,
    pub dphi_rad: f64,
    /// The vertical vibration, in the unit of the scoring's `Vibration` measure (by default
    /// the accelerometer's standard deviation in OPEN-R's 1e-6 m/s^2). Stores written before
    /// protocol 7 call it `zddot_mm2_s4`, a variance in (mm/s^2)^2.
    #[serde(alias = "zddot_mm2_s4")]
    pub zddot: f64,
    pub p_blind: f64,
    pub fitness: f64,
    pub frames: u64,
    pub seconds: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PartName {
    Forward,
    Backward,
}

/// Why, where and when a run stopped early.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Abort {
    pub part: PartName,
    pub at_s: f64,
    pub reason: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    pub forward: Terms,
    /// `None` when the run was aborted in the forward part and the backward part not run.
    pub backward: Option<Terms>,
    /// forward_weight * forward + (1 - forward_weight) * backward; an aborted part counts as
    /// measured until the abort, a part never reached as the abort threshold.
    pub combined: f64,
    /// The first abort (the backward part may still have run after a forward abort).
    pub aborted: Option<Abort>,
    pub frames: u64,
    pub simulated_s: f64,
    pub wall_s: f64,
}

impl Outcome {
    /// Whether every number in it is finite: a result with NaN in it is refused, not stored.
    pub fn is_finite(&self) -> bool {
        let terms_finite = |t: &Terms| {
            [t.xdot_mm_s, t.dy_mm, t.dphi_rad, t.zddot, t.p_blind, t.fitness, t.seconds].iter().all(|v| v.is_finite())
        };
        terms_finite(&self.forward)
            && self.backward.as_ref().is_none_or(terms_finite)
            && self.combined.is_finite()
            && self.simulated_s.is_finite()
            && self.wall_s.is_finite()
            && self.aborted.as_ref().is_none_or(|a| a.at_s.is_finite())
    }
}
