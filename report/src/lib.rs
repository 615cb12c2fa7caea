//! A run's or a calibration's report: the paper's figures, report.html, and replays of committed
//! evaluations.
//!
//! The figures are the paper's 3, 4, 5, 6a and 6b, drawn from the stores as SVG and PNG;
//! `report.html` holds them all with the configuration and the best parameter sets. The course
//! figure and the dashboard draw from the [`replay`] of a committed evaluation and its camera
//! images as PNG ([`snapshot`]).

mod calibration_data;
mod calibration_figures;
pub mod campaign;
mod course_figure;
mod figure;
mod fitness_figure;
mod html;
pub mod learning_curves;
pub mod replay;
pub mod run_data;
pub mod snapshot;
mod terms_figure;
pub mod trajectory_csv;

use anyhow::Context;
use calibration_data::CalibrationData;
use calibration_figures::{BoundaryFigure, ErrorFigure, SpeedsFigure};
use course_figure::CourseFigure;
use figure::{Rendered, render};
use fitness_figure::FitnessFigure;
use gaitfarm_cli::input_file::BadInput;
use gaitfarm_coordinator::evolution::config::Populations;
use gaitfarm_protocol::evaluation::{Job, Outcome};
use html::{Section, escape, json_block, table};
use learning_curves::LearningCurves;
use run_data::RunData;
use std::path::{Path, PathBuf};
use terms_figure::TermsFigure;

/// What a report is made from and where it goes.
pub struct ReportOptions {
    pub out: PathBuf,
    pub compare: Option<PathBuf>,
    pub course: bool,
}

impl ReportOptions {
    pub fn for_dir(dir: &Path) -> Self {
        Self { out: dir.join("report"), compare: None, course: true }
    }
}

pub struct Written {
    pub page: PathBuf,
    pub figures: Vec<Rendered>,
}

/// The report a farm or a calibration writes as it ends, into `DIR/report`: a failure is a
/// warning with the command to try again, never a failed run.
pub async fn write_at_end(dir: &Path) -> Option<PathBuf> {
    match write(dir, &ReportOptions::for_dir(dir)).await {
        Ok(written) => Some(written.page),
        Err(error) => {
            eprintln!("warning: the report could not be written ({error:#}); try gaitfarm report {}", dir.display());
            None
        }
    }
}

