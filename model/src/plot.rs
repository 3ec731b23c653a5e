//! Line plots as PNG (loss curves, error against noise), with plotters. The font is DejaVu Sans,
//! embedded (`assets/fonts/`, its license beside it), so plots need no system fonts.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;

use crate::error::{ModelError, Result};

static FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Registers the embedded font as plotters' `sans-serif` (once).
pub(crate) fn register_font() {
    REGISTER.call_once(|| {
        // The bytes are a valid TTF shipped with the crate; a failure would show as missing text.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// One named line of `(x, y)` points.
#[derive(Debug, Clone)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

/// A figure: title, axis labels, and whether the y axis is logarithmic.
#[derive(Debug, Clone)]
pub struct LinePlot<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub log_y: bool,
    pub series: &'a [Series],
}

const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
];

impl LinePlot<'_> {
    /// The points of `s` that can be drawn: finite, and positive on a logarithmic y axis.
    fn drawable(&self, s: &Series) -> Vec<(f64, f64)> {
        s.points.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite() && (!self.log_y || p.1 > 0.0)).collect()
    }

    /// Writes the figure as an 800×500 PNG.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        register_font();
        let points: Vec<(f64, f64)> = self.series.iter().flat_map(|s| self.drawable(s)).collect();
        if points.is_empty() {
            return Err(ModelError::Plot {
                path: path.into(),
                reason: format!("'{}' has no finite points", self.title),
            });
        }
        let (x0, x1) = bounds(points.iter().map(|p| p.0));
        let (y0, y1) = bounds(points.iter().map(|p| p.1));
        let plot_error = |e: &dyn std::fmt::Display| ModelError::Plot { path: path.into(), reason: e.to_string() };
        let root = BitMapBackend::new(path, (800, 500)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_error(&e))?;
        let mut chart = ChartBuilder::on(&root);
        chart.caption(self.title, ("sans-serif", 22)).margin(12).x_label_area_size(45).y_label_area_size(70);
        if self.log_y {
            let mut c =
                chart.build_cartesian_2d(x0..x1, (y0 * 0.9..y1 * 1.1).log_scale()).map_err(|e| plot_error(&e))?;
            c.configure_mesh().x_desc(self.x_label).y_desc(self.y_label).draw().map_err(|e| plot_error(&e))?;
            self.draw_lines(&mut c).map_err(|e| plot_error(&e))?;
        } else {
            let pad = (y1 - y0).max(1e-9) * 0.05;
            let mut c = chart
                .build_cartesian_2d(x0..x1, (y0 - pad).min(0.0f64.max(y0 - pad))..y1 + pad)
                .map_err(|e| plot_error(&e))?;
            c.configure_mesh().x_desc(self.x_label).y_desc(self.y_label).draw().map_err(|e| plot_error(&e))?;
            self.draw_lines(&mut c).map_err(|e| plot_error(&e))?;
        }
        root.present().map_err(|e| plot_error(&e))?;
        Ok(())
    }

    fn draw_lines<'a, DB: DrawingBackend + 'a, X, Y>(
        &self,
        chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    ) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>>
    where
        X: Ranged<ValueType = f64>,
        Y: Ranged<ValueType = f64>,
    {
        for (i, s) in self.series.iter().enumerate() {
            let colour = COLOURS[i % COLOURS.len()];
            let pts = self.drawable(s);
            chart
                .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))?
                .label(s.name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
            if pts.len() <= 20 {
                chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, colour.filled())))?;
            }
        }
        chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
        Ok(())
    }
}

fn bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if hi > lo { (lo, hi) } else { (lo - 0.5, hi + 0.5) }
}
