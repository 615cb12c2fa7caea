//! `gaitfarm report RUN_DIR`: the paper's figures of a run or a calibration, and report.html;
//! `gaitfarm report --out DIR RUN_DIR...`: several runs' learning curves side by side.

use gaitfarm_cli::input_file::BadInput;
use gaitfarm_report::ReportOptions;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A run's directory (run.sqlite), a calibration's (calibration.sqlite) or a campaign's
    /// (campaign.json); with several runs' directories, their learning curves in one figure
    /// (optimizers over seeds, say)
    #[arg(required = true, value_name = "RUN_DIR")]
    pub run_dirs: Vec<PathBuf>,
    /// Where the figures and report.html go [default: RUN_DIR/report; needed with several]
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
    if let [dir] = &args.run_dirs[..]
        && dir.join(gaitfarm_coordinator::campaign::plan::PLAN_FILE).exists()
    {
        let out = args.out.clone().unwrap_or_else(|| dir.join("report"));
        let written = gaitfarm_report::campaign::write(dir, &out)?;
        for figure in &written.figures {
            println!("{:<20} {}", figure.name, figure.files[0].display());
        }
        println!("report: {}\nas JSON: {}", written.page.display(), written.json.display());
        return Ok(());
    }
    let written = match &args.run_dirs[..] {
        [run_dir] => {
            let options = ReportOptions {
                out: args.out.clone().unwrap_or_else(|| run_dir.join("report")),
                compare: args.compare.clone(),
                course: !args.no_course,
            };
            gaitfarm_report::write(run_dir, &options).await?
        }
        several => {
            let Some(out) = &args.out else {
                return Err(BadInput(
                    "several runs are compared into one report: name its directory with --out".into(),
                )
                .into());
            };
            if args.compare.is_some() {
                return Err(
                    BadInput("--compare is for one calibration beside another, not for several runs".into()).into()
                );
            }
            gaitfarm_report::write_comparison(several, out)?
        }
    };
    for figure in &written.figures {
        println!("{:<20} {}", figure.name, figure.files[0].display());
    }
    println!("report: {}", written.page.display());
    Ok(())
}
