//! A campaign's report, `DIR/report/report.html` and `report.json`: the learning curves per
//! group (mean and spread over its seeds), every run's end, and the comparison of the best
//! sets with the known gait raced again on fresh seeds (the campaign's reevaluation, done as
//! farm jobs), with each best set's top speeds measured here beside the fastest real ERS-7s.

use crate::figure::{Rendered, render};
use crate::html::{self, Section, table};
use crate::learning_curves::{self, LearningCurves};
use crate::run_data::RunData;
use anyhow::Context;
use gaitfarm_coordinator::campaign::campaign_dir::read_plan;
use gaitfarm_coordinator::campaign::plan::CampaignPlan;
use gaitfarm_coordinator::campaign::reevaluation::{REEVALUATION_STORE, RaceResult, RaceSet, Reevaluation};
use gaitfarm_coordinator::evolution::run_dir::STORE_FILE;
use gaitfarm_protocol::GaitParams;
use gaitfarm_protocol::evaluation::Terms;
use gaitfarm_robot_sim::motion::{
    ALLOWANCE, CLOSEST_REAL_KNEE_GAP_MM, KNEE_HOUSINGS_MEET_MM, REAL_TOPS, TopSpeeds, nominal_top_speeds,
};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// One part of one set, over its fresh seeds: the mean of every term.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct RacedPart {
    pub races: usize,
    pub xdot_mm_s: f64,
    pub dy_mm: f64,
    pub dphi_rad: f64,
    pub p_blind: f64,
    pub fitness: f64,
}

impl RacedPart {
    fn of(terms: &[Terms]) -> Option<Self> {
        if terms.is_empty() {
            return None;
        }
        let mean = |f: fn(&Terms) -> f64| terms.iter().map(f).sum::<f64>() / terms.len() as f64;
        Some(Self {
            races: terms.len(),
            xdot_mm_s: mean(|t| t.xdot_mm_s),
            dy_mm: mean(|t| t.dy_mm),
            dphi_rad: mean(|t| t.dphi_rad),
            p_blind: mean(|t| t.p_blind),
            fitness: mean(|t| t.fitness),
        })
    }
}

/// A run's sets raced again.
#[derive(Debug, Clone, Serialize)]
pub struct Raced {
    pub known_forward: RacedPart,
    pub best_forward: RacedPart,
    pub known_backward: Option<RacedPart>,
    pub best_backward: Option<RacedPart>,
}

/// One run in the report.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    pub name: String,
    pub group: String,
    pub seed: u64,
    pub evaluations: usize,
    pub finished: bool,
    /// The best fitness per population, from the evaluations that selected it.
    pub best: Vec<(String, f64)>,
    /// The best forward set's step period (ms).
    pub step_period_ms: Option<f64>,
    /// The best forward set walking straight ahead at its top speed (ground truth, mm/s; 0
    /// if it falls).
    pub top_speed_mm_s: Option<f64>,
    /// The best sets' top speeds in four motions, at their own step periods (finished runs).
    pub best_forward_speeds: Option<TopSpeeds>,
    pub best_backward_speeds: Option<TopSpeeds>,
    pub backward_step_period_ms: Option<f64>,
    pub raced: Option<Raced>,
}

impl RunReport {
    /// The best sets' motions beyond the real ERS-7s, as "forward set: ...; backward set: ...".
    fn beyond_real(&self) -> Option<String> {
        let sets = [("forward set", self.best_forward_speeds), ("backward set", self.best_backward_speeds)];
        let measured: Vec<_> = sets.iter().filter_map(|(name, speeds)| Some((name, speeds.as_ref()?))).collect();
        if measured.is_empty() {
            return None;
        }
        let beyond: Vec<String> = measured
            .iter()
            .filter(|(_, speeds)| !speeds.beyond_real().is_empty())
            .map(|(name, speeds)| format!("{name}: {}", speeds.beyond_real().join(", ")))
            .collect();
        Some(if beyond.is_empty() { "none".into() } else { beyond.join("; ") })
    }

