//! `inn3d report`: the results pages' tables, generated from the measured JSON beside them, so
//! that a number in `docs/` cannot drift from its measurement (issue 21).
//!
//! A page keeps its prose by hand and marks each generated table:
//!
//! ```text
//! <!-- generated: rendered rendered_chair.json
//!   3D-INN => 3D-INN (shipped: stages 1, 2, 3)
//! -->
//! …the table, rewritten by `inn3d report`…
//! <!-- end generated -->
//! ```
//!
//! The first line names the kind of measurement and its JSON file (relative to the page); the
//! lines after it may rename the JSON's row labels for the page (`label => page label`), and for
//! `rendered` append a row of another evaluation of the same test set
//! (`+ other.json label => page label`). Kinds:
//! `rendered` (`inn3d eval rendered --json`), `confusion` (its azimuth confusion of the 3D-INN row), `synthetic` (`inn3d eval synthetic`'s `eval.json`),
//! `steadiness` (the node's `benches/pose_filter.rs --json`), `categories` (its
//! `benches/categories.rs --json`), `depth` (its `benches/depth.rs --json`)
//! and `baseline` (`inn3d eval baseline --json`), each printed as its command prints it; and
//! `models DIR`, the shipped models' summary from what their model.json recorded, one row per
//! `directory => label` line.

use std::fs;
use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::error::{ModelError, Result, io_error};
use crate::eval::depth_placement::DepthPlacement;
use crate::eval::process_load::CategoriesLoad;
use crate::eval::rendered::{RenderedEval, format_row, format_table};
use crate::eval::steadiness::{PathRow, format_path_table};
use crate::eval::synthetic::{Comparison, format_comparison};
use crate::eval::{BaselineRow, format_baseline_table};

const START: &str = "<!-- generated:";
const END: &str = "<!-- end generated -->";
/// The kinds a marker may name.
const KINDS: &str = "rendered, confusion, synthetic, steadiness, categories, depth, baseline, models";

