//! Data and asset commands: `skeleton`, `synth`, `render`, `meshes`, `fp16`, `assets`, `report`.

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use indicatif::ProgressBar;
use inn3d_model::coco::CocoFile;
use inn3d_model::contract::{MODEL_JSON, ModelJson};
use inn3d_model::draw;
use inn3d_model::image_objects::{self};
use inn3d_model::meshes::{self, MeshLibrary, MeshSplit};
use inn3d_model::render::{self, Renderer};
use inn3d_model::skeleton::{Skeleton, cad_cars, keypointnet, validation};
use inn3d_model::synth::{Generator, SynthConfig, SynthTensors, write_safetensors};
use rayon::prelude::*;
use std::path::PathBuf;

use super::args::{RenderArgs, SynthArgs, progress};

#[derive(Subcommand)]
pub enum MeshesCommand {
    /// Places keypoints on the tables, chairs, sofas and beds of unpacked Sweet Home 3D catalogues
    /// (`scripts/fetch-sweethome3d DIR`) and writes a mesh library (OUT/library.json, the OBJ/MTL
    /// files, a quarter of each category held out for the test set: model/assets/heldout_meshes.txt,
    /// else every fourth by id; refused meshes with why).
    Import(ImportCommand),
}

impl MeshesCommand {
    pub fn run(self) -> Result<()> {
        match self {
            MeshesCommand::Import(c) => c.run(),
        }
    }
}

#[derive(Args)]
pub struct ImportCommand {
    /// Directory holding the catalogues (each with PluginFurnitureCatalog.properties).
    #[arg(long, required_unless_present = "keypointnet")]
    sweethome3d: Option<PathBuf>,
    /// KeypointNet's annotations/chair.json: add the annotated ShapeNet chairs found under
    /// --shapenet (ShapeNetCore.v2: 03001627/<id>/models/model_normalized.obj).
    #[arg(long, requires = "shapenet")]
    keypointnet: Option<PathBuf>,
    #[arg(long, requires = "keypointnet")]
    shapenet: Option<PathBuf>,
    /// The library directory (created, or added to).
    #[arg(long)]
    out: PathBuf,
}

impl ImportCommand {
    pub fn run(self) -> Result<()> {
        let ImportCommand { sweethome3d, keypointnet, shapenet, out } = self;
        std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
        let mut library = MeshLibrary::read_or_new(&out, "")?;
        if let Some(root) = sweethome3d {
            let bar = ProgressBar::new_spinner();
            library = meshes::sweethome3d::import(&root, &out, |id| {
                bar.set_message(id.to_string());
                bar.inc(1);
            })?;
            bar.finish_and_clear();
        }
        if let (Some(annotations), Some(shapenet)) = (keypointnet, shapenet) {
            let missing;
            (library, missing) = meshes::keypointnet::import(&annotations, &shapenet, &out)?;
            for m in library.meshes.iter().filter(|m| m.annotated) {
                let error =
                    m.placement_error.map_or("refused by the procedure".into(), |e| format!("{e:.3} of the diagonal"));
                println!("{} ({:?}): the placement against the annotation: {error}", m.id, m.split);
            }
            println!("{missing} annotated chairs without a mesh under {}", shapenet.display());
        }
        for r in &library.refused {
            println!("refused {} ({}): {}", r.id, r.category, r.reason);
        }
        for category in meshes::sweethome3d::CATEGORIES {
            let of = |split| library.meshes.iter().filter(|m| m.category == category && m.split == split).count();
            let refused = library.refused.iter().filter(|r| r.category == category).count();
            println!(
                "{category}: {} train + {} test meshes, {refused} refused",
                of(MeshSplit::Train),
                of(MeshSplit::Test)
            );
        }
        println!("library -> {}", out.join(meshes::library::LIBRARY_FILE).display());
        Ok(())
    }
}

#[derive(Subcommand)]
pub enum AssetsCommand {
    /// Learn the chair basis by PCA from KeypointNet's four-legged chairs and compare it with the paper's.
    KeypointnetPca(KeypointnetPcaCommand),
    /// Report how well the car bases reconstruct the Occlusion-Net CAD cars (least squares, per keypoint).
    CheckCar(CheckCarCommand),
}

impl AssetsCommand {
    pub fn run(self) -> Result<()> {
        match self {
            AssetsCommand::KeypointnetPca(c) => c.run(),
            AssetsCommand::CheckCar(c) => c.run(),
        }
    }
}

#[derive(Args)]
pub struct KeypointnetPcaCommand {
    /// KeypointNet `annotations/chair.json` (default: the reduced copy shipped in model/assets).
    #[arg(long)]
    annotations: Option<PathBuf>,
    #[arg(long, default_value_t = 4)]
    deformations: usize,
    #[arg(long)]
    out: PathBuf,
}

