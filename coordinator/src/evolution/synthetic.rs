//! A stand-in evaluation for benchmarks and tests of the coordinator alone: the outcome is a
//! smooth function of the genes plus seeded noise, computed in microseconds, with no robot.
//! It is never used for a real run; it exists so that the coordinator's own cost and its
//! bookkeeping can be measured and checked without the physics.

use gaitfarm_protocol::GaitParams;
use gaitfarm_protocol::evaluation::{Job, Outcome, Terms};

/// How far a parameter set is from the middle of its bounds, 0 at the middle.
fn distance_from_middle(gait: &GaitParams) -> f64 {
    use gaitfarm_protocol::gait_params::GENE_BOUNDS;
    gait.genes().iter().zip(GENE_BOUNDS).map(|(g, (lo, hi))| ((g - 0.5 * (lo + hi)) / (hi - lo)).powi(2)).sum()
}

fn terms(fitness: f64) -> Terms {
    Terms {
        xdot_mm_s: fitness,
        dy_mm: 0.0,
        dphi_rad: 0.0,
        zddot: 5e5,
        p_blind: 0.0,
        fitness,
        frames: 300,
        seconds: 10.0,
    }
}

/// The synthetic outcome of a job: each part scores 100 minus 100 times its gait's squared
/// distance from the middle of the bounds, plus up to +-1 of noise from the job's seed.
pub fn synthetic_outcome(job: &Job) -> Outcome {
    let noise = (job.seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
    let forward = 100.0 - 100.0 * distance_from_middle(&job.forward_gait) + noise;
    let backward = 100.0 - 100.0 * distance_from_middle(&job.backward_gait) - noise;
    Outcome {
        forward: terms(forward),
        backward: Some(terms(backward)),
        combined: (2.0 * forward + backward) / 3.0,
        aborted: None,
        frames: 600,
        simulated_s: 20.0,
        wall_s: 0.0,
    }
}
