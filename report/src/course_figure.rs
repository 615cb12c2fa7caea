//! The paper's figure 3: the course as the robot ran it, for the best individuals and the
//! known gait: the target path with its orientations, the localized path and the true path.
//! The runs are replayed here from their jobs.

use crate::figure::{FONT, Figure, legend_line};
use crate::replay::Replay;
use plotters::coord::Shift;
use plotters::prelude::*;

pub struct CourseFigure {
    /// (what ran, its replay).
    pub runs: Vec<(String, Replay)>,
}

const PATH: RGBColor = RGBColor(150, 150, 150);
const TRUTH: RGBColor = RGBColor(31, 119, 180);
const ESTIMATE: RGBColor = RGBColor(255, 127, 14);

impl Figure for CourseFigure {
    fn name(&self) -> &'static str {
        "course"
    }

    fn title(&self) -> String {
        "The course (figure 3): target path and orientations, localized and true path".into()
    }

    fn size(&self) -> (u32, u32) {
        (1000, 900)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        // One scale for both axes and every panel, so that the runs compare and angles are true.
        let (mut x, mut y) = ((f64::INFINITY, f64::NEG_INFINITY), (f64::INFINITY, f64::NEG_INFINITY));
        for row in self.runs.iter().flat_map(|(_, r)| &r.trajectory) {
            for p in [row.on_path, row.truth] {
                x = (x.0.min(p.x_mm), x.1.max(p.x_mm));
                y = (y.0.min(p.y_mm), y.1.max(p.y_mm));
            }
        }
        if !x.0.is_finite() {
            (x, y) = ((0.0, 1.0), (0.0, 1.0));
        }
        let panels = root.split_evenly((self.runs.len().max(1), 1));
        let (width, height) = panels[0].dim_in_pixel();
        // The plotting area inside the labels and the caption.
        let (plot_w, plot_h) = ((width as f64 - 80.0).max(10.0), (height as f64 - 70.0).max(10.0));
        let mm_per_pixel = ((x.1 - x.0) / plot_w).max((y.1 - y.0) / plot_h) * 1.1;
        let centred = |(low, high): (f64, f64), pixels: f64| {
            let middle = (low + high) / 2.0;
            (middle - mm_per_pixel * pixels / 2.0)..(middle + mm_per_pixel * pixels / 2.0)
        };
        let arrow = 25.0 * mm_per_pixel;
        for (panel, (label, replay)) in panels.iter().zip(&self.runs) {
            let mut chart = ChartBuilder::on(panel)
                .caption(format!("{label}: F = {:.1}", replay.outcome.combined), (FONT, 16))
                .margin(10)
                .x_label_area_size(30)
                .y_label_area_size(50)
                .build_cartesian_2d(centred(x, plot_w), centred(y, plot_h))?;
            chart
                .configure_mesh()
                .x_desc("x (mm)")
                .y_desc("y (mm)")
                .x_label_formatter(&|v| format!("{v:.0}"))
                .y_label_formatter(&|v| format!("{v:.0}"))
                .label_style((FONT, 12))
                .draw()?;
            let rows = &replay.trajectory;
            chart
                .draw_series(LineSeries::new(
                    rows.iter().map(|r| (r.on_path.x_mm, r.on_path.y_mm)),
                    PATH.stroke_width(3),
                ))?
                .label("target path")
                .legend(legend_line(PATH));
            // The orientation the course asks for, every 30 frames.
            chart.draw_series(rows.iter().step_by(30).map(|r| {
                let (x, y, t) = (r.on_path.x_mm, r.on_path.y_mm, r.on_path.theta_rad);
                PathElement::new(vec![(x, y), (x + arrow * t.cos(), y + arrow * t.sin())], BLACK.mix(0.6))
            }))?;
            chart
                .draw_series(LineSeries::new(rows.iter().map(|r| (r.truth.x_mm, r.truth.y_mm)), TRUTH.stroke_width(2)))?
                .label("true path")
                .legend(legend_line(TRUTH));
            chart
                .draw_series(
                    rows.iter().filter_map(|r| r.estimate).map(|p| Circle::new((p.x_mm, p.y_mm), 1, ESTIMATE.filled())),
                )?
                .label("localized")
                .legend(legend_line(ESTIMATE));
            chart.configure_series_labels().label_font((FONT, 11)).background_style(WHITE.mix(0.85)).draw()?;
        }
        Ok(())
    }
}
