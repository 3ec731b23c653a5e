//! `inn3d retrieve`: every image of a folder ranked by distance to a query image in 3D structure
//! or viewpoint (the paper's image retrieval), with a contact sheet and the ranking as JSON.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use inn3d_model::draw;
use inn3d_model::image_objects::{self, RgbImage};
use inn3d_model::infer::Backend;
use inn3d_model::lifter::{LiftedObject, Lifter};
use inn3d_model::predict::Predictor;
use inn3d_model::retrieve::{self, RetrieveBy};

use super::args::{command_line, progress};

#[derive(Args)]
pub struct RetrieveCommand {
    #[arg(long)]
    model: PathBuf,
    /// `structure` (shape coefficients alpha) or `viewpoint` (rotation R).
    #[arg(long)]
    by: RetrieveBy,
    /// The query image (one object, the whole image as its crop).
    #[arg(long)]
    query: PathBuf,
    /// Folder of PNG/JPEG images to rank.
    dir: PathBuf,
    /// Results shown on the contact sheet.
    #[arg(long, default_value_t = 11)]
    top: usize,
    /// Contact sheet PNG: the query, then the results nearest first (bar: distance).
    #[arg(long, default_value = "retrieval.png")]
    sheet: PathBuf,
    /// The whole ranking as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    #[arg(long, default_value = "auto")]
    backend: Backend,
}

/// One image of the folder with its object.
type Item = (PathBuf, (RgbImage, LiftedObject));

impl RetrieveCommand {
    pub fn run(self) -> Result<()> {
        let mut lifter = Lifter::new(Predictor::load(&self.model, self.backend, 0)?);
        let skeleton = lifter.predictor().skeleton().clone();
        let (query_image, query) = first_object(&mut lifter, &self.query)?;
        let items = self.folder_objects(&mut lifter)?;
        let features = |o: &LiftedObject| retrieve::features(&skeleton, &o.prediction.params, self.by);
        let ranked =
            retrieve::rank(&features(&query), &items.iter().map(|(_, (_, o))| features(o)).collect::<Vec<_>>());
        let overlay = |image: &RgbImage, o: &LiftedObject| {
            draw::prediction_overlay(image, std::slice::from_ref(o), &skeleton.edges)
        };
        let tiles = ranked
            .iter()
            .take(self.top)
            .map(|&(i, d)| Ok((overlay(&items[i].1.0, &items[i].1.1)?, d)))
            .collect::<Result<Vec<_>>>()?;
        draw::save_png(&draw::retrieval_sheet(&overlay(&query_image, &query)?, &tiles, 160, 6)?, &self.sheet)?;
        let rows = ranking_rows(&ranked, &items, &query);
        self.report(&rows)
    }

    /// The first object of every image in the folder; an image that fails is logged and skipped.
    fn folder_objects(&self, lifter: &mut Lifter) -> Result<Vec<Item>> {
        let files = image_objects::image_files(&self.dir).with_context(|| format!("reading {}", self.dir.display()))?;
        if files.is_empty() {
            bail!("{}: no .png, .jpg or .jpeg files", self.dir.display());
        }
        let bar = progress(files.len() as u64, "retrieve");
        let mut items = Vec::new();
        for path in files {
            match first_object(lifter, &path) {
                Ok(item) => items.push((path, item)),
                Err(e) => tracing::warn!(file = %path.display(), error = %e, "skipped"),
            }
            bar.inc(1);
        }
        bar.finish_and_clear();
        Ok(items)
    }

    /// The ranking's head as a table on stdout, the whole of it as JSON where asked.
    fn report(&self, rows: &[serde_json::Value]) -> Result<()> {
        println!("{:>4}  {:>9}  {:>9}  file", "rank", "distance", "angle °");
        for r in rows.iter().take(self.top) {
            println!(
                "{:>4}  {:>9.4}  {:>9.1}  {}",
                r["rank"].as_u64().unwrap_or_default(),
                r["distance"].as_f64().unwrap_or(f64::NAN),
                r["viewpoint_angle_deg"].as_f64().unwrap_or(f64::NAN),
                r["file"].as_str().unwrap_or_default()
            );
        }
        let by = self.by;
        println!("{} images ranked by {by:?} -> {}", rows.len(), self.sheet.display());
        if let Some(j) = &self.json {
            let report = serde_json::json!({ "command": command_line(), "query": self.query, "by": format!("{by:?}").to_lowercase(), "ranking": rows });
            std::fs::write(j, serde_json::to_string_pretty(&report)?)
                .with_context(|| format!("writing {}", j.display()))?;
        }
        Ok(())
    }
}

/// The image and its first object (the whole image as its crop).
fn first_object(lifter: &mut Lifter, path: &Path) -> Result<(RgbImage, LiftedObject)> {
    let (picture, _, mut objects) = image_objects::predict_file(lifter, path, &[], None)?;
    Ok((picture, objects.remove(0)?))
}

/// One JSON row per ranked image: rank, file, distance, viewpoint angle to the query, pose, alpha.
fn ranking_rows(ranked: &[(usize, f64)], items: &[Item], query: &LiftedObject) -> Vec<serde_json::Value> {
    ranked
        .iter()
        .enumerate()
        .map(|(rank, &(i, d))| {
            let (path, (_, o)) = &items[i];
            let a = o.prediction.params.angles;
            serde_json::json!({
                "rank": rank + 1, "file": path, "distance": d,
                "viewpoint_angle_deg": retrieve::viewpoint_angle_deg(&query.prediction.params, &o.prediction.params),
                "azimuth_deg": a.azimuth.to_degrees(), "elevation_deg": a.elevation.to_degrees(),
                "alpha": o.prediction.params.alpha.as_slice(),
            })
        })
        .collect()
}
