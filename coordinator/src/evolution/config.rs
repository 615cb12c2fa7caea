//! A run's configuration: the paper's values as default, every one of them overridable from a
//! JSON file, checked before anything starts.

use super::generation::GaSettings;
use super::optimizer::{Method, OptimizerSettings, SettingError};
use super::robustness::{RangeError, Robustness};
use gaitfarm_protocol::GaitParams;
use gaitfarm_protocol::client_to_robot::Surface;
use gaitfarm_scoring::settings::{Settings, SettingsError};
use serde::{Deserialize, Serialize};

/// One population for each part of the course (the paper's figure 4), or one for both.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Populations {
    /// A forward and a backward population; each run pairs one individual of each and scores
    /// each on its own part.
    Two,
    /// One population scored on the whole run, the forward part weighted more.
    Single,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    pub seed: u64,
    /// Generations evaluated, the first (initial) population included.
    pub generations: u32,
    pub populations: Populations,
    /// What evolves the populations: the paper's GA (with `ga`'s settings) or another
    /// optimizer with its own.
    pub optimizer: OptimizerSettings,
    pub ga: GaSettings,
    /// Evaluate the survivors again every generation and average their fitness (for noisy
    /// evaluations; off in the paper).
    pub reevaluate_survivors: bool,
    pub surface: Surface,
    /// Seconds a worker has for one job before it is leased to another.
    pub lease_s: f64,
    /// How the runs are scored: course, fitness weights, controller, abort threshold.
    pub scoring: Settings,
    /// The parameter set the first population is made from [default: the robot's known gait].
    pub known_gait: Option<GaitParams>,
    /// Each job's robot drawn from these ranges (robust evaluation, the default: its gaits keep
    /// more of their speed on other robots, docs/robot-model.md), or, with `null`, the nominal
    /// robot for every job.
    pub robustness: Option<Robustness>,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            generations: 10,
            populations: Populations::Two,
            optimizer: OptimizerSettings::Ga,
            ga: GaSettings::default(),
            reevaluate_survivors: false,
            surface: Surface::Carpet,
            lease_s: 120.0,
            scoring: Settings::default(),
            known_gait: None,
            robustness: Some(Robustness::default()),
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    #[error("{name} = {value} must be {rule}")]
    Value { name: &'static str, value: f64, rule: &'static str },
    #[error("scoring: {0}")]
    Scoring(#[from] SettingsError),
    #[error(transparent)]
    Optimizer(#[from] SettingError),
    #[error("a budget of {budget} evaluations is less than the first generation's {first}")]
    Budget { budget: u64, first: u64 },
    #[error("known_gait: {0}")]
    KnownGait(#[from] gaitfarm_protocol::ParamError),
    #[error(transparent)]
    Robustness(#[from] RangeError),
}

/// What `gaitfarm farm`'s options and a campaign's runs set over a configuration, applied the
/// same way by both, so that a campaign's run is the run `gaitfarm farm` makes with the same
/// options.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Overrides {
    pub seed: Option<u64>,
    pub generations: Option<u32>,
    pub populations: Option<Populations>,
    /// Another optimizer, with its default settings.
    pub optimizer: Option<Method>,
    /// Robust evaluation on (the configuration's ranges, or the default ones) or off.
    pub robustness: Option<bool>,
    /// Evaluations the run may make: as many whole generations as fit (instead of
    /// `generations`).
    pub budget: Option<u64>,
    pub surface: Option<Surface>,
}

impl Overrides {
    /// These overrides with `later`'s on top.
    pub fn then(self, later: Overrides) -> Overrides {
        Overrides {
            seed: later.seed.or(self.seed),
            generations: later.generations.or(self.generations),
            populations: later.populations.or(self.populations),
            optimizer: later.optimizer.or(self.optimizer),
            robustness: later.robustness.or(self.robustness),
            budget: later.budget.or(self.budget),
            surface: later.surface.or(self.surface),
        }
    }
}

impl RunConfig {
    /// This configuration with `overrides` applied, checked.
    pub fn with_overrides(mut self, overrides: &Overrides) -> Result<Self, ConfigError> {
        self.seed = overrides.seed.unwrap_or(self.seed);
        self.generations = overrides.generations.unwrap_or(self.generations);
        self.populations = overrides.populations.unwrap_or(self.populations);
        self.surface = overrides.surface.unwrap_or(self.surface);
        if let Some(method) = overrides.optimizer.filter(|m| *m != self.optimizer.method()) {
            self.optimizer = OptimizerSettings::default_for(method);
        }
        match overrides.robustness {
            Some(true) => self.robustness = Some(self.robustness.unwrap_or_default()),
            Some(false) => self.robustness = None,
            None => {}
        }
        self.validate()?;
        if let Some(budget) = overrides.budget {
            self.generations = self.generations_within(budget)?;
            self.validate()?;
        }
        Ok(self)
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        let check = |name: &'static str, value: f64, ok: bool, rule: &'static str| {
            if value.is_finite() && ok { Ok(()) } else { Err(ConfigError::Value { name, value, rule }) }
        };
        check("generations", self.generations as f64, (1..=10_000).contains(&self.generations), "1 to 10000")?;
        let size = self.ga.population;
        check("ga.population", size as f64, (4..=1000).contains(&size), "4 to 1000")?;
        let share = self.ga.mutation_share;
        check("ga.mutation_share", share, (0.0..=1.0).contains(&share), "between 0 and 1")?;
        let ops = &self.ga.operators;
        check("ga.operators.gene_rate", ops.gene_rate, (0.0..=1.0).contains(&ops.gene_rate), "between 0 and 1")?;
        check("ga.operators.range", ops.range, (0.0..1.0).contains(&ops.range), "at least 0 and below 1")?;
        let extrapolation = ops.extrapolation;
        check("ga.operators.extrapolation", extrapolation, (0.0..=10.0).contains(&extrapolation), "0 to 10")?;
        check("lease_s", self.lease_s, (1.0..=86_400.0).contains(&self.lease_s), "1 to 86400 seconds")?;
        self.optimizer.validate()?;
        self.scoring.validate()?;
        if let Some(gait) = &self.known_gait {
            gait.validate()?;
        }
        if let Some(ranges) = &self.robustness {
            ranges.validate()?;
        }
        Ok(())
    }

    pub fn known_gait(&self) -> GaitParams {
        self.known_gait.unwrap_or_else(gaitfarm_protocol::known_gait::known_gait)
    }

    /// Population names, as they appear in the store and the streams.
    pub fn population_names(&self) -> &'static [&'static str] {
        match self.populations {
            Populations::Two => &["forward", "backward"],
            Populations::Single => &["single"],
        }
    }

    /// Whether what a generation keeps is evaluated again: asked for the whole run, or by its
    /// optimizer (the hill climber's parent).
    pub fn reevaluates_kept(&self) -> bool {
        self.reevaluate_survivors || self.optimizer.reevaluates_kept()
    }

    /// Jobs of one generation after the first.
    pub fn jobs_per_generation(&self) -> u64 {
        let (kept, made) = self.optimizer.kept_and_made(&self.ga);
        if self.reevaluates_kept() { kept + made } else { made }
    }

    /// Evaluations the whole run makes.
    pub fn expected_evaluations(&self) -> u64 {
        self.optimizer.first_batch(&self.ga) + (self.generations as u64 - 1) * self.jobs_per_generation()
    }

    /// The most generations whose evaluations fit in `budget`.
    pub fn generations_within(&self, budget: u64) -> Result<u32, ConfigError> {
        let first = self.optimizer.first_batch(&self.ga);
        if budget < first {
            return Err(ConfigError::Budget { budget, first });
        }
        let more = (budget - first) / self.jobs_per_generation().max(1);
        Ok(u32::try_from(1 + more).unwrap_or(u32::MAX))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_run_makes_fifty_five_evaluations() {
        let config = RunConfig::default();
        config.validate().unwrap();
        // Ten individuals, then five offspring a generation for nine more: 55 parameter sets
        // per population, as the paper's 50 to 60.
        assert_eq!(config.expected_evaluations(), 55);
    }

    #[test]
    fn a_budget_of_five_hundred_evaluations_in_whole_generations() {
        use super::super::optimizer::{Method, OptimizerSettings};
        // Each first generation, then each later one, in evaluations.
        for (method, first, per, generations) in [
            (Method::Ga, 10, 5, 99),
            (Method::Cmaes, 13, 12, 41),
            (Method::PolicyGradient, 16, 15, 33),
            (Method::HillClimber, 6, 6, 83),
        ] {
            let mut config = RunConfig { optimizer: OptimizerSettings::default_for(method), ..RunConfig::default() };
            config.generations = config.generations_within(500).unwrap();
            assert_eq!(config.generations, generations, "{method:?}");
            assert_eq!(config.expected_evaluations(), first + (generations as u64 - 1) * per, "{method:?}");
            assert!(config.expected_evaluations() <= 500);
        }
        assert!(RunConfig::default().generations_within(9).unwrap_err().to_string().contains("first generation's 10"));
    }

    #[test]
    fn bad_values_are_named() {
        let mut config = RunConfig::default();
        config.ga.operators.gene_rate = f64::NAN;
        assert!(config.validate().unwrap_err().to_string().contains("gene_rate"));
        let config = RunConfig { lease_s: 0.0, ..RunConfig::default() };
        assert!(config.validate().unwrap_err().to_string().contains("lease_s"));
        assert!(serde_json::from_str::<RunConfig>(r#"{"generatoins": 3}"#).is_err(), "a typo is refused");
        let partial: RunConfig = serde_json::from_str(r#"{"generations": 3}"#).unwrap();
        assert_eq!(partial.ga, GaSettings::default());
        assert_eq!(partial.robustness, Some(Robustness::default()), "robust evaluation unless turned off");
        let plain: RunConfig = serde_json::from_str(r#"{"robustness": null}"#).unwrap();
        assert_eq!(plain.robustness, None);
    }
}