/// Writes the report of whatever `dir` holds: a run, a calibration, or both.
pub async fn write(dir: &Path, options: &ReportOptions) -> anyhow::Result<Written> {
    let run_store = dir.join(gaitfarm_coordinator::evolution::run_dir::STORE_FILE);
    let calibration_store = dir.join(gaitfarm_coordinator::calibration::setup::STORE_FILE);
    if !run_store.exists() && !calibration_store.exists() {
        return Err(BadInput(format!(
            "{} holds neither a run ({}) nor a calibration ({}): give the directory of a farm, coordinator or calibrate run",
            dir.display(),
            gaitfarm_coordinator::evolution::run_dir::STORE_FILE,
            gaitfarm_coordinator::calibration::setup::STORE_FILE
        ))
        .into());
    }
    let compared_store =
        options.compare.as_ref().map(|other| other.join(gaitfarm_coordinator::calibration::setup::STORE_FILE));
    if let Some(store) = compared_store.as_ref().filter(|store| !store.exists()) {
        return Err(BadInput(format!(
            "--compare wants a calibration's directory, and {} is not there",
            store.display()
        ))
        .into());
    }
    std::fs::create_dir_all(&options.out).with_context(|| format!("cannot create {}", options.out.display()))?;
    let mut figures = Vec::new();
    let mut sections = Vec::new();
    if run_store.exists() {
        let run = RunData::load(&run_store)?;
        figures.push(render(&FitnessFigure { run: &run }, &options.out)?);
        figures.push(render(&TermsFigure { run: &run }, &options.out)?);
        let label = run.config.optimizer.method().name().to_owned();
        figures.push(render(&LearningCurves { groups: vec![(label, vec![&run])] }, &options.out)?);
        if options.course {
            let (course, notes) = course_replays(&run).await?;
            figures.push(render(&course, &options.out)?);
            sections.push(Section { heading: "Replays".into(), html: notes });
        }
        sections.push(Section { heading: "Best parameter sets".into(), html: best_sets(&run) });
        sections.push(Section { heading: "Configuration".into(), html: json_block(&run.config_json) });
    }
    if calibration_store.exists() {
        let calibration = CalibrationData::load(&calibration_store)?;
        let compared = compared_store.as_deref().map(CalibrationData::load).transpose()?;
        figures.push(render(&BoundaryFigure { calibration: &calibration }, &options.out)?);
        figures.push(render(&ErrorFigure { calibration: &calibration }, &options.out)?);
        let mut calibrations = vec![("this calibration", &calibration)];
        if let Some(other) = &compared {
            calibrations.push(("compared", other));
        }
        figures.push(render(&SpeedsFigure { calibrations }, &options.out)?);
        let rounds: Vec<Vec<String>> = calibration
            .errors
            .iter()
            .zip(&calibration.unmeasured)
            .enumerate()
            .map(|(k, (error, missed))| vec![k.to_string(), format!("{error:.4}"), missed.to_string()])
            .collect();
        sections.push(Section {
            heading: "Calibration rounds".into(),
            html: table(&["iteration", "mean speed error", "points not measurable"], &rounds),
        });
        sections.push(Section { heading: "Calibration setup".into(), html: json_block(&calibration.setup_json) });
    }
    let title = format!("gaitfarm report: {}", dir.display());
    let page = options.out.join("report.html");
    std::fs::write(&page, html::page(&title, &figures, &sections))
        .with_context(|| format!("cannot write {}", page.display()))?;
    Ok(Written { page, figures })
}

