//! What the run report draws, read from a run's store: the configuration, every individual
//! and how it came to be, every evaluation and every generation's summary.

use anyhow::Context;
use gaitfarm_coordinator::evolution::config::{Populations, RunConfig};
use gaitfarm_coordinator::evolution::generation::Origin;
use gaitfarm_coordinator::evolution::store::Store;
use gaitfarm_protocol::GaitParams;
use gaitfarm_protocol::evaluation::Terms;
use gaitfarm_protocol::run_stream::{CommittedEvaluation, GenerationSummary};
use std::collections::HashMap;
use std::path::Path;

pub struct RunData {
    pub config: RunConfig,
    pub config_json: serde_json::Value,
    pub evaluations: Vec<CommittedEvaluation>,
    pub generations: Vec<GenerationSummary>,
    /// (population, id) -> (gait, origin).
    pub individuals: HashMap<(String, u64), (GaitParams, Origin)>,
}

/// One individual's result in one evaluation: a point of figure 4.
pub struct Point {
    pub generation: u32,
    pub fitness: f64,
    pub origin: Option<Origin>,
}

impl RunData {
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let store = Store::open(path).with_context(|| format!("cannot read the run store {}", path.display()))?;
        let config_json = store.config()?;
        let config: RunConfig =
            serde_json::from_value(config_json.clone()).context("the run's stored configuration cannot be read")?;
        let mut individuals = HashMap::new();
        for population in config.population_names() {
            for record in store.individuals(population)? {
                let gait: GaitParams = serde_json::from_value(record.genes)
                    .with_context(|| format!("individual {} of {population} has unreadable genes", record.id))?;
                let origin: Origin = serde_json::from_value(record.origin)
                    .with_context(|| format!("individual {} of {population} has an unreadable origin", record.id))?;
                individuals.insert((record.population, record.id), (gait, origin));
            }
        }
        Ok(Self {
            config,
            config_json,
            evaluations: store.evaluations_from(1)?,
            generations: store.generations()?,
            individuals,
        })
    }

    pub fn populations(&self) -> &'static [&'static str] {
        self.config.population_names()
    }

    /// The id of `population`'s individual in an evaluation.
    pub fn individual_in(&self, e: &CommittedEvaluation, population: &str) -> u64 {
        if population == "backward" { e.backward_id } else { e.forward_id }
    }

    /// What an evaluation scored for `population`'s individual: its part's terms with two
    /// populations (`None` where that part was not run), the forward part's with one.
    pub fn terms_in(&self, e: &CommittedEvaluation, population: &str) -> Option<Terms> {
        match population {
            "backward" => e.outcome.backward,
            _ => Some(e.outcome.forward),
        }
    }

    /// The fitness an evaluation gave `population`'s individual, as the evolution ranked it.
    pub fn fitness_in(&self, e: &CommittedEvaluation, population: &str) -> f64 {
        match (self.config.populations, population) {
            (Populations::Single, _) => e.outcome.combined,
            (Populations::Two, "backward") => {
                e.outcome.backward.map_or(self.config.scoring.abort_below, |terms| terms.fitness)
            }
            (Populations::Two, _) => e.outcome.forward.fitness,
        }
    }

    /// Every evaluation of `population`, as a point of figure 4.
    pub fn points(&self, population: &str) -> Vec<Point> {
        self.evaluations
            .iter()
            .map(|e| {
                let id = self.individual_in(e, population);
                Point {
                    generation: e.generation,
                    fitness: self.fitness_in(e, population),
                    origin: self.individuals.get(&(population.to_owned(), id)).map(|(_, origin)| *origin),
                }
            })
            .collect()
    }

    /// `population`'s summaries, by generation.
    pub fn summaries(&self, population: &str) -> Vec<&GenerationSummary> {
        let mut summaries: Vec<_> = self.generations.iter().filter(|s| s.population == population).collect();
        summaries.sort_by_key(|s| s.generation);
        summaries
    }

    /// The last evaluation of `id` in `population` committed by the time `summary` was made.
    pub fn evaluation_of(&self, population: &str, id: u64, until_seq: u64) -> Option<&CommittedEvaluation> {
        self.evaluations.iter().rev().find(|e| e.seq <= until_seq && self.individual_in(e, population) == id)
    }

    /// The best individual of `population` at the end, with the evaluation that scored it.
    pub fn best(&self, population: &str) -> Option<(&GenerationSummary, &CommittedEvaluation)> {
        let last = *self.summaries(population).last()?;
        Some((last, self.evaluation_of(population, last.best_id, last.completed_at_seq)?))
    }
}