/// Why a generated block of a results page cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("a marker never closed")]
    UnclosedMarker,
    #[error("no {END:?} after the block of {}", .0.display())]
    NoEndMarker(PathBuf),
    #[error("an empty marker")]
    EmptyMarker,
    #[error("{line:?}: expected {expected}")]
    MarkerLine { line: String, expected: &'static str },
    #[error("rows of other files are appended to `rendered` tables only, not {0:?}")]
    AppendedToOther(String),
    #[error("unknown kind {0:?} ({KINDS})")]
    UnknownKind(String),
    #[error("{}: {source}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: {source}", path.display())]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    #[error("{}: no {field:?}", file.display())]
    NoField { file: PathBuf, field: String },
    #[error("{}: {what}: {source}", file.display())]
    Shape {
        file: PathBuf,
        what: String,
        #[source]
        source: serde_json::Error,
    },
    #[error("{}: no row labelled {label:?}", file.display())]
    NoRow { file: PathBuf, label: String },
    #[error("{}: {what}", file.display())]
    Missing { file: PathBuf, what: &'static str },
}

type Made<T> = std::result::Result<T, ReportError>;

/// One marked block: what to generate and how to label its rows.
#[derive(Debug, Clone, PartialEq)]
struct Block {
    kind: String,
    json: PathBuf,
    renames: Vec<(String, String)>,
    /// Rows of other files: (file, its label, the page's label).
    appended: Vec<(PathBuf, String, String)>,
}

/// The value of a JSON file (relative to `dir`).
fn read_json(dir: &Path, file: &Path) -> Made<Value> {
    let path = dir.join(file);
    let text = fs::read_to_string(&path).map_err(|source| ReportError::Read { path: path.clone(), source })?;
    serde_json::from_str(&text).map_err(|source| ReportError::Json { path, source })
}

/// `value` as `T`; `what` names it in the error.
fn shaped<T: serde::de::DeserializeOwned>(value: Value, file: &Path, what: &str) -> Made<T> {
    serde_json::from_value(value).map_err(|source| ReportError::Shape { file: file.into(), what: what.into(), source })
}

/// The `field` of a JSON value read from `file`, as `T`.
fn field<T: serde::de::DeserializeOwned>(value: &Value, name: &str, file: &Path) -> Made<T> {
    let v = value.get(name).cloned().ok_or_else(|| ReportError::NoField { file: file.into(), field: name.into() })?;
    shaped(v, file, name)
}

impl Block {
    /// The start marker's text between `<!-- generated:` and `-->`.
    fn parse(spec: &str) -> Made<Block> {
        let mut lines = spec.lines().map(str::trim).filter(|l| !l.is_empty());
        let first = lines.next().ok_or(ReportError::EmptyMarker)?;
        let bad = |line: &str, expected| ReportError::MarkerLine { line: line.into(), expected };
        let (kind, json) = first.split_once(' ').ok_or_else(|| bad(first, "`KIND FILE.json`"))?;
        let (mut renames, mut appended) = (Vec::new(), Vec::new());
        for l in lines {
            let (from, to) = l.split_once("=>").ok_or_else(|| bad(l, "`label => page label`"))?;
            let to = to.trim().to_string();
            match from.trim().strip_prefix('+') {
                Some(other) => {
                    let (file, label) =
                        other.trim().split_once(' ').ok_or_else(|| bad(l, "`+ FILE.json label => page label`"))?;
                    appended.push((PathBuf::from(file), label.trim().to_string(), to));
                }
                None => renames.push((from.trim().to_string(), to)),
            }
        }
        if !appended.is_empty() && kind != "rendered" {
            return Err(ReportError::AppendedToOther(kind.into()));
        }
        Ok(Block { kind: kind.to_string(), json: PathBuf::from(json.trim()), renames, appended })
    }

    /// The table from the JSON file (relative to `dir`), rows renamed and appended; its title
    /// line apart from the table by a blank line.
    fn generate(&self, dir: &Path) -> Made<String> {
        if self.kind == "models" {
            return models_table(&dir.join(&self.json), &self.renames);
        }
        let file = &self.json;
        let value = read_json(dir, file)?;
        let mut table = match self.kind.as_str() {
            "rendered" => format_table(&field(&value, "evaluation", file)?),
            "confusion" => {
                let eval: RenderedEval = field(&value, "evaluation", file)?;
                let first = eval.azimuth_confusion.first().ok_or_else(|| ReportError::Missing {
                    file: file.clone(),
                    what: "no azimuth_confusion (inn3d eval rendered writes it)",
                })?;
                first.format_table()
            }
            "synthetic" => format_comparison(&field::<Comparison>(&value, "comparison", file)?),
            "steadiness" => format_path_table(&field::<Vec<PathRow>>(&value, "rows", file)?),
            "categories" => shaped::<CategoriesLoad>(value, file, "not a categories bench's JSON")?.format_table(),
            "depth" => shaped::<DepthPlacement>(value, file, "not a depth bench's JSON")?.format_table(),
            "baseline" => format_baseline_table(
                &field::<String>(&value, "category", file)?,
                &field::<Vec<BaselineRow>>(&value, "rows", file)?,
            ),
            other => return Err(ReportError::UnknownKind(other.into())),
        };
        let label_cell = |label: &str| format!("\n| {label} |");
        for (from, to) in &self.renames {
            if !table.contains(&label_cell(from)) {
                return Err(ReportError::NoRow { file: file.clone(), label: from.clone() });
            }
            table = table.replacen(&label_cell(from), &label_cell(to), 1);
        }
        for (other, label, to) in &self.appended {
            let eval: RenderedEval = field(&read_json(dir, other)?, "evaluation", other)?;
            let row = eval
                .rows
                .iter()
                .find(|r| r.method == *label)
                .ok_or_else(|| ReportError::NoRow { file: other.clone(), label: label.clone() })?;
            table += &format_row(&crate::eval::rendered::RenderedRow { method: to.clone(), ..row.clone() });
        }
        Ok(table.replacen('\n', "\n\n", 1))
    }
}

/// The shipped models' summary: per `(directory, label)` of `rows`, the held-out rendered test
/// set its model.json recorded (`inn3d eval rendered --record-metrics`: the estimator's PCK@0.1,
/// the 3D-INN row's azimuth within 30° and 3D average recall) and the directory's size.
fn models_table(models: &Path, rows: &[(String, String)]) -> Made<String> {
    let mut table = String::from(
        "| category | estimator PCK@0.1 | azimuth within 30° | 3D average recall | size |\n|---|---|---|---|---|\n",
    );
    for (name, label) in rows {
        let dir = models.join(name);
        let json = read_json(&dir, Path::new(crate::contract::MODEL_JSON))?;
        let metrics =
            json.pointer("/metrics/rendered_test_set/evaluation").cloned().ok_or_else(|| ReportError::Missing {
                file: dir.clone(),
                what: "no metrics.rendered_test_set (inn3d eval rendered --record-metrics)",
            })?;
        let eval: RenderedEval = shaped(metrics, &dir, "metrics.rendered_test_set")?;
        let row = eval.rows.iter().find(|r| r.method == "3D-INN").ok_or_else(|| ReportError::Missing {
            file: dir.clone(),
            what: "its recorded evaluation has no 3D-INN row",
        })?;
        let mut bytes = 0;
        let unreadable = |source| ReportError::Read { path: dir.clone(), source };
        for entry in fs::read_dir(&dir).map_err(unreadable)? {
            let meta = entry.and_then(|e| e.metadata()).map_err(unreadable)?;
            bytes += if meta.is_file() { meta.len() } else { 0 };
        }
        table += &format!(
            "| {label} | {:.1} % | {:.1} % | {:.1} | {:.1} MB |\n",
            100.0 * eval.estimator_pck,
            row.azimuth_accuracy_30,
            row.rmse_3d_average_recall,
            bytes as f64 / 1e6
        );
    }
    Ok(table)
}

/// `page` (the text of a Markdown file in `dir`) with every generated block made anew, and the
/// number of blocks.
pub fn regenerate(page: &str, dir: &Path, name: &Path) -> Result<(String, usize)> {
    let bad = |source: ReportError| ModelError::Report { page: name.to_path_buf(), source };
    let mut out = String::with_capacity(page.len());
    let mut rest = page;
    let mut blocks = 0;
    while let Some(start) = rest.find(START) {
        let spec_end = rest[start..].find("-->").map(|i| start + i).ok_or_else(|| bad(ReportError::UnclosedMarker))?;
        let block = Block::parse(&rest[start + START.len()..spec_end]).map_err(bad)?;
        let body_start = spec_end + "-->".len();
        let end = rest[body_start..]
            .find(END)
            .map(|i| body_start + i)
            .ok_or_else(|| bad(ReportError::NoEndMarker(block.json.clone())))?;
        out.push_str(&rest[..body_start]);
        out.push('\n');
        out.push_str(&block.generate(dir).map_err(bad)?);
        out.push_str(END);
        rest = &rest[end + END.len()..];
        blocks += 1;
    }
    out.push_str(rest);
    Ok((out, blocks))
}

/// What `report` found: pages with generated blocks, how many blocks, and the pages whose text
/// was (or, when checking, would be) changed.
#[derive(Debug, Default)]
pub struct ReportSummary {
    pub pages: usize,
    pub blocks: usize,
    pub stale: Vec<PathBuf>,
}

/// Regenerates the blocks of every `*.md` among `paths` (files, or folders searched
/// recursively); with `write` false only reports the pages that are not current.
pub fn report(paths: &[PathBuf], write: bool) -> Result<ReportSummary> {
    let mut summary = ReportSummary::default();
    let mut pages = Vec::new();
    for path in paths {
        match path.is_dir() {
            true => pages.extend(markdown_files(path)?),
            false => pages.push(path.clone()),
        }
    }
    for page in pages {
        let text = fs::read_to_string(&page).map_err(io_error(&page))?;
        let dir = page.parent().unwrap_or(Path::new("."));
        let (fresh, blocks) = regenerate(&text, dir, &page)?;
        if blocks == 0 {
            continue;
        }
        summary.pages += 1;
        summary.blocks += blocks;
        if fresh != text {
            if write {
                fs::write(&page, &fresh).map_err(io_error(&page))?;
            }
            summary.stale.push(page);
        }
    }
    Ok(summary)
}

/// The Markdown files under `dir`, sorted.
fn markdown_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    let mut pending = vec![dir.to_path_buf()];
    while let Some(d) = pending.pop() {
        for entry in fs::read_dir(&d).map_err(io_error(&d))? {
            let path = entry.map_err(io_error(&d))?.path();
            if path.is_dir() {
                pending.push(path);
            } else if path.extension().is_some_and(|e| e == "md") {
                files.push(path);
            }
        }
    }
    files.sort();
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markers_parse_with_renames_and_refuse_what_they_cannot_read() {
        let b = Block::parse(" rendered a.json\n  3D-INN => 3D-INN (shipped)\n").unwrap();
        assert_eq!(b.kind, "rendered");
        assert_eq!(b.json, PathBuf::from("a.json"));
        assert_eq!(b.renames, [("3D-INN".to_string(), "3D-INN (shipped)".to_string())]);
        let b = Block::parse("rendered a.json\n + b.json scratch => scratch (b)").unwrap();
        assert_eq!(b.appended, [(PathBuf::from("b.json"), "scratch".to_string(), "scratch (b)".to_string())]);
        assert!(Block::parse("baseline a.json\n + b.json x => y").is_err());
        assert!(Block::parse("rendered").is_err());
        assert!(Block::parse("rendered a.json\n no arrow").is_err());
        let dir = std::env::temp_dir();
        let page = "x <!-- generated: rendered no-such.json --> y";
        assert!(regenerate(page, &dir, Path::new("p.md")).is_err(), "no end marker");
        let page = "<!-- generated: rendered no-such-file.json -->\n<!-- end generated -->";
        assert!(regenerate(page, &dir, Path::new("p.md")).is_err(), "no JSON file");
    }

    #[test]
    fn a_confusion_block_reads_the_azimuth_confusion_back_from_an_evaluation() {
        use crate::eval::azimuth_confusion::AzimuthConfusion;
        let r = f64::to_radians;
        let confusion = AzimuthConfusion::new("3D-INN", &[r(90.0), r(0.0)], &[Some(r(180.0)), Some(r(0.0))]);
        let eval = RenderedEval {
            category: "chair".into(),
            model: "m".into(),
            test_seed: 1,
            samples: 2,
            render: crate::render::RenderConfig::default(),
            estimator_pck: 0.5,
            estimator_pcp: 0.5,
            estimator_average_error: 1.0,
            mirror_averaging: false,
            estimator_int8: false,
            rows: vec![],
            azimuth_confusion: vec![confusion.clone()],
        };
        let dir = tempfile::tempdir().unwrap();
        let json = serde_json::json!({ "evaluation": eval });
        fs::write(dir.path().join("r.json"), serde_json::to_string(&json).unwrap()).unwrap();
        let page = "<!-- generated: confusion r.json -->\nold\n<!-- end generated -->\n";
        let (out, blocks) = regenerate(page, dir.path(), Path::new("p.md")).unwrap();
        assert_eq!(blocks, 1);
        assert!(out.contains(&confusion.format_table().replacen('\n', "\n\n", 1)), "{out}");
        assert!(out.contains("1 of 1 (100.0 %)") && !out.contains("old"));
    }
}
