//! The paper's figure 4: fitness over generations for each population, every evaluated
//! individual a point coloured by the operator that made it (the GA's, or another optimizer's),
//! the best and mean as lines.

use crate::figure::{Figure, generation_chart, legend_line, legend_square, lower_right_legend, padded_range};
use crate::run_data::RunData;
use gaitfarm_coordinator::evolution::generation::Origin;
use plotters::coord::Shift;
use plotters::prelude::*;

pub struct FitnessFigure<'a> {
    pub run: &'a RunData,
}

const KNOWN: RGBColor = RGBColor(30, 30, 30);
const MUTATION: RGBColor = RGBColor(31, 119, 180);
const RECOMBINATION: RGBColor = RGBColor(255, 127, 14);
const SAMPLE: RGBColor = RGBColor(23, 190, 207);
const PERTURBATION: RGBColor = RGBColor(140, 86, 75);
const LINE_SEARCH: RGBColor = RGBColor(227, 119, 194);
const BEST: RGBColor = RGBColor(44, 160, 44);
const MEAN: RGBColor = RGBColor(148, 103, 189);

fn operator(origin: Option<Origin>) -> (&'static str, RGBColor) {
    match origin {
        Some(Origin::Known) | None => ("known set", KNOWN),
        Some(Origin::Mutation { .. }) => ("mutation", MUTATION),
        Some(Origin::Recombination { .. }) => ("recombination", RECOMBINATION),
        Some(Origin::Sample) => ("sample", SAMPLE),
        Some(Origin::Perturbation) => ("perturbation", PERTURBATION),
        Some(Origin::LineSearch { .. }) => ("line search", LINE_SEARCH),
    }
}

impl Figure for FitnessFigure<'_> {
    fn name(&self) -> &'static str {
        "fitness"
    }

    fn title(&self) -> String {
        "Fitness per generation (figure 4): every evaluation a point, coloured by its operator".into()
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        let populations = self.run.populations();
        let panels = root.split_evenly((1, populations.len()));
        for (panel, population) in panels.iter().zip(populations) {
            let points = self.run.points(population);
            let summaries = self.run.summaries(population);
            let y = padded_range(
                points.iter().map(|p| p.fitness).chain(summaries.iter().flat_map(|s| [s.best_fitness, s.mean_fitness])),
            );
            let caption = format!("{population} population");
            let mut chart = generation_chart(panel, &caption, 22, self.run.config.generations, y, "fitness F(P)")?;
            // Spread each generation's points a little so that equal fitnesses stay visible.
            let mut in_generation = std::collections::HashMap::<u32, usize>::new();
            let operators = [
                ("known set", KNOWN),
                ("mutation", MUTATION),
                ("recombination", RECOMBINATION),
                ("sample", SAMPLE),
                ("perturbation", PERTURBATION),
                ("line search", LINE_SEARCH),
            ];
            for (label, color) in operators {
                let of_operator: Vec<(f64, f64)> = points
                    .iter()
                    .filter(|p| operator(p.origin).0 == label)
                    .map(|p| {
                        let k = in_generation.entry(p.generation).or_default();
                        *k += 1;
                        (p.generation as f64 + ((*k % 9) as f64 - 4.0) * 0.04, p.fitness)
                    })
                    .collect();
                if of_operator.is_empty() {
                    continue;
                }
                chart
                    .draw_series(of_operator.into_iter().map(|xy| Circle::new(xy, 4, color.mix(0.8).filled())))?
                    .label(label)
                    .legend(legend_square(color));
            }
            let line = |pick: fn(&&gaitfarm_protocol::run_stream::GenerationSummary) -> f64| {
                summaries.iter().map(|s| (s.generation as f64, pick(s))).collect::<Vec<_>>()
            };
            chart
                .draw_series(LineSeries::new(line(|s| s.best_fitness), BEST.stroke_width(2)))?
                .label("best")
                .legend(legend_line(BEST));
            chart
                .draw_series(LineSeries::new(line(|s| s.mean_fitness), MEAN.stroke_width(2)))?
                .label("mean")
                .legend(legend_line(MEAN));
            lower_right_legend(&mut chart)?;
        }
        Ok(())
    }
}
