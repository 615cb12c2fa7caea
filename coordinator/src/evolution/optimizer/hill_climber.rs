//! An evolutionary hill climber, (1 + lambda) with a line search, after the NUbots' gait
//! learning on the ERS-7: each generation `children` mutations of the parent (every gene moved
//! by a normal step of `sigma`, in the genes' unit cube); the best child replaces the parent
//! if it scored higher. After an improvement, one child of the next generation goes as far
//! again in the same direction. Sigma follows the one-fifth success rule: it grows when more
//! than a fifth of the children beat their parent, and shrinks when fewer do.
//!
//! The parent is evaluated again each generation with its children, and its fitness is the mean
//! of all its evaluations. Without that (`reevaluate_parent: false`), one lucky evaluation
//! makes a parent no child beats: on the course's noise the climber then stops, its sigma
//! falling to the floor within a few dozen generations.

use super::unit_cube::{self, Point};
use crate::evolution::generation::{GenerationError, Individual, Origin, Population};
use gaitfarm_protocol::GaitParams;
use rand::Rng;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HillClimberSettings {
    /// Children per generation (lambda).
    pub children: usize,
    /// The first mutation step, as a share of each gene's range.
    pub sigma: f64,
    /// Evaluate the parent again each generation and judge it by its mean.
    pub reevaluate_parent: bool,
}

impl Default for HillClimberSettings {
    fn default() -> Self {
        Self { children: 5, sigma: 0.02, reevaluate_parent: true }
    }
}

/// Sigma's range: below it the climber has stalled, above it steps are leaps.
const SIGMA_RANGE: (f64, f64) = (1e-3, 0.3);

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HillClimber {
    settings: HillClimberSettings,
    sigma: f64,
}

impl HillClimber {
    /// The known set as the parent and its first children.
    pub fn start(settings: HillClimberSettings, known: GaitParams, rng: &mut impl Rng) -> (Self, Population) {
        let climber = Self { settings, sigma: settings.sigma };
        let mut made = vec![(known, Origin::Known)];
        // The known set is individual 0 of the first population.
        made.extend(climber.children(0, &known, None, rng));
        (climber, Population::first(made))
    }

    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    /// `children` new sets from the parent (`parent_id`, `parent`), the first along `line` (from
    /// the parent before) when there is one.
    fn children(
        &self,
        parent_id: u64,
        parent: &GaitParams,
        line: Option<&Individual>,
        rng: &mut impl Rng,
    ) -> Vec<(GaitParams, Origin)> {
        let centre = unit_cube::to_unit(parent);
        let mut made = Vec::new();
        if let Some(from) = line {
            let start = unit_cube::to_unit(&from.gait);
            let mut point: Point = centre.iter().zip(&start).map(|(c, s)| 2.0 * c - s).collect();
            unit_cube::clamp(&mut point);
            made.push((unit_cube::from_unit(&point), Origin::LineSearch { from: from.id, through: parent_id }));
        }
        while made.len() < self.settings.children {
            let step = unit_cube::standard_normal(rng);
            let mut point: Point = centre.iter().zip(&step).map(|(c, z)| c + self.sigma * z).collect();
            unit_cube::clamp(&mut point);
            made.push((unit_cube::from_unit(&point), Origin::Mutation { parent: parent_id }));
        }
        made
    }

    /// Told the generation (the parent first, then its children): keeps the better and asks
    /// for its children.
    pub fn next(&mut self, evaluated: &Population, rng: &mut impl Rng) -> Result<Population, GenerationError> {
        let ranked = evaluated.ranked()?;
        let parent = &evaluated.individuals[0];
        let parent_fitness = parent.fitness.ok_or(GenerationError::NotEvaluated { id: parent.id })?;
        let children = &evaluated.individuals[1..];
        let successes = children.iter().filter(|c| c.fitness.is_some_and(|f| f > parent_fitness)).count();
        let share = successes as f64 / children.len().max(1) as f64;
        self.sigma = (self.sigma * ((share - 0.2) / 0.8 / 2.0).exp()).clamp(SIGMA_RANGE.0, SIGMA_RANGE.1);
        let best = ranked[0];
        let (kept, line) = if best.id == parent.id { (parent, None) } else { (best, Some(parent)) };
        let made = self.children(kept.id, &kept.gait, line, rng);
        Ok(evaluated.successor(vec![kept.clone()], made))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn it_climbs_toward_the_centre_and_searches_along_each_improvement() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
        let known = unit_cube::from_unit(&[0.2; unit_cube::DIMENSION]);
        let settings = HillClimberSettings { sigma: 0.05, ..HillClimberSettings::default() };
        let (mut climber, mut population) = HillClimber::start(settings, known, &mut rng);
        let tell = |population: &mut Population| {
            for i in population.individuals.iter_mut().filter(|i| i.fitness.is_none()) {
                let d: f64 = unit_cube::to_unit(&i.gait).iter().map(|x| (x - 0.5).powi(2)).sum();
                i.add_fitness(-d);
            }
        };
        tell(&mut population);
        let start = population.individuals[0].fitness.unwrap();
        let mut line_searches = 0;
        for _ in 0..60 {
            population = climber.next(&population, &mut rng).unwrap();
            assert_eq!(population.individuals.len(), 6, "the parent and five children");
            line_searches +=
                population.individuals.iter().filter(|i| matches!(i.origin, Origin::LineSearch { .. })).count();
            tell(&mut population);
        }
        let end = population.individuals[0].fitness.unwrap();
        assert!(end > 0.2 * start, "from {start} to {end}");
        assert!(line_searches > 5, "{line_searches} line searches");
    }
}