impl KeypointnetPcaCommand {
    pub fn run(self) -> Result<()> {
        let KeypointnetPcaCommand { annotations, deformations, out } = self;
        let text = match &annotations {
            Some(p) => std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
            None => keypointnet::CHAIRS_JSON.to_string(),
        };
        let (chairs, rejected) = keypointnet::read_chairs(&text)?;
        let splits = keypointnet::splits()?;
        let in_split = |ids: &[String]| -> Vec<keypointnet::AnnotatedChair> {
            chairs.iter().filter(|c| ids.contains(&c.model_id)).cloned().collect()
        };
        let (train, test) = (in_split(&splits.train), in_split(&splits.test));
        if train.is_empty() {
            bail!("no KeypointNet training chairs found");
        }
        let paper = Skeleton::builtin("chair")?;
        let learned = keypointnet::pca_chair(&train, deformations, &paper)?;
        std::fs::write(&out, learned.to_file().to_json()).with_context(|| format!("writing {}", out.display()))?;
        println!(
            "{} chairs named ({} left out as ambiguous); PCA on {} train chairs -> {}",
            chairs.len(),
            rejected.len(),
            train.len(),
            out.display()
        );
        let test_shapes: Vec<_> = test.iter().map(|c| c.keypoints.clone()).collect();
        println!("reconstruction of the {} KeypointNet test chairs (least squares, / diagonal):", test_shapes.len());
        for s in [validation::mean_only(&paper), paper.clone(), learned] {
            print_report(&validation::reconstruction_report(&s, &test_shapes)?);
        }
        Ok(())
    }
}

#[derive(Args)]
pub struct CheckCarCommand {
    /// Path to Occlusion-Net's `pca_3d_cad.npy` (research use only; not shipped).
    #[arg(long)]
    cad: PathBuf,
    #[arg(long)]
    json: Option<PathBuf>,
}

impl CheckCarCommand {
    pub fn run(self) -> Result<()> {
        let CheckCarCommand { cad, json } = self;
        let car = Skeleton::builtin("car")?;
        let (cars, rejected) = cad_cars::read_occlusion_net(&cad, &car)?;
        println!("{} CAD cars named ({} left out as ambiguous)", cars.len(), rejected);
        let reports = [validation::mean_only(&car), car.clone()]
            .iter()
            .map(|s| validation::reconstruction_report(s, &cars))
            .collect::<inn3d_model::Result<Vec<_>>>()?;
        reports.iter().for_each(print_report);
        if let Some(j) = json {
            std::fs::write(&j, serde_json::to_string_pretty(&reports)?)?;
        }
        Ok(())
    }
}

#[derive(Args)]
pub struct SkeletonCommand {
    #[arg(long)]
    category: String,
    #[arg(long)]
    out: PathBuf,
    /// Also write the skeleton in the canonical JSON form.
    #[arg(long)]
    json: Option<PathBuf>,
}

impl SkeletonCommand {
    pub fn run(self) -> Result<()> {
        let SkeletonCommand { category, out, json } = self;
        let s = Skeleton::builtin(&category)?;
        draw::base_shape_figure(&s, &out)?;
        println!("{}: {} keypoints, {} bases -> {}", s.category, s.num_keypoints(), s.num_bases(), out.display());
        if let Some(j) = json {
            std::fs::write(&j, s.to_file().to_json()).with_context(|| format!("writing {}", j.display()))?;
        }
        Ok(())
    }
}

#[derive(Args)]
pub struct SynthCommand {
    #[arg(long)]
    category: String,
    #[arg(long, default_value_t = 1000)]
    count: usize,
    /// Salt-and-pepper noise level on the heatmaps.
    #[arg(long, default_value_t = 0.0)]
    noise: f64,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    synth: SynthArgs,
}

impl SynthCommand {
    pub fn run(self) -> Result<()> {
        let SynthCommand { category, count, noise, seed, out, synth } = self;
        let s = Skeleton::builtin(&category)?;
        let config = synth.config(noise);
        let generator = Generator::new(s, config.clone(), seed)?;
        let bar = progress(count as u64, "synth");
        let samples = (0..count as u64)
            .into_par_iter()
            .map(|i| {
                let r = generator.sample(i);
                bar.inc(1);
                r
            })
            .collect::<inn3d_model::Result<Vec<_>>>()?;
        bar.finish();
        let g = generator.geometry();
        let tensors = SynthTensors::from_samples(&category, seed, &config, [g.width, g.height], &samples);
        write_safetensors(&tensors, &out)?;
        println!("wrote {count} {category} samples ({}x{} heatmaps) to {}", g.width, g.height, out.display());
        Ok(())
    }
}