    /// The best sets' knee gaps, "forward set 29 mm, backward set 23 mm", each set whose knees
    /// come closer than in any real walk marked.
    fn knee_gaps(&self) -> Option<String> {
        let sets = [("forward set", self.best_forward_speeds), ("backward set", self.best_backward_speeds)];
        let gaps: Vec<String> = sets
            .iter()
            .filter_map(|(name, speeds)| {
                let speeds = speeds.as_ref()?;
                let mark = if speeds.knees_closer_than_real() { " (closer than any real walk)" } else { "" };
                Some(format!("{name} {:.0} mm{mark}", speeds.knee_gap_mm))
            })
            .collect();
        (!gaps.is_empty()).then(|| gaps.join(", "))
    }
}

/// A group's runs against the known gait: the median over its runs of each ratio.
#[derive(Debug, Clone, Serialize)]
pub struct GroupReport {
    pub group: String,
    pub runs: usize,
    pub raced_runs: usize,
    pub xdot: Option<f64>,
    pub dy: Option<f64>,
    pub dphi: Option<f64>,
    pub fitness: Option<f64>,
    pub backward_xdot: Option<f64>,
    /// The lowest and highest best forward course xdot (mm/s), raced again.
    pub course_xdot_mm_s: Option<(f64, f64)>,
    pub top_speed_mm_s: Option<(f64, f64)>,
    pub step_period_ms: Option<(f64, f64)>,
    /// Of the group's best sets whose top speeds were measured, how many beat a real ERS-7 by
    /// more than a quarter in some motion, and how many were measured.
    pub sets_beyond_real: (usize, usize),
    /// Of the same sets, how many bring one side's knees closer than any real walk does.
    pub sets_with_knees_closer_than_real: (usize, usize),
}

#[derive(Debug, Clone, Serialize)]
pub struct CampaignReport {
    pub campaign: String,
    /// The known gait's straight top speed (mm/s), beside the best sets'.
    pub known_top_speed_mm_s: Option<f64>,
    pub groups: Vec<GroupReport>,
    pub runs: Vec<RunReport>,
}

pub struct Written {
    pub page: PathBuf,
    pub json: PathBuf,
    pub figures: Vec<Rendered>,
}

/// The report a campaign writes as it ends, into `DIR/report`: a failure is a warning with the
/// command to try again, never a failed campaign.
pub fn write_at_end(dir: &Path) -> Option<PathBuf> {
    match write(dir, &dir.join("report")) {
        Ok(written) => Some(written.page),
        Err(error) => {
            eprintln!("warning: the report could not be written ({error:#}); try gaitfarm report {}", dir.display());
            None
        }
    }
}

/// The top speeds of `gait`, as `bench speeds` and `bench reevaluate` measure them.
fn top_speeds(gait: GaitParams) -> Option<TopSpeeds> {
    nominal_top_speeds(gait, 2.0, 3.0).ok()
}

fn raced(results: &[RaceResult], run: &str) -> Option<Raced> {
    let terms = |set: RaceSet, backward: bool| -> Vec<Terms> {
        results
            .iter()
            .filter(|r| r.race.run == run && r.race.set == set)
            .filter_map(|r| if backward { r.outcome.backward } else { Some(r.outcome.forward) })
            .collect()
    };
    Some(Raced {
        known_forward: RacedPart::of(&terms(RaceSet::Known, false))?,
        best_forward: RacedPart::of(&terms(RaceSet::Best, false))?,
        known_backward: RacedPart::of(&terms(RaceSet::Known, true)),
        best_backward: RacedPart::of(&terms(RaceSet::Best, true)),
    })
}

fn median(mut values: Vec<f64>) -> Option<f64> {
    values.retain(|v| v.is_finite());
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let n = values.len();
    Some(if n % 2 == 1 { values[n / 2] } else { 0.5 * (values[n / 2 - 1] + values[n / 2]) })
}

