//! `gaitfarm report RUN_DIR`: the paper's figures of a run or a calibration, and report.html.

use gaitfarm_report::ReportOptions;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A run's directory (run.sqlite) or a calibration's (calibration.sqlite)
    pub run_dir: PathBuf,
    /// Where the figures and report.html go [default: RUN_DIR/report]
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Another calibration's directory, drawn beside this one in the speeds figure (6a): one
    /// parameter set against several, say
    #[arg(long, value_name = "DIR")]
    pub compare: Option<PathBuf>,
    /// Leave out the course figure, which runs the best individuals' evaluations again (about
    /// a CPU second each)
    #[arg(long)]
    pub no_course: bool,
}

pub async fn run(args: Args) -> anyhow::Result<()> {
    let options = ReportOptions {
        out: args.out.clone().unwrap_or_else(|| args.run_dir.join("report")),
        compare: args.compare.clone(),
        course: !args.no_course,
    };
    let written = gaitfarm_report::write(&args.run_dir, &options).await?;
    for figure in &written.figures {
        println!("{:<20} {}", figure.name, figure.files[0].display());
    }
    println!("report: {}", written.page.display());
    Ok(())
}
