//! True against predicted azimuth in 8 bins of 45° (`inn3d eval rendered` writes it per model,
//! JSON and PNG): where a model's views flip, e.g. side views (|az| 60–120°) answered as back
//! views (beyond 135°), the error real chair photos show.

use std::path::Path;

use plotters::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{ModelError, Result};

/// Bins of 45°, centred on 0°, 45°, …, 315° (bin 4 is the back view, 180°).
pub const BINS: usize = 8;
const BIN_DEG: f64 = 360.0 / BINS as f64;

/// The confusion of one lifting method on one test set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AzimuthConfusion {
    pub method: String,
    /// Bin centres in degrees, (−180, 180]: 0 is the front towards the camera.
    pub bins_deg: Vec<f64>,
    /// `counts[true bin][predicted bin]`; samples without an answer are left out.
    pub counts: Vec<Vec<usize>>,
    /// Samples whose true view is a side view (|az| 60–120°).
    pub side_views: usize,
    /// Of those, answered beyond |az| 135° (a back view).
    pub side_answered_back: usize,
}

/// The bin of an azimuth in degrees.
fn bin(deg: f64) -> usize {
    ((deg / BIN_DEG).round() as i64).rem_euclid(BINS as i64) as usize
}

/// Wraps an azimuth in radians to degrees in (−180, 180].
pub fn wrapped_deg(radians: f64) -> f64 {
    crate::camera::wrap_angle(radians).to_degrees()
}

impl AzimuthConfusion {
    /// From true and predicted azimuths (radians; `None`: no answer).
    pub fn new(method: &str, truth: &[f64], predicted: &[Option<f64>]) -> AzimuthConfusion {
        let mut counts = vec![vec![0; BINS]; BINS];
        let (mut side_views, mut side_answered_back) = (0, 0);
        for (t, p) in truth.iter().zip(predicted) {
            let Some(p) = p else { continue };
            let (t, p) = (wrapped_deg(*t), wrapped_deg(*p));
            counts[bin(t)][bin(p)] += 1;
            if (60.0..=120.0).contains(&t.abs()) {
                side_views += 1;
                side_answered_back += usize::from(p.abs() > 135.0);
            }
        }
        let bins_deg = (0..BINS).map(|i| wrapped_deg((i as f64 * BIN_DEG).to_radians())).collect();
        AzimuthConfusion { method: method.into(), bins_deg, counts, side_views, side_answered_back }
    }

    /// The share of side views answered as back views.
    pub fn side_to_back(&self) -> f64 {
        self.side_answered_back as f64 / self.side_views.max(1) as f64
    }

    /// Markdown: one row per true bin, one column per predicted bin, counts.
    pub fn format_table(&self) -> String {
        let header: Vec<String> = self.bins_deg.iter().map(|d| format!("{d:.0}°")).collect();
        let mut s = format!(
            "Azimuth confusion of {} (rows: true, columns: predicted, 45° bins); side views (|az| 60-120°) answered beyond 135°: {} of {} ({:.1} %)\n\
             | true \\ predicted | {} |\n|---|{}\n",
            self.method,
            self.side_answered_back,
            self.side_views,
            100.0 * self.side_to_back(),
            header.join(" | "),
            "---|".repeat(BINS)
        );
        for (label, row) in header.iter().zip(&self.counts) {
            let cells: Vec<String> = row.iter().map(usize::to_string).collect();
            s += &format!("| {label} | {} |\n", cells.join(" | "));
        }
        s
    }

    /// The matrix as a 560×560 PNG, each row shaded by its share of the true bin's samples.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        crate::plot::register_font();
        let plot_error = |e: &dyn std::fmt::Display| ModelError::Plot { path: path.into(), reason: e.to_string() };
        let root = BitMapBackend::new(path, (560, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_error(&e))?;
        let title = format!("{}: true (rows) against predicted azimuth", self.method);
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            // A segmented 0..n range has a segment for each of 0..=n.
            .build_cartesian_2d((0..BINS - 1).into_segmented(), (0..BINS - 1).into_segmented())
            .map_err(|e| plot_error(&e))?;
        // Labels at the bins' centres, none at their edges.
        let label = |v: &SegmentValue<usize>| match v {
            SegmentValue::CenterOf(i) => self.bins_deg.get(*i).map(|d| format!("{d:.0}")).unwrap_or_default(),
            _ => String::new(),
        };
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("predicted azimuth (°)")
            .y_desc("true azimuth (°)")
            .x_label_formatter(&label)
            .y_label_formatter(&label)
            .draw()
            .map_err(|e| plot_error(&e))?;
        let cells = self.counts.iter().enumerate().flat_map(|(t, row)| {
            let total = row.iter().sum::<usize>().max(1) as f64;
            row.iter().enumerate().map(move |(p, &n)| (t, p, n as f64 / total))
        });
        chart
            .draw_series(cells.map(|(t, p, share)| {
                let shade = (255.0 * (1.0 - share)) as u8;
                let corner = |x: usize, y: usize| (SegmentValue::Exact(x), SegmentValue::Exact(y));
                Rectangle::new([corner(p, t), corner(p + 1, t + 1)], RGBColor(shade, shade, 255).filled())
            }))
            .map_err(|e| plot_error(&e))?;
        root.present().map_err(|e| plot_error(&e))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_side_view_answered_from_behind_is_counted_as_side_to_back() {
        let r = f64::to_radians;
        let truth = [r(90.0), r(-80.0), r(0.0), r(170.0)];
        let predicted = [Some(r(170.0)), Some(r(-90.0)), Some(r(10.0)), None];
        let c = AzimuthConfusion::new("m", &truth, &predicted);
        assert_eq!((c.side_views, c.side_answered_back), (2, 1));
        assert_eq!(c.counts[bin(90.0)][bin(170.0)], 1);
        assert_eq!(c.counts[0][0], 1);
        assert_eq!(c.counts.iter().flatten().sum::<usize>(), 3, "no answer, no count");
        assert_eq!(bin(-180.0), bin(180.0));
        assert!(c.format_table().contains("1 of 2 (50.0 %)"));
    }
}
