//! `gaitfarm demo`: a robot-sim child and a short walk through the robot's repertoire.

use gaitfarm_cli::surface_arg::SurfaceArg;
use gaitfarm_farm::demo::Demo;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Where the demo's router listens; the robot-sim child connects there
    #[arg(long, default_value = "tcp/127.0.0.1:7447")]
    pub listen: String,
    /// Seed of the robot's sensor noise
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Floor the robot walks on
    #[arg(long, value_enum, default_value_t = SurfaceArg::Carpet)]
    pub surface: SurfaceArg,
    /// Save the camera image at the end of each part of the script as PNG files in this folder
    #[arg(long, value_name = "DIR")]
    pub snapshots: Option<std::path::PathBuf>,
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    let demo = Demo { listen: args.listen, seed: args.seed, surface: args.surface.into(), snapshots: args.snapshots };
    gaitfarm_farm::demo::run(demo).await
}
