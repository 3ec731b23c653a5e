//! A run's log: `metrics.csv` (one row per step, the validation's cells at checkpoints, kept
//! across a resume up to the checkpoint) and `loss.png`, as `learner::fit` writes them.

use std::fs;
use std::io::Write;
use std::path::Path;

use super::learner::{Metric, Validation};
use crate::error::{Result, io_error};
use crate::plot::{LinePlot, Series};

/// The labels of a run's loss plot (`loss.png`: the smoothed training loss and the validation
/// loss against the step).
pub(crate) struct LossPlot {
    pub title: String,
    pub y_label: &'static str,
    pub log_y: bool,
}

/// `metrics.csv` as a run writes it: the rows a resumed run keeps, then one row per step,
/// flushed at every checkpoint; its lines are kept for the loss plot.
pub(crate) struct MetricsCsv {
    path: std::path::PathBuf,
    file: std::io::BufWriter<fs::File>,
    lines: Vec<String>,
}

impl MetricsCsv {
    /// `out_dir/metrics.csv` for a run (re)started at `start`: the header, then the rows up to
    /// `start` of the file there (a resumed run drops what it wrote after its checkpoint).
    pub fn resume(out_dir: &Path, header: &str, start: u64) -> Result<MetricsCsv> {
        fs::create_dir_all(out_dir).map_err(io_error(out_dir))?;
        let path = out_dir.join("metrics.csv");
        let lines = csv_lines_up_to(&path, start)?;
        let mut file = std::io::BufWriter::new(fs::File::create(&path).map_err(io_error(&path))?);
        for line in std::iter::once(header).chain(lines.iter().map(String::as_str)) {
            writeln!(file, "{line}").map_err(io_error(&path))?;
        }
        Ok(MetricsCsv { path, file, lines })
    }

    pub fn push(&mut self, line: String, flush: bool) -> Result<()> {
        writeln!(self.file, "{line}").map_err(io_error(&self.path))?;
        self.lines.push(line);
        if flush {
            self.file.flush().map_err(io_error(&self.path))?;
        }
        Ok(())
    }

    pub fn finish(mut self) -> Result<Vec<String>> {
        self.file.flush().map_err(io_error(&self.path))?;
        Ok(self.lines)
    }
}

pub(crate) fn csv_header(parts: &[&str], validates: &[Metric]) -> String {
    let mut columns = vec!["step", "loss"];
    columns.extend(parts);
    columns.extend(["lr", "samples_per_s", "elapsed_s"]);
    columns.extend(validates.iter().map(|m| m.column()));
    columns.join(",")
}

/// One `metrics.csv` row: step, loss, its parts, `[lr, samples/s, elapsed s]`, and the
/// validation's cells (empty between checkpoints).
pub(crate) fn csv_line(
    step: u64,
    loss: f64,
    parts: &[f64],
    [lr, rate, elapsed]: [f64; 3],
    (validates, v): (&[Metric], Option<&Validation>),
) -> String {
    let mut cells = vec![step.to_string(), format!("{loss:.6}")];
    cells.extend(parts.iter().map(|p| format!("{p:.6}")));
    cells.extend([format!("{lr:.3e}"), format!("{rate:.1}"), format!("{elapsed:.2}")]);
    cells.extend(validates.iter().map(|&m| v.map_or(String::new(), |v| v.cell(m))));
    cells.join(",")
}

/// The column of the validation loss in `metrics.csv`, when the stage measures it.
pub(crate) fn validation_loss_column(parts: &[&str], validates: &[Metric]) -> Option<usize> {
    let before = 2 + parts.len() + 3;
    validates.iter().position(|&m| m == Metric::Loss).map(|i| before + i)
}

/// Training loss (smoothed over 1 % of the run) and validation loss against the step, from the
/// CSV lines.
pub(crate) fn write_loss_plot(
    path: &Path,
    plot: &LossPlot,
    lines: &[String],
    validation_column: Option<usize>,
) -> Result<()> {
    let rows: Vec<Vec<&str>> = lines.iter().map(|l| l.split(',').collect()).collect();
    let num = |r: &Vec<&str>, i: usize| r.get(i).and_then(|v| v.parse::<f64>().ok());
    let window = (rows.len() / 100).max(1);
    let train: Vec<(f64, f64)> = rows
        .chunks(window)
        .filter_map(|c| {
            let step = num(&c[c.len() - 1], 0)?;
            let mean = c.iter().filter_map(|r| num(r, 1)).sum::<f64>() / c.len() as f64;
            Some((step, mean))
        })
        .collect();
    let val: Vec<(f64, f64)> = validation_column
        .map(|col| rows.iter().filter_map(|r| Some((num(r, 0)?, num(r, col)?))).collect())
        .unwrap_or_default();
    let series =
        [Series { name: "train (smoothed)".into(), points: train }, Series { name: "validation".into(), points: val }];
    LinePlot { title: &plot.title, x_label: "step", y_label: plot.y_label, log_y: plot.log_y, series: &series }
        .write_png(path)
}

/// The data lines of an existing `metrics.csv` whose step (first column) is at most `up_to`
/// (a resumed run drops what it wrote after its checkpoint).
fn csv_lines_up_to(path: &std::path::Path, up_to: u64) -> Result<Vec<String>> {
    if up_to == 0 || !path.exists() {
        return Ok(Vec::new());
    }
    let text = std::fs::read_to_string(path).map_err(io_error(path))?;
    Ok(text
        .lines()
        .skip(1)
        .filter(|l| l.split(',').next().and_then(|s| s.parse::<u64>().ok()).is_some_and(|s| s <= up_to))
        .map(str::to_string)
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_match_their_header_and_the_plot_reads_the_validation_loss() {
        let parts = ["param_loss", "kp3d_loss"];
        let header = csv_header(&parts, &[Metric::Loss, Metric::Pck]);
        assert_eq!(header, "step,loss,param_loss,kp3d_loss,lr,samples_per_s,elapsed_s,validation_loss,validation_pck");
        let v = Validation { loss: 0.25, pck: 0.5 };
        let row = csv_line(7, 1.5, &[1.0, 0.05], [1e-3, 64.0, 2.5], (&[Metric::Loss, Metric::Pck], Some(&v)));
        assert_eq!(row, "7,1.500000,1.000000,0.050000,1.000e-3,64.0,2.50,0.250000,0.5000");
        let column = validation_loss_column(&parts, &[Metric::Loss, Metric::Pck]).unwrap();
        assert_eq!(header.split(',').nth(column), Some("validation_loss"));
        assert_eq!(row.split(',').nth(column), Some("0.250000"));
        let between = csv_line(6, 1.5, &[1.0, 0.05], [1e-3, 64.0, 2.5], (&[Metric::Loss, Metric::Pck], None));
        assert_eq!(between.split(',').count(), header.split(',').count(), "empty validation cells keep the columns");
        assert_eq!(validation_loss_column(&[], &[Metric::Pck]), None, "a stage without a validation loss plots none");
    }
}
