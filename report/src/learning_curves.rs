//! Learning curves: the best fitness found so far against the evaluations made, for several
//! runs in one figure. The runs of one group (an optimizer's seeds, say) are drawn as their
//! mean, with a band of one standard deviation either side; a run that ended sooner keeps its
//! last value.

use crate::figure::{FONT, Figure, legend_line, lower_right_legend, padded_range};
use crate::run_data::RunData;
use gaitfarm_coordinator::evolution::optimizer::Method;
use plotters::coord::Shift;
use plotters::prelude::*;

pub struct LearningCurves<'a> {
    /// Each group's label and runs, in the order of the legend.
    pub groups: Vec<(String, Vec<&'a RunData>)>,
}

/// `population`'s best fitness after each of the run's evaluations, in commit order.
pub fn best_so_far(run: &RunData, population: &str) -> Vec<f64> {
    let mut best = f64::NEG_INFINITY;
    run.evaluations
        .iter()
        .map(|e| {
            best = best.max(run.fitness_in(e, population));
            best
        })
        .collect()
}

/// The mean and standard deviation over `curves` after each evaluation.
pub fn mean_and_spread(curves: &[Vec<f64>]) -> Vec<(f64, f64)> {
    let length = curves.iter().map(Vec::len).max().unwrap_or(0);
    (0..length)
        .map(|k| {
            let values: Vec<f64> = curves.iter().filter_map(|c| c.get(k).or(c.last()).copied()).collect();
            mean_and_sd(&values)
        })
        .collect()
}

/// The mean and (population) standard deviation of `values`.
pub fn mean_and_sd(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let variance = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, variance.sqrt())
}

/// The runs by optimizer, in `Method`'s order.
pub fn by_method(runs: &[RunData]) -> Vec<(Method, Vec<&RunData>)> {
    let methods = [Method::Ga, Method::Cmaes, Method::PolicyGradient, Method::HillClimber];
    methods
        .into_iter()
        .map(|m| (m, runs.iter().filter(|r| r.config.optimizer.method() == m).collect::<Vec<_>>()))
        .filter(|(_, runs)| !runs.is_empty())
        .collect()
}

/// The `index`th group's colour (Tableau's ten, then again).
fn colour(index: usize) -> RGBColor {
    const COLOURS: [RGBColor; 10] = [
        RGBColor(214, 39, 40),
        RGBColor(31, 119, 180),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    COLOURS[index % COLOURS.len()]
}

/// One group's runs as drawn: how many seeds, and the mean and spread after each evaluation.
struct Curve<'a> {
    label: &'a str,
    seeds: usize,
    points: Vec<(f64, f64)>,
}

impl Figure for LearningCurves<'_> {
    fn name(&self) -> &'static str {
        "learning-curves"
    }

    fn title(&self) -> String {
        "Learning curves: the best fitness so far against evaluations, mean and one standard deviation over the seeds"
            .into()
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        let Some(first) = self.groups.iter().find_map(|(_, runs)| runs.first()) else { return Ok(()) };
        let populations = first.populations();
        let groups = &self.groups;
        let panels = root.split_evenly((1, populations.len()));
        for (panel, population) in panels.iter().zip(populations) {
            let curves: Vec<Curve> = groups
                .iter()
                .map(|(label, runs)| {
                    let curves: Vec<Vec<f64>> = runs.iter().map(|r| best_so_far(r, population)).collect();
                    Curve { label, seeds: runs.len(), points: mean_and_spread(&curves) }
                })
                .collect();
            let length = curves.iter().map(|c| c.points.len()).max().unwrap_or(1);
            let y = padded_range(curves.iter().flat_map(|c| c.points.iter().flat_map(|(m, s)| [m - s, m + s])));
            let mut chart = ChartBuilder::on(panel)
                .caption(format!("{population} population"), (FONT, 22))
                .margin(10)
                .x_label_area_size(32)
                .y_label_area_size(56)
                .build_cartesian_2d(0.0..length as f64, y)?;
            chart
                .configure_mesh()
                .x_desc("evaluations")
                .y_desc("best fitness F(P) so far")
                .x_label_formatter(&|v| format!("{v:.0}"))
                .y_label_formatter(&|v| format!("{v:.0}"))
                .light_line_style(WHITE.mix(0.0))
                .label_style((FONT, 12))
                .draw()?;
            for (index, Curve { label, seeds, points: curve }) in curves.iter().enumerate() {
                let colour = colour(index);
                let x = |k: usize| (k + 1) as f64;
                let mut band: Vec<(f64, f64)> = curve.iter().enumerate().map(|(k, (m, s))| (x(k), m + s)).collect();
                band.extend(curve.iter().enumerate().rev().map(|(k, (m, s))| (x(k), m - s)));
                chart.draw_series(std::iter::once(Polygon::new(band, colour.mix(0.15).filled())))?;
                let label = format!("{label} ({seeds} seed{})", if *seeds == 1 { "" } else { "s" });
                chart
                    .draw_series(LineSeries::new(
                        curve.iter().enumerate().map(|(k, (m, _))| (x(k), *m)),
                        colour.stroke_width(2),
                    ))?
                    .label(label)
                    .legend(legend_line(colour));
            }
            lower_right_legend(&mut chart)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mean_and_spread_hold_a_shorter_run_at_its_last_value() {
        let curves = vec![vec![1.0, 3.0, 3.0], vec![1.0, 1.0]];
        let stats = mean_and_spread(&curves);
        assert_eq!(stats, vec![(1.0, 0.0), (2.0, 1.0), (2.0, 1.0)]);
        assert!(mean_and_spread(&[]).is_empty());
    }
}
