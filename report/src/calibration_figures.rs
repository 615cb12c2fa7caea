//! The calibration's figures: the boundary points coloured by their remaining error (the
//! paper's figure 5), the error per iteration (6b), and the small, medium and maximum speeds
//! in the eight walk directions, one calibration against another (6a).

use crate::calibration_data::CalibrationData;
use crate::figure::{FONT, Figure, heat, legend_line, padded_range};
use gaitfarm_protocol::walk_polar::DIRECTIONS;
use plotters::coord::Shift;
use plotters::prelude::*;

pub struct BoundaryFigure<'a> {
    pub calibration: &'a CalibrationData,
}

impl Figure for BoundaryFigure<'_> {
    fn name(&self) -> &'static str {
        "calibration-points"
    }

    fn title(&self) -> String {
        "The boundary points (figure 5), at their requested speeds, coloured by the error left after the last round"
            .into()
    }

    fn size(&self) -> (u32, u32) {
        (900, 700)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        let c = self.calibration;
        let worst =
            c.last_round.iter().filter_map(|(_, m)| m.as_ref()).map(|m| c.remaining_error(m)).fold(0.0, f64::max);
        let (area, scale) = root.split_horizontally(root.dim_in_pixel().0 - 150);
        // Symmetric ranges around the points' own speeds, so that they fill the cube.
        let requests: Vec<_> = c.last_round.iter().map(|(point, _)| c.table.request_at(*point)).collect();
        let reach = |speed: fn(&gaitfarm_protocol::walk::WalkRequest) -> f64, floor: f64| {
            requests.iter().map(|r| speed(r).abs()).fold(floor, f64::max) * 1.1
        };
        let limit = reach(|r| r.forward_mm_s.abs().max(r.left_mm_s.abs()), 1.0);
        let turn = reach(|r| r.turn_rad_s, 0.01);
        let mut chart = ChartBuilder::on(&area)
            .caption(
                format!(
                    "{} boundary points, {} ({} not measurable)",
                    c.last_round.len() + 1,
                    c.label(),
                    c.unmeasured.last().copied().unwrap_or(0)
                ),
                (FONT, 18),
            )
            .margin(10)
            .build_cartesian_3d(-limit..limit, -turn..turn, -limit..limit)?;
        chart.with_projection(|mut p| {
            p.pitch = 0.45;
            p.yaw = 0.6;
            p.scale = 0.85;
            p.into_matrix()
        });
        chart
            .configure_axes()
            .label_style((FONT, 12))
            .x_formatter(&|v| format!("{v:.0}"))
            .z_formatter(&|v| format!("{v:.0}"))
            .y_formatter(&|v| format!("{v:.1}"))
            .draw()?;
        // x: forward (mm/s), y (up): turning (rad/s), z: sideways (mm/s).
        chart.draw_series(c.last_round.iter().filter_map(|(_, m)| {
            let m = m.as_ref()?;
            let r = &m.requested;
            let t = if worst > 0.0 { c.remaining_error(m) / worst } else { 0.0 };
            Some(Circle::new((r.forward_mm_s, r.turn_rad_s, r.left_mm_s), 4, heat(t).filled()))
        }))?;
        chart.draw_series(c.last_round.iter().filter(|(_, m)| m.is_none()).map(|(point, _)| {
            let r = c.table.request_at(*point);
            Cross::new((r.forward_mm_s, r.turn_rad_s, r.left_mm_s), 5, BLACK.stroke_width(2))
        }))?;
        // Standing: the origin.
        chart.draw_series(std::iter::once(Rectangle::new([(0.0, 0.0, 0.0), (0.0, 0.0, 0.0)], BLACK.filled())))?;
        chart.draw_series(std::iter::once(Text::new("forward mm/s", (limit, -turn, -limit), (FONT, 13))))?;
        chart.draw_series(std::iter::once(Text::new("turn rad/s", (-limit, turn, -limit), (FONT, 13))))?;
        chart.draw_series(std::iter::once(Text::new("sideways mm/s", (-limit, -turn, limit), (FONT, 13))))?;
        // The colour scale.
        let mut bar = ChartBuilder::on(&scale)
            .margin(30)
            .margin_right(60)
            .y_label_area_size(50)
            .caption("error", (FONT, 14))
            .build_cartesian_2d(0.0..1.0, 0.0..worst.max(1e-6))?;
        bar.configure_mesh().disable_x_mesh().disable_x_axis().label_style((FONT, 12)).draw()?;
        let steps = 40;
        bar.draw_series((0..steps).map(|k| {
            let (a, b) = (k as f64 / steps as f64, (k + 1) as f64 / steps as f64);
            Rectangle::new([(0.0, a * worst), (1.0, b * worst)], heat(a).filled())
        }))?;
        Ok(())
    }
}

