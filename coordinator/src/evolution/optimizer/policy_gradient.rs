//! Kohl and Stone's policy gradient ("Policy Gradient Reinforcement Learning for Fast
//! Quadrupedal Locomotion", ICRA 2004) in the genes' unit cube. Each iteration evaluates
//! `perturbations` policies near the current one, each gene of each moved by -epsilon, 0 or
//! +epsilon at random. Per gene, the mean fitness of the three groups estimates the gradient:
//! 0 where leaving the gene alone scored best, else the +epsilon mean less the -epsilon mean.
//! The policy then moves `eta` along that estimate, normalised. The policy itself is never
//! evaluated, as in the paper; the best set evaluated so far is kept.

use super::unit_cube::{self, DIMENSION, Point};
use crate::evolution::generation::{GenerationError, Origin, Population};
use gaitfarm_protocol::GaitParams;
use rand::Rng;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PolicyGradientSettings {
    /// Policies evaluated per iteration (the paper's t = 15).
    pub perturbations: usize,
    /// How far each gene is perturbed, as a share of its range.
    pub epsilon: f64,
    /// How far the policy moves per iteration, as a length in the unit cube (the paper's eta).
    pub eta: f64,
}

impl Default for PolicyGradientSettings {
    fn default() -> Self {
        Self { perturbations: 15, epsilon: 0.03, eta: 0.08 }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyGradient {
    settings: PolicyGradientSettings,
    policy: Point,
    /// Each asked individual's perturbation, -1, 0 or +1 per gene, by id.
    perturbed: Vec<(u64, Vec<i8>)>,
    /// How far the last iteration moved the policy (0 when every gene was best left alone).
    last_step: f64,
}

impl PolicyGradient {
    /// The policy at `known` and the first population: the known set and `perturbations`
    /// policies around it.
    pub fn start(settings: PolicyGradientSettings, known: GaitParams, rng: &mut impl Rng) -> (Self, Population) {
        let mut gradient = Self { settings, policy: unit_cube::to_unit(&known), perturbed: Vec::new(), last_step: 0.0 };
        let mut made = vec![(known, Origin::Known)];
        let signs = gradient.draw_signs(rng);
        made.extend(signs.iter().map(|s| (gradient.perturbation(s), Origin::Perturbation)));
        let population = Population::first(made);
        gradient.perturbed = population.individuals[1..].iter().map(|i| i.id).zip(signs).collect();
        (gradient, population)
    }

    pub fn eta(&self) -> f64 {
        self.settings.eta
    }

    pub fn last_step(&self) -> f64 {
        self.last_step
    }

    fn draw_signs(&self, rng: &mut impl Rng) -> Vec<Vec<i8>> {
        (0..self.settings.perturbations).map(|_| (0..DIMENSION).map(|_| rng.random_range(-1i8..=1)).collect()).collect()
    }

    fn perturbation(&self, signs: &[i8]) -> GaitParams {
        let mut point: Point =
            self.policy.iter().zip(signs).map(|(p, s)| p + f64::from(*s) * self.settings.epsilon).collect();
        unit_cube::clamp(&mut point);
        unit_cube::from_unit(&point)
    }

    /// Told the iteration's fitness: steps the policy and asks the next iteration.
    pub fn next(&mut self, evaluated: &Population, rng: &mut impl Rng) -> Result<Population, GenerationError> {
        let ranked = evaluated.ranked()?;
        let incumbent = ranked[0].clone();
        let fitness_of = |id: u64| evaluated.individuals.iter().find(|i| i.id == id).and_then(|i| i.fitness);
        let mut gradient = vec![0.0; DIMENSION];
        for (gene, slope) in gradient.iter_mut().enumerate() {
            // Sums and counts for -epsilon, 0 and +epsilon.
            let mut groups = [(0.0, 0u32); 3];
            for (id, signs) in &self.perturbed {
                let fitness = fitness_of(*id).ok_or(GenerationError::NotEvaluated { id: *id })?;
                let group = &mut groups[(signs[gene] + 1) as usize];
                group.0 += fitness;
                group.1 += 1;
            }
            if groups.iter().any(|g| g.1 == 0) {
                continue;
            }
            let [minus, zero, plus] = groups.map(|(sum, count)| sum / f64::from(count));
            if !(zero > minus && zero > plus) {
                *slope = plus - minus;
            }
        }
        let length = unit_cube::norm(&gradient);
        let before = self.policy.clone();
        if length > 0.0 {
            for (p, g) in self.policy.iter_mut().zip(&gradient) {
                *p += self.settings.eta * g / length;
            }
            unit_cube::clamp(&mut self.policy);
        }
        let moved: Point = self.policy.iter().zip(&before).map(|(a, b)| a - b).collect();
        self.last_step = unit_cube::norm(&moved);
        let signs = self.draw_signs(rng);
        let made = signs.iter().map(|s| (self.perturbation(s), Origin::Perturbation)).collect();
        let next = evaluated.successor(vec![incumbent], made);
        self.perturbed = next.individuals[1..].iter().map(|i| i.id).zip(signs).collect();
        Ok(next)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn the_policy_climbs_a_slope_gene_by_gene() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let known = unit_cube::from_unit(&[0.3; DIMENSION]);
        let (mut gradient, mut population) = PolicyGradient::start(PolicyGradientSettings::default(), known, &mut rng);
        // Fitness rises with gene 0 and falls with gene 1; the rest do not matter.
        let tell = |population: &mut Population| {
            for i in population.individuals.iter_mut().filter(|i| i.fitness.is_none()) {
                let u = unit_cube::to_unit(&i.gait);
                i.add_fitness(u[0] - u[1]);
            }
        };
        tell(&mut population);
        for _ in 0..5 {
            population = gradient.next(&population, &mut rng).unwrap();
            assert_eq!(population.individuals.len(), 16);
            tell(&mut population);
        }
        assert!(gradient.policy[0] > 0.38 && gradient.policy[1] < 0.22, "policy {:?}", &gradient.policy[..2]);
        assert!((gradient.last_step() - gradient.eta()).abs() < 1e-9, "an unclamped step is eta long");
    }
}
