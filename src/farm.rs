//! `gaitfarm farm`: a whole local farm as separate OS processes (a zenoh router, the
//! coordinator, one robot-sim process serving a robot per worker, and the workers), supervised
//! and watched live from this process.

use gaitfarm_cli::run_args::RunArgs;
use gaitfarm_farm::evolution::EvolutionFarm;
use gaitfarm_farm::farm::Simulation;
use gaitfarm_net::connect::DEFAULT_ROUTER;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
    #[command(flatten)]
    pub farm: LocalFarmArgs,
}

/// How a local farm is laid out and shown: `gaitfarm farm`'s and `gaitfarm campaign`'s.
#[derive(Debug, clap::Args)]
pub struct LocalFarmArgs {
    /// Where the farm's zenoh router listens; every child connects there
    #[arg(long, default_value = DEFAULT_ROUTER)]
    pub listen: String,
    /// Workers, each driving a simulated robot of its own (three fill two cores best: a
    /// worker and its robot take turns, and a third pair uses the gaps)
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u16).range(1..=64))]
    pub workers: u16,
    /// Where the robots are simulated: in a robot-sim process, reached over zenoh as a real
    /// robot would be, or inside each worker (no robot traffic; the fastest farm)
    #[arg(long, value_enum, default_value_t = Simulation::RobotSim)]
    pub simulation: Simulation,
    /// Serve the dashboard (at ADDR, by default 127.0.0.1:8047) and print its address; the
    /// farm then keeps serving it after its work, until interrupted
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = gaitfarm_dashboard::DEFAULT_LISTEN)]
    pub dashboard: Option<String>,
    /// Do not write the report (the figures, report.html, a campaign's report.json: in
    /// DIR/report) at the end
    #[arg(long)]
    pub no_report: bool,
    /// Print JSON lines (a run's as `gaitfarm watch --json` prints them, a campaign's as each
    /// run ends) instead of a progress bar
    #[arg(long)]
    pub json: bool,
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    let LocalFarmArgs { listen, workers, simulation, dashboard, no_report, json } = args.farm;
    let farm = EvolutionFarm { run: args.run, listen, workers, simulation, dashboard, report: !no_report, json };
    gaitfarm_farm::evolution::run(farm).await
}
