//! The optimizers a run may evolve its populations with, all in the ask-and-tell shape. A
//! population's unevaluated individuals are the batch an optimizer asks to have evaluated;
//! each result is told as that individual's fitness ([`Individual::add_fitness`]); once the
//! whole batch is told, [`Optimizer::next`] turns the evaluated population into the next.
//! What a generation keeps carries its fitness with it (the GA's better half, the others' best
//! set so far), so that each generation's summary ranks the best set found. Every optimizer
//! keeps the genes within their bounds, and each population (forward, backward) has an
//! optimizer of its own.
//!
//! - `ga`: the paper's genetic algorithm (section 2.4), [`Population::next`];
//! - `cmaes`: CMA-ES, the default for such black-box problems today ([`cmaes`]);
//! - `policy-gradient`: Kohl and Stone's (2004) on the ERS-210 ([`policy_gradient`]);
//! - `hill-climber`: evolutionary hill climbing with a line search, as the NUbots' ([`hill_climber`]).
//!
//! An optimizer draws from the run's one random generator, and only between generations, so
//! the run stays a function of its seed.

pub mod cmaes;
pub mod hill_climber;
pub mod policy_gradient;
pub mod unit_cube;

use super::generation::{GaSettings, GenerationError, Population};
use cmaes::{Cmaes, CmaesSettings};
use gaitfarm_protocol::GaitParams;
use hill_climber::{HillClimber, HillClimberSettings};
use policy_gradient::{PolicyGradient, PolicyGradientSettings};
use rand::Rng;
use serde::{Deserialize, Serialize};

#[cfg(doc)]
use super::generation::Individual;

/// The optimizers by name, as `--optimizer` takes them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// The paper's genetic algorithm
    Ga,
    /// CMA-ES
    Cmaes,
    /// Kohl and Stone's policy gradient
    PolicyGradient,
    /// A (1 + lambda) hill climber with a line search
    HillClimber,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Ga => "ga",
            Method::Cmaes => "cmaes",
            Method::PolicyGradient => "policy-gradient",
            Method::HillClimber => "hill-climber",
        }
    }
}

/// Which optimizer a run uses, with its settings (the GA's are the run's `ga`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "method", rename_all = "kebab-case")]
pub enum OptimizerSettings {
    #[default]
    Ga,
    Cmaes(CmaesSettings),
    PolicyGradient(PolicyGradientSettings),
    HillClimber(HillClimberSettings),
}

/// What a setting must be, when it is not.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("optimizer.{name} = {value} must be {rule}")]
pub struct SettingError {
    pub name: &'static str,
    pub value: f64,
    pub rule: &'static str,
}

impl OptimizerSettings {
    /// `method` with its default settings.
    pub fn default_for(method: Method) -> Self {
        match method {
            Method::Ga => Self::Ga,
            Method::Cmaes => Self::Cmaes(CmaesSettings::default()),
            Method::PolicyGradient => Self::PolicyGradient(PolicyGradientSettings::default()),
            Method::HillClimber => Self::HillClimber(HillClimberSettings::default()),
        }
    }

    pub fn method(&self) -> Method {
        match self {
            Self::Ga => Method::Ga,
            Self::Cmaes(_) => Method::Cmaes,
            Self::PolicyGradient(_) => Method::PolicyGradient,
            Self::HillClimber(_) => Method::HillClimber,
        }
    }

    pub fn validate(&self) -> Result<(), SettingError> {
        let check = |name, value: f64, ok: bool, rule| {
            if value.is_finite() && ok { Ok(()) } else { Err(SettingError { name, value, rule }) }
        };
        let count = |name, n: usize, low: usize| check(name, n as f64, (low..=1000).contains(&n), "a count up to 1000");
        let share = |name, v: f64| check(name, v, v > 0.0 && v <= 1.0, "above 0 and at most 1");
        match self {
            Self::Ga => Ok(()),
            Self::Cmaes(s) => {
                count("population", s.population, 4)?;
                share("sigma", s.sigma)
            }
            Self::PolicyGradient(s) => {
                count("perturbations", s.perturbations, 3)?;
                share("epsilon", s.epsilon)?;
                share("eta", s.eta)
            }
            Self::HillClimber(s) => {
                count("children", s.children, 1)?;
                share("sigma", s.sigma)
            }
        }
    }

    /// Individuals of the first generation, all evaluated.
    pub fn first_batch(&self, ga: &GaSettings) -> u64 {
        let (kept, made) = self.kept_and_made(ga);
        kept + made
    }

    /// Whether the optimizer has what it keeps evaluated again each generation, whatever the
    /// run's `reevaluate_survivors`.
    pub fn reevaluates_kept(&self) -> bool {
        matches!(self, Self::HillClimber(s) if s.reevaluate_parent)
    }

    /// Individuals a later generation keeps (evaluated already) and makes (to evaluate).
    pub fn kept_and_made(&self, ga: &GaSettings) -> (u64, u64) {
        match self {
            Self::Ga => {
                let made = ga.population as u64 / 2;
                (ga.population as u64 - made, made)
            }
            Self::Cmaes(s) => (1, s.population as u64),
            Self::PolicyGradient(s) => (1, s.perturbations as u64),
            Self::HillClimber(s) => (1, s.children as u64),
        }
    }
}

