//! Each fitness term of each population's best individual per generation: what the
//! evolution improved (speed up; deviations, vibration and blindness down).

use crate::figure::{FONT, Figure, generation_chart, legend_line, padded_range};
use crate::run_data::RunData;
use gaitfarm_protocol::evaluation::Terms;
use plotters::coord::Shift;
use plotters::prelude::*;

pub struct TermsFigure<'a> {
    pub run: &'a RunData,
}

const COLORS: [RGBColor; 2] = [RGBColor(31, 119, 180), RGBColor(214, 39, 40)];

/// Reads one term of a part's fitness.
type TermOf = fn(&Terms) -> f64;

/// (panel title, the term) for every term of F(P), and F itself.
const TERMS: [(&str, TermOf); 6] = [
    ("speed x' (mm/s)", |t| t.xdot_mm_s),
    ("lateral deviation dy (mm)", |t| t.dy_mm),
    ("heading deviation dphi (rad)", |t| t.dphi_rad),
    ("vibration z'' (1e-6 m/s2)", |t| t.zddot),
    ("blindness p_blind", |t| t.p_blind),
    ("fitness F(P)", |t| t.fitness),
];

impl TermsFigure<'_> {
    /// Per population: (generation, terms of that generation's best individual).
    pub fn series(&self) -> Vec<(&'static str, Vec<(u32, Terms)>)> {
        self.run
            .populations()
            .iter()
            .map(|&population| {
                let best = self
                    .run
                    .summaries(population)
                    .into_iter()
                    .filter_map(|s| {
                        let e = self.run.evaluation_of(population, s.best_id, s.completed_at_seq)?;
                        Some((s.generation, self.run.terms_in(e, population)?))
                    })
                    .collect();
                (population, best)
            })
            .collect()
    }
}

impl Figure for TermsFigure<'_> {
    fn name(&self) -> &'static str {
        "terms"
    }

    fn title(&self) -> String {
        "The fitness terms of each generation's best individual".into()
    }

    fn size(&self) -> (u32, u32) {
        (1000, 620)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        let series = self.series();
        for (k, (panel, (title, term))) in root.split_evenly((2, 3)).iter().zip(TERMS).enumerate() {
            let y = padded_range(series.iter().flat_map(|(_, s)| s.iter().map(|(_, t)| term(t))));
            let mut chart = generation_chart(panel, title, 16, self.run.config.generations, y, "")?;
            for ((population, best), color) in series.iter().zip(COLORS) {
                let points: Vec<(f64, f64)> = best.iter().map(|(g, t)| (*g as f64, term(t))).collect();
                chart
                    .draw_series(LineSeries::new(points.clone(), color.stroke_width(2)))?
                    .label(*population)
                    .legend(legend_line(color));
                chart.draw_series(points.into_iter().map(|xy| Circle::new(xy, 3, color.filled())))?;
            }
            // One legend, on the first panel, says which line is which population.
            if series.len() > 1 && k == 0 {
                chart.configure_series_labels().label_font((FONT, 12)).background_style(WHITE.mix(0.85)).draw()?;
            }
        }
        Ok(())
    }
}
