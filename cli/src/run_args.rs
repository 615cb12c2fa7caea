//! What a run is and where it lives: the arguments `gaitfarm coordinator` and `gaitfarm farm`
//! share, and the run's configuration they read.

use crate::input_file::{check, read_json};
use gaitfarm_coordinator::evolution::config::{Overrides, Populations, RunConfig};
use gaitfarm_coordinator::evolution::optimizer::Method;
use gaitfarm_protocol::RunId;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// The run's name on the network: workers and watchers use the same
    #[arg(long, default_value = "main")]
    pub run: RunId,
    /// Directory of the run: its store (run.sqlite) and the best parameter sets at the end
    #[arg(long, value_name = "DIR")]
    pub run_dir: Option<PathBuf>,
    /// Continue the run stored in --run-dir where it stopped
    #[arg(long, requires = "run_dir")]
    pub resume: bool,
    /// The run's configuration as JSON; fields left out keep the paper's values.
    /// `--print-config` shows them all
    #[arg(long, value_name = "FILE", conflicts_with = "resume")]
    pub config: Option<PathBuf>,
    /// Seed of the run [default: the configuration's, 1]
    #[arg(long, conflicts_with = "resume")]
    pub seed: Option<u64>,
    /// Generations to evaluate, the first included [default: the configuration's, 10]
    #[arg(long, conflicts_with_all = ["resume", "budget"])]
    pub generations: Option<u32>,
    /// What evolves the populations: the paper's GA, or another optimizer with its default
    /// settings (the configuration's `optimizer` sets them) [default: the configuration's, ga]
    #[arg(long, value_enum, conflicts_with = "resume")]
    pub optimizer: Option<Method>,
    /// Evaluations the run may make: as many whole generations as fit (instead of
    /// --generations), so that optimizers compare on one budget
    #[arg(long, value_name = "EVALUATIONS", conflicts_with = "resume")]
    pub budget: Option<u64>,
    /// Two populations (forward and backward part) or one for both [default: two]
    #[arg(long, value_enum, conflicts_with = "resume")]
    pub populations: Option<Populations>,
    /// Robust evaluation: each job's robot drawn from the ranges of what the sources leave
    /// open about the ERS-7 (the configuration's `robustness` sets them), or, off, the nominal
    /// robot for every job [default: the configuration's, on]
    #[arg(long, value_enum, conflicts_with = "resume")]
    pub robustness: Option<Toggle>,
    /// Print the default configuration as JSON and exit
    #[arg(long)]
    pub print_config: bool,
}

/// A setting turned on or off.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Toggle {
    On,
    Off,
}

impl RunArgs {
    pub fn load_config(&self) -> anyhow::Result<RunConfig> {
        let hint = " (gaitfarm coordinator --print-config shows every setting)";
        let config: RunConfig = match &self.config {
            Some(path) => read_json(path, "a run configuration", hint)?,
            None => RunConfig::default(),
        };
        let source = self.config.as_deref().unwrap_or(Path::new("the run configuration"));
        check(source, config.with_overrides(&self.overrides()))
    }

    /// What the options set over the configuration.
    pub fn overrides(&self) -> Overrides {
        Overrides {
            seed: self.seed,
            generations: self.generations,
            populations: self.populations,
            optimizer: self.optimizer,
            robustness: self.robustness.map(|toggle| toggle == Toggle::On),
            budget: self.budget,
            surface: None,
        }
    }

    /// The arguments that give a coordinator child this run: `--resume` when resuming, else
    /// the configuration's file and overrides as given.
    pub fn to_coordinator_args(&self) -> Vec<String> {
        if self.resume {
            return vec!["--resume".into()];
        }
        let mut out = Vec::new();
        if let Some(config) = &self.config {
            out.extend(["--config".into(), config.display().to_string()]);
        }
        if let Some(seed) = self.seed {
            out.extend(["--seed".into(), seed.to_string()]);
        }
        if let Some(generations) = self.generations {
            out.extend(["--generations".into(), generations.to_string()]);
        }
        if let Some(method) = self.optimizer {
            out.extend(["--optimizer".into(), method.name().into()]);
        }
        if let Some(budget) = self.budget {
            out.extend(["--budget".into(), budget.to_string()]);
        }
        if let Some(populations) = self.populations {
            let name = match populations {
                Populations::Two => "two",
                Populations::Single => "single",
            };
            out.extend(["--populations".into(), name.into()]);
        }
        if let Some(toggle) = self.robustness {
            let name = if toggle == Toggle::On { "on" } else { "off" };
            out.extend(["--robustness".into(), name.into()]);
        }
        out
    }
}