#[derive(Args)]
pub struct RenderCommand {
    #[arg(long)]
    category: String,
    #[arg(long, default_value_t = 16)]
    count: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Contact sheet PNG.
    #[arg(long)]
    out: PathBuf,
    /// Also write every render as IMAGES/NNNN.png with IMAGES/annotations.json: their labels in
    /// COCO keypoint format (and the 3D truth), for `inn3d predict`, `lift` and `retrieve`.
    #[arg(long)]
    images: Option<PathBuf>,
    #[command(flatten)]
    render: RenderArgs,
}

impl RenderCommand {
    pub fn run(self) -> Result<()> {
        let RenderCommand { category, count, seed, out, images, render: render_args } = self;
        let config = render_args.config()?;
        let renderer = Renderer::new(Skeleton::builtin(&category)?, SynthConfig::default(), config, seed)?;
        let indices: Vec<u64> = (0..count as u64).collect();
        let samples = render::render_batch(&renderer, &indices)?;
        let tiles: Vec<_> =
            samples.iter().map(|s| (s.rgb.as_slice(), s.sample.keypoints_2d.clone(), s.visible.clone())).collect();
        let size = [samples[0].width as u32, samples[0].height as u32];
        draw::contact_sheet(&tiles, size, &renderer.skeleton().edges, 8, &out)?;
        if let Some(dir) = images {
            std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
            let names: Vec<String> = (0..samples.len()).map(|i| format!("{i:04}.png")).collect();
            for (s, name) in samples.iter().zip(&names) {
                let image = image_objects::RgbImage { width: s.width, height: s.height, rgb: s.rgb.clone() };
                image.write_png(&dir.join(name))?;
            }
            CocoFile::for_renders(renderer.skeleton(), &samples, &names).write(&dir.join("annotations.json"))?;
            println!("{count} images and annotations.json (COCO keypoints) -> {}", dir.display());
        }
        let hidden: usize = samples.iter().map(|s| s.visible.iter().filter(|v| !**v).count()).sum();
        println!(
            "{count} {category} renders ({} x {}), {hidden} hidden keypoints -> {}",
            size[0],
            size[1],
            out.display()
        );
        Ok(())
    }
}

#[derive(Args)]
pub struct Fp16Command {
    #[arg(long)]
    model: PathBuf,
}

impl Fp16Command {
    pub fn run(self) -> Result<()> {
        let Fp16Command { model } = self;
        let json_path = model.join(MODEL_JSON);
        let mut json = ModelJson::read(&json_path)?;
        let g = &json.graphs;
        let files = std::iter::once(&g.interpreter).chain(&g.keypoints).chain(&g.labels_interpreter);
        for file in files.map(|g| g.file.clone()).collect::<Vec<_>>() {
            let path = model.join(&file);
            let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
            let (converted, report) = inn3d_model::export::fp16::weights_to_fp16(&bytes)?;
            std::fs::write(&path, converted).with_context(|| format!("writing {}", path.display()))?;
            let mb = |b: usize| b as f64 / 1e6;
            println!(
                "{file}: {} tensors to float16, {:.2} MB -> {:.2} MB",
                report.converted,
                mb(report.bytes_before),
                mb(report.bytes_after)
            );
        }
        json.weights = "float16".into();
        json.write(&json_path)?;
        Ok(())
    }
}

fn print_report(r: &validation::ReconstructionReport) {
    println!("  {:<28} mean RMSE {:.4}  median {:.4}  p95 {:.4}", r.skeleton, r.mean_rmse, r.median_rmse, r.p95_rmse);
    let per: Vec<String> = r.per_keypoint.iter().map(|(n, v)| format!("{n} {v:.3}")).collect();
    println!("    per keypoint: {}", per.join(", "));
}

#[derive(Args)]
pub struct ReportCommand {
    /// The pages: Markdown files, or folders searched recursively for `*.md`.
    #[arg(default_values = ["README.md", "docs"])]
    pages: Vec<PathBuf>,
    /// Change nothing; fail when a page's generated tables differ from its JSON.
    #[arg(long)]
    check: bool,
}

impl ReportCommand {
    pub fn run(self) -> Result<()> {
        let summary = inn3d_model::report::report(&self.pages, !self.check)?;
        let verb = if self.check { "not current" } else { "rewritten" };
        for page in &summary.stale {
            println!("{verb}: {}", page.display());
        }
        println!("{} generated tables on {} pages; {} {verb}", summary.blocks, summary.pages, summary.stale.len());
        if self.check && !summary.stale.is_empty() {
            bail!("{} results pages are not current: run `inn3d report`", summary.stale.len());
        }
        Ok(())
    }
}
