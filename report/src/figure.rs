//! One figure, drawn once for each backend: SVG for the page and for editing, PNG for
//! anything that shows pictures. PNG text needs a font in the binary (DejaVu Sans), since a
//! fresh machine may have none.

use anyhow::Context;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Once;

/// The font family every figure names.
pub const FONT: &str = "sans-serif";

pub trait Figure {
    /// The file name, without extension.
    fn name(&self) -> &'static str;
    /// What the figure shows, as the page's heading for it.
    fn title(&self) -> String;
    fn size(&self) -> (u32, u32) {
        (1000, 560)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static;
}

/// A figure written to disk.
pub struct Rendered {
    pub name: &'static str,
    pub title: String,
    pub svg: String,
    pub files: [PathBuf; 2],
}

fn register_font() {
    static REGISTERED: Once = Once::new();
    REGISTERED.call_once(|| {
        for style in [FontStyle::Normal, FontStyle::Bold] {
            if plotters::style::register_font(FONT, style, dejavu::sans::regular()).is_err() {
                tracing::warn!("the embedded font could not be loaded; PNG figures will have no text");
            }
        }
    });
}

/// Draws `figure` as `OUT/NAME.svg` and `OUT/NAME.png`.
pub fn render(figure: &impl Figure, out: &Path) -> anyhow::Result<Rendered> {
    register_font();
    let name = figure.name();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, figure.size()).into_drawing_area();
        root.fill(&WHITE)?;
        figure.draw(&root).with_context(|| format!("drawing {name}"))?;
        root.present()?;
    }
    let svg_path = out.join(format!("{name}.svg"));
    std::fs::write(&svg_path, &svg).with_context(|| format!("cannot write {}", svg_path.display()))?;
    let png_path = out.join(format!("{name}.png"));
    {
        let root = BitMapBackend::new(&png_path, figure.size()).into_drawing_area();
        root.fill(&WHITE)?;
        figure.draw(&root).with_context(|| format!("drawing {name}"))?;
        root.present().with_context(|| format!("cannot write {}", png_path.display()))?;
    }
    Ok(Rendered { name, title: figure.title(), svg, files: [svg_path, png_path] })
}

/// A range around `values` with a margin, never empty, for an axis.
pub fn padded_range(values: impl IntoIterator<Item = f64>) -> std::ops::Range<f64> {
    let (mut low, mut high) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.into_iter().filter(|v| v.is_finite()) {
        low = low.min(v);
        high = high.max(v);
    }
    if !low.is_finite() {
        return 0.0..1.0;
    }
    let margin = ((high - low) * 0.06).max(1e-9 + high.abs().max(low.abs()) * 1e-3);
    (low - margin)..(high + margin)
}

/// A colour from blue (0) through green to red (1).
pub fn heat(t: f64) -> HSLColor {
    HSLColor((1.0 - t.clamp(0.0, 1.0)) * 0.66, 0.85, 0.45)
}

/// A legend entry that is a small square, so that a figure's data points are its only circles.
pub fn legend_square<C: Color>(color: C) -> impl Fn((i32, i32)) -> Rectangle<(i32, i32)> {
    let style = color.filled();
    move |(x, y)| Rectangle::new([(x, y - 5), (x + 10, y + 5)], style)
}

pub fn legend_line(color: RGBColor) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
}

/// The legend of a panel whose data fill its top: boxed, in the lower right corner.
pub fn lower_right_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font((FONT, 14))
        .draw()?;
    Ok(())
}

/// A panel with the generations along x (0 to `generations - 1`, one label each) and `y`.
pub fn generation_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    caption_size: u32,
    generations: u32,
    y: std::ops::Range<f64>,
    y_desc: &str,
) -> anyhow::Result<ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>>
where
    DB::ErrorType: 'static,
{
    let generations = generations.max(1);
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, caption_size))
        .margin(10)
        .x_label_area_size(32)
        .y_label_area_size(56)
        .build_cartesian_2d(-0.5..generations as f64 - 0.5, y)?;
    chart
        .configure_mesh()
        .x_desc("generation")
        .x_labels(generations as usize)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| compact(*v))
        .y_desc(y_desc)
        .label_style((FONT, 12))
        .draw()?;
    Ok(chart)
}

/// An axis label that fits: 4.5e6 rather than 4500000.0.
fn compact(v: f64) -> String {
    match v.abs() {
        a if a >= 1e5 => format!("{v:.1e}"),
        a if a >= 100.0 || a == 0.0 => format!("{v:.0}"),
        a if a >= 1.0 => format!("{v:.1}"),
        a if a >= 0.01 => format!("{v:.3}"),
        _ => format!("{v:.1e}"),
    }
}