/// One population's optimizer with its state: everything that must be stored to go on
/// exactly where it was.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "method", rename_all = "kebab-case")]
pub enum Optimizer {
    Ga(GaSettings),
    Cmaes(Cmaes),
    PolicyGradient(PolicyGradient),
    HillClimber(HillClimber),
}

impl Optimizer {
    /// A new optimizer and its first population, made from the known set.
    pub fn start(
        settings: &OptimizerSettings,
        ga: &GaSettings,
        known: GaitParams,
        rng: &mut impl Rng,
    ) -> Result<(Self, Population), GenerationError> {
        Ok(match *settings {
            OptimizerSettings::Ga => (Self::Ga(*ga), Population::initial(known, ga, rng)?),
            OptimizerSettings::Cmaes(s) => {
                let (cmaes, population) = Cmaes::start(s, known, rng);
                (Self::Cmaes(cmaes), population)
            }
            OptimizerSettings::PolicyGradient(s) => {
                let (gradient, population) = PolicyGradient::start(s, known, rng);
                (Self::PolicyGradient(gradient), population)
            }
            OptimizerSettings::HillClimber(s) => {
                let (climber, population) = HillClimber::start(s, known, rng);
                (Self::HillClimber(climber), population)
            }
        })
    }

    /// Told the whole batch (every individual of `evaluated` has its fitness): the next
    /// population, its new individuals unevaluated.
    pub fn next(&mut self, evaluated: &Population, rng: &mut impl Rng) -> Result<Population, GenerationError> {
        match self {
            Self::Ga(settings) => evaluated.next(settings, rng),
            Self::Cmaes(cmaes) => cmaes.next(evaluated, rng),
            Self::PolicyGradient(gradient) => gradient.next(evaluated, rng),
            Self::HillClimber(climber) => climber.next(evaluated, rng),
        }
    }

    pub fn method(&self) -> Method {
        match self {
            Self::Ga(_) => Method::Ga,
            Self::Cmaes(_) => Method::Cmaes,
            Self::PolicyGradient(_) => Method::PolicyGradient,
            Self::HillClimber(_) => Method::HillClimber,
        }
    }

    /// What the optimizer is at, for people to watch: CMA-ES's and the hill climber's step
    /// sizes, the policy gradient's step and how far it last moved (shares of the genes'
    /// ranges); nothing for the GA, whose operators do not change.
    pub fn state_values(&self) -> Vec<(&'static str, f64)> {
        match self {
            Self::Ga(_) => Vec::new(),
            Self::Cmaes(cmaes) => vec![("sigma", cmaes.sigma())],
            Self::PolicyGradient(gradient) => vec![("eta", gradient.eta()), ("last_step", gradient.last_step())],
            Self::HillClimber(climber) => vec![("sigma", climber.sigma())],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn settings_read_from_json_by_method_and_bad_ones_are_named() {
        let s: OptimizerSettings = serde_json::from_str(r#"{"method": "cmaes", "sigma": 0.05}"#).unwrap();
        assert_eq!(s, OptimizerSettings::Cmaes(CmaesSettings { sigma: 0.05, ..CmaesSettings::default() }));
        let s: OptimizerSettings = serde_json::from_str(r#"{"method": "policy-gradient"}"#).unwrap();
        assert_eq!(s, OptimizerSettings::default_for(Method::PolicyGradient));
        assert!(serde_json::from_str::<OptimizerSettings>(r#"{"method": "cmaes", "sigmaa": 1}"#).is_err());
        assert!(serde_json::from_str::<OptimizerSettings>(r#"{"method": "annealing"}"#).is_err());
        let bad = OptimizerSettings::HillClimber(HillClimberSettings { sigma: f64::NAN, ..Default::default() });
        assert!(bad.validate().unwrap_err().to_string().contains("optimizer.sigma"));
    }

    #[test]
    fn every_optimizer_asks_the_same_number_each_generation_and_keeps_the_genes_in_bounds() {
        let ga = GaSettings::default();
        for method in [Method::Ga, Method::Cmaes, Method::PolicyGradient, Method::HillClimber] {
            let settings = OptimizerSettings::default_for(method);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
            let known = gaitfarm_protocol::known_gait::known_gait();
            let (mut optimizer, mut population) = Optimizer::start(&settings, &ga, known, &mut rng).unwrap();
            assert_eq!(population.individuals.len() as u64, settings.first_batch(&ga), "{method:?}");
            let (kept, made) = settings.kept_and_made(&ga);
            for generation in 0..20 {
                for (k, individual) in population.individuals.iter_mut().enumerate() {
                    assert!(individual.gait.validate().is_ok(), "{method:?}");
                    if individual.fitness.is_none() {
                        individual.add_fitness(((k * 7 + generation * 3) % 11) as f64);
                    }
                }
                population = optimizer.next(&population, &mut rng).unwrap();
                let asked = population.individuals.iter().filter(|i| i.fitness.is_none()).count() as u64;
                assert_eq!((population.individuals.len() as u64 - asked, asked), (kept, made), "{method:?}");
            }
            // The state survives JSON exactly.
            let json = serde_json::to_string(&optimizer).unwrap();
            assert_eq!(serde_json::from_str::<Optimizer>(&json).unwrap(), optimizer, "{method:?}");
        }
    }
}
