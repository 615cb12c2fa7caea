//! A population and its step from one generation to the next (the paper's section 2.4): ten
//! individuals, the known set and nine mutations of it to start; each generation the worse
//! half is replaced by offspring of the better half, 40 % made by mutation and 60 % by
//! recombination. Every individual records its parents and the operator that made it.

use super::operators::{OperatorSettings, mutate, recombine};
use gaitfarm_protocol::GaitParams;
use rand::Rng;
use rand::seq::IndexedRandom;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GaSettings {
    pub population: usize,
    /// Share of the offspring made by mutation; the rest by recombination.
    pub mutation_share: f64,
    pub operators: OperatorSettings,
}

impl Default for GaSettings {
    fn default() -> Self {
        Self { population: 10, mutation_share: 0.4, operators: OperatorSettings::default() }
    }
}

/// How an individual came to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Origin {
    /// The known parameter set the run starts from.
    Known,
    Mutation {
        parent: u64,
    },
    Recombination {
        better: u64,
        worse: u64,
    },
    /// Drawn from CMA-ES's search distribution.
    Sample,
    /// The policy gradient's policy with each gene moved by -epsilon, 0 or +epsilon.
    Perturbation,
    /// The hill climber's line search: as far again beyond `through` as it lies from `from`.
    LineSearch {
        from: u64,
        through: u64,
    },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Individual {
    pub id: u64,
    pub gait: GaitParams,
    pub origin: Origin,
    /// `None` until evaluated; with re-evaluation, the mean over `evaluations` runs.
    pub fitness: Option<f64>,
    #[serde(default)]
    pub evaluations: u32,
}