pub struct ErrorFigure<'a> {
    pub calibration: &'a CalibrationData,
}

impl Figure for ErrorFigure<'_> {
    fn name(&self) -> &'static str {
        "calibration-error"
    }

    fn title(&self) -> String {
        "Mean speed error per iteration (figure 6b), normalised".into()
    }

    fn size(&self) -> (u32, u32) {
        (800, 480)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        let errors = &self.calibration.errors;
        let rounds = errors.len().max(1) as f64;
        let high = errors.iter().copied().fold(0.0, f64::max).max(1e-6) * 1.15;
        let mut chart = ChartBuilder::on(root)
            .caption(format!("speed error, {}", self.calibration.label()), (FONT, 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .build_cartesian_2d(-0.3..rounds - 0.7, 0.0..high)?;
        chart
            .configure_mesh()
            .x_desc("iteration (0: before any adjustment)")
            .y_desc("mean error")
            .x_labels(errors.len().max(2))
            .x_label_formatter(&|x| format!("{x:.0}"))
            .label_style((FONT, 13))
            .draw()?;
        let points: Vec<(f64, f64)> = errors.iter().enumerate().map(|(k, e)| (k as f64, *e)).collect();
        let color = RGBColor(31, 119, 180);
        chart.draw_series(LineSeries::new(points.clone(), color.stroke_width(2)))?;
        chart.draw_series(points.into_iter().map(|xy| Circle::new(xy, 5, color.filled())))?;
        Ok(())
    }
}

pub struct SpeedsFigure<'a> {
    /// This calibration, and others to compare it with.
    pub calibrations: Vec<(&'a str, &'a CalibrationData)>,
}

const LEVEL_COLORS: [RGBColor; 3] = [RGBColor(44, 160, 44), RGBColor(31, 119, 180), RGBColor(214, 39, 40)];

impl Figure for SpeedsFigure<'_> {
    fn name(&self) -> &'static str {
        "calibration-speeds"
    }

    fn title(&self) -> String {
        "Small, medium and maximum speed in the 8 walk directions, without turning (figure 6a)".into()
    }

    fn size(&self) -> (u32, u32) {
        (1000, 520)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        let speeds = |c: &CalibrationData| -> Vec<[f64; 3]> {
            (0..DIRECTIONS.len())
                .map(|direction| c.table.headings[direction * 5 + 2].map(|b| b.r * c.table.normalisation.linear_mm_s))
                .collect()
        };
        let range = padded_range(self.calibrations.iter().flat_map(|(_, c)| speeds(c)).flatten().flat_map(|v| [v, -v]));
        let panels = root.split_evenly((1, self.calibrations.len().max(1)));
        for (panel, (name, c)) in panels.iter().zip(&self.calibrations) {
            let mut chart = ChartBuilder::on(panel)
                .caption(format!("{name}: {}", c.label()), (FONT, 16))
                .margin(12)
                .x_label_area_size(30)
                .y_label_area_size(50)
                .build_cartesian_2d(range.clone(), range.clone())?;
            chart.configure_mesh().x_desc("sideways mm/s").y_desc("forward mm/s").label_style((FONT, 12)).draw()?;
            let by_direction = speeds(c);
            for (level, (label, color)) in ["small", "medium", "max"].iter().zip(LEVEL_COLORS).enumerate() {
                // Forward up, left to the left: a direction alpha (0 forward, counter-clockwise).
                let mut ring: Vec<(f64, f64)> = DIRECTIONS
                    .iter()
                    .zip(&by_direction)
                    .map(|(alpha, v)| (-v[level] * alpha.sin(), v[level] * alpha.cos()))
                    .collect();
                if let Some(first) = ring.first().copied() {
                    ring.push(first);
                }
                chart
                    .draw_series(LineSeries::new(ring.clone(), color.stroke_width(2)))?
                    .label(*label)
                    .legend(legend_line(color));
                chart.draw_series(
                    ring.into_iter().take(DIRECTIONS.len()).map(|xy| Circle::new(xy, 3, color.filled())),
                )?;
            }
            chart.configure_series_labels().label_font((FONT, 12)).background_style(WHITE.mix(0.85)).draw()?;
        }
        Ok(())
    }
}