fn span(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.filter(|v| v.is_finite()).fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

fn group_report(group: &str, runs: &[&RunReport]) -> GroupReport {
    let raced: Vec<&Raced> = runs.iter().filter_map(|r| r.raced.as_ref()).collect();
    let ratio = |f: &dyn Fn(&Raced) -> Option<f64>| median(raced.iter().filter_map(|r| f(r)).collect());
    GroupReport {
        group: group.to_owned(),
        runs: runs.len(),
        raced_runs: raced.len(),
        xdot: ratio(&|r| Some(r.best_forward.xdot_mm_s / r.known_forward.xdot_mm_s)),
        dy: ratio(&|r| Some(r.best_forward.dy_mm / r.known_forward.dy_mm)),
        dphi: ratio(&|r| Some(r.best_forward.dphi_rad / r.known_forward.dphi_rad)),
        fitness: ratio(&|r| Some(r.best_forward.fitness / r.known_forward.fitness)),
        backward_xdot: ratio(&|r| Some(r.best_backward?.xdot_mm_s / r.known_backward?.xdot_mm_s)),
        course_xdot_mm_s: span(raced.iter().map(|r| r.best_forward.xdot_mm_s)),
        top_speed_mm_s: span(runs.iter().filter_map(|r| r.top_speed_mm_s)),
        step_period_ms: span(runs.iter().filter_map(|r| r.step_period_ms)),
        sets_beyond_real: count_best_sets(runs, |speeds| !speeds.beyond_real().is_empty()),
        sets_with_knees_closer_than_real: count_best_sets(runs, TopSpeeds::knees_closer_than_real),
    }
}

/// Of the runs' best sets whose top speeds were measured, how many are `such`, and how many
/// were measured.
fn count_best_sets(runs: &[&RunReport], such: impl Fn(&TopSpeeds) -> bool) -> (usize, usize) {
    let measured: Vec<TopSpeeds> =
        runs.iter().flat_map(|r| [r.best_forward_speeds, r.best_backward_speeds]).flatten().collect();
    (measured.iter().filter(|speeds| such(speeds)).count(), measured.len())
}

/// Everything the report says, from the campaign's directory.
pub fn gather(dir: &Path) -> anyhow::Result<(CampaignPlan, Vec<Option<RunData>>, CampaignReport)> {
    let plan = read_plan(dir)?;
    let races_path = dir.join(REEVALUATION_STORE);
    let results = match races_path.exists() {
        true => Reevaluation::results(&races_path).with_context(|| format!("cannot read {}", races_path.display()))?,
        false => Vec::new(),
    };
    let mut data = Vec::new();
    let mut runs = Vec::new();
    for planned in &plan.runs {
        let store = plan.run_dir(dir, planned).join(STORE_FILE);
        let run = if store.exists() { Some(RunData::load(&store)?) } else { None };
        let best: Vec<(String, f64)> = run
            .as_ref()
            .map(|run| {
                run.populations()
                    .iter()
                    .filter_map(|p| Some(((*p).to_owned(), learning_curves::best_so_far(run, p).last().copied()?)))
                    .collect()
            })
            .unwrap_or_default();
        let best_of = |index: usize| {
            run.as_ref().and_then(|run| {
                let population = *run.populations().get(index)?;
                let (summary, _) = run.best(population)?;
                run.individuals.get(&(population.to_owned(), summary.best_id)).map(|(gait, _)| *gait)
            })
        };
        let (best_forward, best_backward) = (best_of(0), best_of(1));
        let finished = run
            .as_ref()
            .is_some_and(|run| run.generations.iter().map(|g| g.generation + 1).max() == Some(run.config.generations));
        let speeds_of = |gait: Option<GaitParams>| if finished { gait.and_then(top_speeds) } else { None };
        let best_forward_speeds = speeds_of(best_forward);
        runs.push(RunReport {
            name: planned.name.clone(),
            group: planned.group.clone(),
            seed: planned.config.seed,
            evaluations: run.as_ref().map_or(0, |r| r.evaluations.len()),
            finished,
            best,
            step_period_ms: best_forward.map(|g| 1000.0 * g.step_seconds()),
            top_speed_mm_s: best_forward_speeds.map(|s| s.forward_mm_s.unwrap_or(0.0)),
            best_forward_speeds,
            best_backward_speeds: speeds_of(best_backward),
            backward_step_period_ms: best_backward.map(|g| 1000.0 * g.step_seconds()),
            raced: raced(&results, &planned.name),
        });
        data.push(run);
    }
    let mut groups: Vec<&str> = Vec::new();
    for run in &runs {
        if !groups.contains(&run.group.as_str()) {
            groups.push(&run.group);
        }
    }
    let groups = groups
        .iter()
        .map(|group| group_report(group, &runs.iter().filter(|r| r.group == *group).collect::<Vec<_>>()))
        .collect();
    let known_top_speed_mm_s =
        plan.runs.first().and_then(|run| top_speeds(run.config.known_gait())).map(|s| s.forward_mm_s.unwrap_or(0.0));
    let report = CampaignReport { campaign: plan.campaign.to_string(), known_top_speed_mm_s, groups, runs };
    Ok((plan, data, report))
}

fn ratio(value: Option<f64>) -> String {
    value.map_or("-".into(), |v| format!("{v:.2}x"))
}

fn range(value: Option<(f64, f64)>, digits: usize) -> String {
    value.map_or("-".into(), |(lo, hi)| format!("{lo:.digits$} to {hi:.digits$}"))
}

/// Writes the campaign's report into `out`.
pub fn write(dir: &Path, out: &Path) -> anyhow::Result<Written> {
    let (plan, data, report) = gather(dir)?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut groups: Vec<(String, Vec<&RunData>)> = Vec::new();
    for (planned, run) in plan.runs.iter().zip(&data) {
        let Some(run) = run else { continue };
        match groups.iter_mut().find(|(group, _)| *group == planned.group) {
            Some((_, runs)) => runs.push(run),
            None => groups.push((planned.group.clone(), vec![run])),
        }
    }
    // Curves compare only within one set of populations.
    let populations = groups.first().and_then(|(_, runs)| runs.first()).map(|run| run.populations());
    groups.retain(|(_, runs)| runs.iter().all(|run| Some(run.populations()) == populations));
    let mut figures = Vec::new();
    if !groups.is_empty() {
        figures.push(render(&LearningCurves { groups }, out)?);
    }
    let comparison: Vec<Vec<String>> = report
        .groups
        .iter()
        .map(|g| {
            vec![
                g.group.clone(),
                format!("{} of {}", g.raced_runs, g.runs),
                ratio(g.xdot),
                ratio(g.dy),
                ratio(g.dphi),
                ratio(g.fitness),
                ratio(g.backward_xdot),
                range(g.course_xdot_mm_s, 0),
                range(g.top_speed_mm_s, 0),
                range(g.step_period_ms, 0),
                format!("{} of {}", g.sets_beyond_real.0, g.sets_beyond_real.1),
                format!("{} of {}", g.sets_with_knees_closer_than_real.0, g.sets_with_knees_closer_than_real.1),
            ]
        })
        .collect();
    let runs: Vec<Vec<String>> = report
        .runs
        .iter()
        .map(|r| {
            let best = r.best.iter().map(|(p, f)| format!("{p} {f:.1}")).collect::<Vec<_>>().join(", ");
            let raced = r.raced.as_ref();
            vec![
                r.name.clone(),
                r.group.clone(),
                r.seed.to_string(),
                r.evaluations.to_string(),
                if r.finished { "yes".into() } else { "no".into() },
                best,
                raced.map_or("-".into(), |r| format!("{:.0}", r.best_forward.xdot_mm_s)),
                raced.map_or("-".into(), |r| format!("{:.1}", r.best_forward.dy_mm)),
                raced.map_or("-".into(), |r| format!("{:.3}", r.best_forward.dphi_rad)),
                raced.map_or("-".into(), |r| format!("{:.1}", r.best_forward.fitness)),
                raced.map_or("-".into(), |r| format!("{:.0}", r.known_forward.xdot_mm_s)),
                r.top_speed_mm_s.map_or("-".into(), |v| format!("{v:.0}")),
                r.step_period_ms.map_or("-".into(), |v| format!("{v:.0}")),
                r.backward_step_period_ms.map_or("-".into(), |v| format!("{v:.0}")),
                r.beyond_real().unwrap_or_else(|| "-".into()),
                r.knee_gaps().unwrap_or_else(|| "-".into()),
            ]
        })
        .collect();
    let known = report.known_top_speed_mm_s.map_or("-".into(), |v| format!("{v:.0} mm/s"));
    let sections = vec![
        Section {
            heading: "Against the known gait, raced again on fresh seeds (median over each group's runs)".into(),
            html: format!(
                "<p>Each run's best forward and backward sets and its known gait race the course again on {} fresh \
                 sensor seeds (the campaign's reevaluation, as farm jobs); the ratios are the best forward set's \
                 mean over the known gait's, the median over the group's runs. Top speed: the best forward set \
                 walking straight ahead at its top request, ground truth (the known gait: {known}). Beyond a real \
                 ERS-7: of the best forward and backward sets, those faster than the fastest real ERS-7s by more \
                 than {:.0} % ({:.0} mm/s forward, {:.0} backward, {:.0} sideways, {:.2} rad/s turning) at their \
                 own step periods (<code>gaitfarm bench speeds --period-sweep</code> checks every period). Knee \
                 gap: the least distance between one side's front and hind knee axes in those motions; the \
                 knees' housings meet at {:.0} mm, and a set whose knees come closer than in any real walk \
                 ({:.1} mm, <code>gaitfarm bench real-walks</code>) knocks them together harder than any real \
                 walk was seen to.</p>{}",
                gaitfarm_coordinator::campaign::reevaluation::FRESH_SEEDS,
                100.0 * (ALLOWANCE - 1.0),
                ALLOWANCE * REAL_TOPS.forward_mm_s,
                ALLOWANCE * REAL_TOPS.backward_mm_s,
                ALLOWANCE * REAL_TOPS.sideways_mm_s,
                ALLOWANCE * REAL_TOPS.turn_rad_s,
                KNEE_HOUSINGS_MEET_MM,
                CLOSEST_REAL_KNEE_GAP_MM,
                table(
                    &[
                        "group",
                        "runs raced",
                        "xdot",
                        "dy",
                        "dphi",
                        "F",
                        "best backward xdot",
                        "best forward course xdot mm/s",
                        "top speed mm/s",
                        "step period ms",
                        "best sets beyond a real ERS-7",
                        "best sets with knees closer than any real walk",
                    ],
                    &comparison,
                )
            ),
        },
        Section {
            heading: "Runs".into(),
            html: table(
                &[
                    "run",
                    "group",
                    "seed",
                    "evaluations",
                    "finished",
                    "best F (selecting evaluations)",
                    "raced xdot",
                    "dy",
                    "dphi",
                    "F",
                    "known xdot",
                    "top speed",
                    "step ms",
                    "backward step ms",
                    "beyond a real ERS-7",
                    "knee gap",
                ],
                &runs,
            ),
        },
    ];
    let page = out.join("report.html");
    let title = format!("gaitfarm campaign {}", plan.campaign);
    std::fs::write(&page, html::page(&title, &figures, &sections))
        .with_context(|| format!("cannot write {}", page.display()))?;
    let json = out.join("report.json");
    std::fs::write(&json, serde_json::to_string_pretty(&report)? + "\n")
        .with_context(|| format!("cannot write {}", json.display()))?;
    Ok(Written { page, json, figures })
}
