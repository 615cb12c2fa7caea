//! `gaitfarm campaign FILE`: every run a campaign file plans, on one local farm whose workers
//! take jobs of any unfinished run, followed live, their best sets raced again at the end, and
//! one report for all of them.

use crate::farm::LocalFarmArgs;
use gaitfarm_farm::campaign::CampaignFarm;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
#[command(after_long_help = CAMPAIGN_FILE_HELP)]
pub struct Args {
    /// The campaign file (JSON; see below)
    #[arg(value_name = "FILE", required_unless_present = "resume", conflicts_with = "resume")]
    pub file: Option<PathBuf>,
    /// The campaign's directory: its plan, a directory per run, the report
    /// [default: runs/campaign-NAME-TIME]
    #[arg(long, value_name = "DIR")]
    pub dir: Option<PathBuf>,
    /// Continue the campaign in --dir where it stopped
    #[arg(long, requires = "dir")]
    pub resume: bool,
    /// Print the runs the file plans, with their groups and evaluations, and exit
    #[arg(long)]
    pub dry_run: bool,
    #[command(flatten)]
    pub farm: LocalFarmArgs,
}

const CAMPAIGN_FILE_HELP: &str = r#"A campaign file names its runs as a grid, a list, or both:

  {
    "name": "optimizers",
    "config": { "lease_s": 60 },
    "set": { "budget": 500, "robustness": false },
    "grid": { "optimizer": ["ga", "cmaes", "policy-gradient", "hill-climber"], "seed": [1, 2, 3, 4, 5] },
    "runs": [ { "name": "ga-long", "optimizer": "ga", "budget": 2000, "weight": 2 } ]
  }

name     the campaign's name on the network [default: the file's name]
config   the run configuration every run starts from (gaitfarm coordinator --print-config)
set      what every run sets over it, as gaitfarm farm's options do: seed, generations,
         populations, optimizer, robustness (true/false), budget, surface
grid     one run per combination of the axes' values (each axis one of the fields of set);
         a run is named by its values, the seed last (cmaes-seed3), and its group is its
         name without the seed: the report averages over a group's seeds
runs     more runs, each with a name, its own fields of set, and a weight: its share of the
         workers against the others' (1 by default)

Each run gives exactly what gaitfarm farm gives with the same options: DIR/RUN/config.json
runs it alone (gaitfarm farm --config DIR/RUN/config.json)."#;

pub async fn run(args: Args) -> anyhow::Result<()> {
    let LocalFarmArgs { listen, workers, simulation, dashboard, no_report, json } = args.farm;
    let farm = CampaignFarm {
        file: args.file,
        dir: args.dir,
        resume: args.resume,
        dry_run: args.dry_run,
        listen,
        workers,
        simulation,
        dashboard,
        report: !no_report,
        json,
    };
    gaitfarm_farm::campaign::run(farm).await
}