impl Individual {
    /// Adds one evaluation's fitness to the running mean.
    pub fn add_fitness(&mut self, fitness: f64) {
        let n = self.evaluations as f64;
        self.fitness = Some(self.fitness.map_or(fitness, |mean| (mean * n + fitness) / (n + 1.0)));
        self.evaluations += 1;
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GenerationError {
    #[error("individual {id} has not been evaluated yet")]
    NotEvaluated { id: u64 },
    #[error("a population needs at least 4 individuals, got {0}")]
    TooSmall(usize),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Population {
    pub generation: u32,
    pub individuals: Vec<Individual>,
    next_id: u64,
}

impl Population {
    /// The known set and `population - 1` mutations of it.
    pub fn initial(known: GaitParams, settings: &GaSettings, rng: &mut impl Rng) -> Result<Self, GenerationError> {
        if settings.population < 4 {
            return Err(GenerationError::TooSmall(settings.population));
        }
        let mut made = vec![(known, Origin::Known)];
        for _ in 1..settings.population {
            made.push((mutate(&known, &settings.operators, rng), Origin::Mutation { parent: 0 }));
        }
        Ok(Self::first(made))
    }

    /// A first population of `made`, numbered from 0.
    pub fn first(made: Vec<(GaitParams, Origin)>) -> Self {
        let individuals: Vec<Individual> = made
            .into_iter()
            .zip(0..)
            .map(|((gait, origin), id)| Individual { id, gait, origin, fitness: None, evaluations: 0 })
            .collect();
        Self { generation: 0, next_id: individuals.len() as u64, individuals }
    }

    /// The next generation: `kept` as they are, then `made`, unevaluated and numbered on.
    pub fn successor(&self, kept: Vec<Individual>, made: Vec<(GaitParams, Origin)>) -> Self {
        let mut individuals = kept;
        let mut next_id = self.next_id;
        for (gait, origin) in made {
            individuals.push(Individual { id: next_id, gait, origin, fitness: None, evaluations: 0 });
            next_id += 1;
        }
        Self { generation: self.generation + 1, individuals, next_id }
    }

    /// The individuals from best to worst; all must be evaluated.
    pub fn ranked(&self) -> Result<Vec<&Individual>, GenerationError> {
        let mut ranked = Vec::with_capacity(self.individuals.len());
        for individual in &self.individuals {
            if individual.fitness.is_none() {
                return Err(GenerationError::NotEvaluated { id: individual.id });
            }
            ranked.push(individual);
        }
        // Ties go to the older individual, so the order never depends on anything but the data.
        ranked.sort_by(|a, b| {
            b.fitness
                .unwrap_or(f64::NEG_INFINITY)
                .total_cmp(&a.fitness.unwrap_or(f64::NEG_INFINITY))
                .then(a.id.cmp(&b.id))
        });
        Ok(ranked)
    }

    /// The next generation: the better half survives with its fitness; the worse half is
    /// replaced by unevaluated offspring of the better half.
    pub fn next(&self, settings: &GaSettings, rng: &mut impl Rng) -> Result<Self, GenerationError> {
        let ranked = self.ranked()?;
        let keep = ranked.len() - ranked.len() / 2;
        let survivors: Vec<Individual> = ranked[..keep].iter().map(|i| (*i).clone()).collect();
        let offspring_count = ranked.len() - keep;
        let mutations = (offspring_count as f64 * settings.mutation_share).round() as usize;
        let mut made = Vec::with_capacity(offspring_count);
        for k in 0..offspring_count {
            let (gait, origin) = if k < mutations {
                let parent = survivors.choose(rng).unwrap_or_else(|| unreachable!("at least two survivors"));
                (mutate(&parent.gait, &settings.operators, rng), Origin::Mutation { parent: parent.id })
            } else {
                let pair: Vec<&Individual> = survivors.choose_multiple(rng, 2).collect();
                // The survivors are ranked, so the one listed first is the better.
                let (a, b) = (pair[0], pair[1]);
                let (better, worse) =
                    if survivors.iter().position(|s| s.id == a.id) < survivors.iter().position(|s| s.id == b.id) {
                        (a, b)
                    } else {
                        (b, a)
                    };
                (
                    recombine(&better.gait, &worse.gait, &settings.operators, rng),
                    Origin::Recombination { better: better.id, worse: worse.id },
                )
            };
            made.push((gait, origin));
        }
        Ok(self.successor(survivors, made))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gaitfarm_protocol::gait_params::GENE_BOUNDS;
    use rand::SeedableRng;

    fn known() -> GaitParams {
        GaitParams::from_genes(&GENE_BOUNDS.map(|(lo, hi)| 0.5 * (lo + hi))).unwrap()
    }

    fn evaluated(mut population: Population, rng: &mut impl Rng) -> Population {
        for individual in &mut population.individuals {
            individual.fitness.get_or_insert_with(|| rng.random_range(0.0..100.0));
        }
        population
    }

    #[test]
    fn the_first_population_is_the_known_set_and_nine_mutations() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let population = Population::initial(known(), &GaSettings::default(), &mut rng).unwrap();
        assert_eq!(population.individuals.len(), 10);
        assert_eq!(population.individuals[0].origin, Origin::Known);
        assert!(population.individuals[1..].iter().all(|i| i.origin == Origin::Mutation { parent: 0 }));
    }

    #[test]
    fn the_worse_half_is_replaced_forty_sixty_by_offspring_of_the_better_half() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let settings = GaSettings::default();
        let mut population = evaluated(Population::initial(known(), &settings, &mut rng).unwrap(), &mut rng);
        let (mut mutations, mut recombinations) = (0, 0);
        for _ in 0..200 {
            let better: Vec<u64> = population.ranked().unwrap()[..5].iter().map(|i| i.id).collect();
            let next = population.next(&settings, &mut rng).unwrap();
            assert_eq!(next.individuals.len(), 10);
            // The better half survives, fitness and all.
            for id in &better {
                assert!(next.individuals.iter().any(|i| i.id == *id && i.fitness.is_some()));
            }
            for child in next.individuals.iter().filter(|i| i.fitness.is_none()) {
                match child.origin {
                    Origin::Mutation { parent } => {
                        assert!(better.contains(&parent));
                        mutations += 1;
                    }
                    Origin::Recombination { better: b, worse: w } => {
                        assert!(better.contains(&b) && better.contains(&w) && b != w);
                        let rank = |id| better.iter().position(|x| *x == id);
                        assert!(rank(b) < rank(w), "the better parent is listed first");
                        recombinations += 1;
                    }
                    other => panic!("the GA's offspring cannot be {other:?}"),
                }
            }
            population = evaluated(next, &mut rng);
        }
        // Five offspring a generation: two by mutation, three by recombination.
        assert_eq!((mutations, recombinations), (400, 600));
    }

    #[test]
    fn the_same_seed_gives_the_same_populations() {
        let run = |seed| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let settings = GaSettings::default();
            let mut population = evaluated(Population::initial(known(), &settings, &mut rng).unwrap(), &mut rng);
            for _ in 0..5 {
                population = evaluated(population.next(&settings, &mut rng).unwrap(), &mut rng);
            }
            population
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
    }

    #[test]
    fn an_unevaluated_population_cannot_advance() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let population = Population::initial(known(), &GaSettings::default(), &mut rng).unwrap();
        assert!(matches!(
            population.next(&GaSettings::default(), &mut rng),
            Err(GenerationError::NotEvaluated { id: 0 })
        ));
        let tiny = GaSettings { population: 2, ..GaSettings::default() };
        assert!(Population::initial(known(), &tiny, &mut rng).is_err());
    }
}