/// Several runs side by side (optimizers over seeds, say): their learning curves in one figure
/// and each run's best fitness, in `out/report.html`.
pub fn write_comparison(dirs: &[PathBuf], out: &Path) -> anyhow::Result<Written> {
    let mut runs = Vec::new();
    for dir in dirs {
        let store = dir.join(gaitfarm_coordinator::evolution::run_dir::STORE_FILE);
        if !store.exists() {
            return Err(BadInput(format!("{} holds no run ({} is not there)", dir.display(), store.display())).into());
        }
        runs.push(RunData::load(&store)?);
    }
    let Some(first) = runs.first() else {
        return Err(BadInput("no run directory given".into()).into());
    };
    let populations = first.populations();
    if let Some((dir, _)) = dirs.iter().zip(&runs).find(|(_, r)| r.populations() != populations) {
        return Err(BadInput(format!(
            "{} has other populations than {}: runs compare only with the same populations",
            dir.display(),
            dirs[0].display()
        ))
        .into());
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let groups = learning_curves::by_method(&runs).into_iter().map(|(m, runs)| (m.name().to_owned(), runs)).collect();
    let figures = vec![render(&LearningCurves { groups }, out)?];
    let mut header = vec!["run", "optimizer", "seed", "evaluations"];
    let best_headers: Vec<String> = populations.iter().map(|p| format!("best {p}")).collect();
    header.extend(best_headers.iter().map(String::as_str));
    let final_best = |run: &RunData, population: &str| {
        learning_curves::best_so_far(run, population).last().copied().unwrap_or(f64::NAN)
    };
    let rows: Vec<Vec<String>> = dirs
        .iter()
        .zip(&runs)
        .map(|(dir, run)| {
            let mut row = vec![
                dir.display().to_string(),
                run.config.optimizer.method().name().to_owned(),
                run.config.seed.to_string(),
                run.evaluations.len().to_string(),
            ];
            row.extend(populations.iter().map(|p| format!("{:.1}", final_best(run, p))));
            row
        })
        .collect();
    let mut summary_rows = Vec::new();
    for (method, group) in learning_curves::by_method(&runs) {
        let mut row = vec![method.name().to_owned(), group.len().to_string()];
        for population in populations {
            let finals: Vec<f64> = group.iter().map(|r| final_best(r, population)).collect();
            let (mean, spread) = learning_curves::mean_and_sd(&finals);
            row.push(format!("{mean:.1} +- {spread:.1}"));
        }
        summary_rows.push(row);
    }
    let mut summary_header = vec!["optimizer", "runs"];
    summary_header.extend(best_headers.iter().map(String::as_str));
    let sections = vec![
        Section {
            heading: "Best fitness at the end, by optimizer (mean +- standard deviation)".into(),
            html: table(&summary_header, &summary_rows),
        },
        Section { heading: "Runs".into(), html: table(&header, &rows) },
    ];
    let page = out.join("report.html");
    std::fs::write(&page, html::page("gaitfarm: runs compared", &figures, &sections))
        .with_context(|| format!("cannot write {}", page.display()))?;
    Ok(Written { page, figures })
}

/// Whether a replay gave the stored outcome (the wall time aside).
fn same_outcome(a: &Outcome, b: &Outcome) -> bool {
    Outcome { wall_s: 0.0, ..a.clone() } == Outcome { wall_s: 0.0, ..b.clone() }
}

/// The course figure's runs: each population's best individual, then the known gait.
async fn course_replays(run: &RunData) -> anyhow::Result<(CourseFigure, String)> {
    let mut runs = Vec::new();
    let mut notes = Vec::new();
    for population in run.populations() {
        let Some((summary, evaluation)) = run.best(population) else { continue };
        let Some(job) = &evaluation.job else {
            notes.push(format!(
                "the best {population} individual's evaluation has no job (a store older than schema 4)"
            ));
            continue;
        };
        let replay = crate::replay::replay(job, &run.config.scoring, 0).await?;
        let same = same_outcome(&replay.outcome, &evaluation.outcome);
        notes.push(format!(
            "best {population} (individual {}, evaluation {}): replayed, {}",
            summary.best_id,
            evaluation.seq,
            if same { "the same outcome as stored".to_owned() } else { "A DIFFERENT OUTCOME than stored".to_owned() }
        ));
        if !same {
            tracing::warn!(population, seq = evaluation.seq, "a replay differs from the stored evaluation");
        }
        runs.push((format!("best {population} ({})", summary.best_id), replay));
    }
    let known = run.config.known_gait();
    let job = Job {
        forward_gait: known,
        backward_gait: known,
        seed: run.config.seed,
        surface: run.config.surface,
        always_run_backward: run.config.populations == Populations::Two,
        body: gaitfarm_protocol::body::BodyVariant::NOMINAL,
    };
    runs.push(("known gait".to_owned(), crate::replay::replay(&job, &run.config.scoring, 0).await?));
    let notes = format!("<ul>{}</ul>", notes.iter().map(|n| format!("<li>{}</li>", escape(n))).collect::<String>());
    Ok((CourseFigure { runs }, notes))
}

/// Each population's best individual: its terms and its genes.
fn best_sets(run: &RunData) -> String {
    let mut html = String::new();
    for population in run.populations() {
        let Some((summary, evaluation)) = run.best(population) else { continue };
        let Some(terms) = run.terms_in(evaluation, population) else { continue };
        html.push_str(&format!(
            "<h3>{population}: individual {} (generation {}), fitness {:.1}</h3>",
            summary.best_id, summary.generation, summary.best_fitness
        ));
        html.push_str(&table(
            &["x' mm/s", "dy mm", "dphi rad", "z'' (1e-6 m/s2)", "p_blind", "F"],
            &[vec![
                format!("{:.1}", terms.xdot_mm_s),
                format!("{:.1}", terms.dy_mm),
                format!("{:.3}", terms.dphi_rad),
                format!("{:.3e}", terms.zddot),
                format!("{:.3}", terms.p_blind),
                format!("{:.1}", terms.fitness),
            ]],
        ));
        if let Some((gait, _)) = run.individuals.get(&((*population).to_owned(), summary.best_id)) {
            html.push_str(&json_block(&serde_json::to_value(gait).unwrap_or_default()));
        }
    }
    html
}
