//! The evaluation jobs of a generation: which individuals run together, what the job is
//! called, and its seed. A job's seed comes from the run's seed, the generation and the
//! individuals alone, so that its result does not depend on which worker ran it or how often
//! it was retried.

use super::config::{Populations, RunConfig};
use super::generation::{Individual, Population};
use gaitfarm_protocol::evaluation::Job;

/// One job of a generation.
#[derive(Debug, Clone, PartialEq)]
pub struct JobSpec {
    pub job_id: String,
    pub generation: u32,
    pub forward_id: u64,
    /// The same as `forward_id` with a single population.
    pub backward_id: u64,
    pub job: Job,
}

/// splitmix64's finaliser: a bijective mix of 64 bits.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

pub fn job_seed(run_seed: u64, generation: u32, forward_id: u64, backward_id: u64) -> u64 {
    [generation as u64, forward_id, backward_id]
        .iter()
        .fold(mix(run_seed), |seed, part| mix(seed ^ mix(part.wrapping_add(0x9e37_79b9_7f4a_7c15))))
}

/// Who needs evaluating this generation: the unevaluated (the offspring, or everyone in the
/// first generation), or everyone when survivors are evaluated again.
fn to_evaluate<'a>(population: &'a Population, config: &RunConfig) -> Vec<&'a Individual> {
    let everyone = config.reevaluates_kept();
    population.individuals.iter().filter(|i| everyone || i.fitness.is_none()).collect()
}

/// The jobs of the populations' current generation, in a fixed order. With two populations
/// the k-th individual to evaluate of each is paired with the k-th of the other.
pub fn generation_jobs(populations: &[Population], config: &RunConfig) -> Vec<JobSpec> {
    let generation = populations[0].generation;
    let make = |forward: &Individual, backward: &Individual, job_id: String| JobSpec {
        job_id,
        generation,
        forward_id: forward.id,
        backward_id: backward.id,
        job: {
            let seed = job_seed(config.seed, generation, forward.id, backward.id);
            Job {
                forward_gait: forward.gait,
                backward_gait: backward.gait,
                seed,
                surface: config.surface,
                always_run_backward: config.populations == Populations::Two,
                body: config.robustness.map(|ranges| ranges.draw(seed)).unwrap_or_default(),
            }
        },
    };
    match config.populations {
        Populations::Two => to_evaluate(&populations[0], config)
            .into_iter()
            .zip(to_evaluate(&populations[1], config))
            .map(|(f, b)| make(f, b, format!("g{generation}-f{}-b{}", f.id, b.id)))
            .collect(),
        Populations::Single => to_evaluate(&populations[0], config)
            .into_iter()
            .map(|i| make(i, i, format!("g{generation}-i{}", i.id)))
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robust_evaluation_gives_each_job_the_body_its_seed_draws() {
        use super::super::generation::Population;
        use super::super::robustness::Robustness;
        use gaitfarm_protocol::known_gait::known_gait;
        use rand::SeedableRng;
        let plain = RunConfig { robustness: None, ..RunConfig::default() };
        let robust = RunConfig::default();
        assert_eq!(robust.robustness, Some(Robustness::default()), "robust evaluation is the default");
        let populations = |config: &RunConfig| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(config.seed);
            (0..2)
                .map(|_| Population::initial(known_gait(), &config.ga, &mut rng).unwrap())
                .collect::<Vec<Population>>()
        };
        let plain_jobs = generation_jobs(&populations(&plain), &plain);
        assert!(plain_jobs.iter().all(|j| j.job.body.is_nominal()));
        let robust_jobs = generation_jobs(&populations(&robust), &robust);
        assert_eq!(robust_jobs.len(), plain_jobs.len());
        for (spec, again) in robust_jobs.iter().zip(generation_jobs(&populations(&robust), &robust)) {
            assert_eq!(spec.job.body, Robustness::default().draw(spec.job.seed));
            assert_eq!(spec.job.body, again.job.body, "the same job, the same body");
            assert!(!spec.job.body.is_nominal());
        }
    }

    #[test]
    fn seeds_differ_for_every_part_of_the_key() {
        let base = job_seed(1, 0, 3, 4);
        assert_eq!(base, job_seed(1, 0, 3, 4));
        for other in [job_seed(2, 0, 3, 4), job_seed(1, 1, 3, 4), job_seed(1, 0, 4, 3), job_seed(1, 0, 3, 5)] {
            assert_ne!(base, other);
        }
    }
}
