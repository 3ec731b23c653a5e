//! The held-out rendered test set (issue 4; the structure of the paper's IKEA table): renders of
//! a seed no training run uses go through a model's keypoint estimator, and every method lifts
//! the same estimated heatmaps — the model's 3D interpreter, Zhou-perp, and any further model
//! directories (e.g. fine-tuned or trained from scratch). 2D: PCK@0.1, PCP, average error of
//! the estimator's decoded heatmap peaks and of the reprojected skeleton; 3D: RMSE–recall and average recall,
//! azimuth accuracy at 30° and median error. A last row lifts heatmaps drawn from the true
//! keypoints with the model's interpreter for labels (`inn3d lift`'s; the stage-2 one of a
//! fine-tuned model): what lifting does with perfect 2D keypoints. The row "3D-INN + refinement"
//! is the model's answer refined against its own decoded keypoints ([`crate::refine`]).

use std::path::{Path, PathBuf};

use nalgebra::Matrix2xX;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::baseline::{self, BaselineConfig};
use crate::contract::{MODEL_JSON, ModelJson};
use crate::error::Result;
use crate::eval::azimuth_confusion::AzimuthConfusion;
use crate::heatmap;
use crate::hypotheses::Hypotheses;
use crate::metrics;
use crate::metrics::pck_of_box;
use crate::plot::{LinePlot, Series};
use crate::predict::{Inference, Interpreter, Predictor};
use crate::refine::Refinement;
use crate::render::{RenderConfig, RenderedSample, Renderer, render_batch};
use crate::synth::SynthConfig;

/// The test seed: training uses 11 (keypoints) and 7 (interpreter), validation the next ones.
pub const TEST_SEED: u64 = 2026;

/// Annotation deviation for PCP and average error, as a fraction of the larger side of the
/// object's keypoint box (renders have exact labels, so there is no annotator spread to measure;
/// 5 % makes PCP "within 7.5 % of the object's size").
pub const SIGMA_FRACTION: f64 = 0.05;

/// One method's row.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RenderedRow {
    pub method: String,
    /// Objects it gave an answer for, out of the test set.
    pub answered: usize,
    /// PCK@0.1 of the 2D keypoints it reports (decoded heatmap peaks for the estimator rows, the
    /// reprojected skeleton for the lifting rows), all keypoints, 0.1 × the box's larger side.
    pub pck: f64,
    pub pcp: f64,
    pub average_error: f64,
    /// Median 3D RMSE (units of the true skeleton's diagonal) and after similarity alignment.
    pub rmse_3d_median: f64,
    pub rmse_3d_aligned_median: f64,
    /// Average recall (%) of the RMSE–recall curve over thresholds 0–0.5.
    pub rmse_3d_average_recall: f64,
    pub azimuth_accuracy_30: f64,
    pub azimuth_error_median_deg: f64,
    #[serde(skip)]
    pub rmse_curve: Vec<f64>,
    #[serde(skip)]
    pub azimuth_curve: Vec<f64>,
}

/// The whole evaluation.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RenderedEval {
    pub category: String,
    pub model: PathBuf,
    pub test_seed: u64,
    pub samples: usize,
    /// How the test renders were drawn.
    pub render: RenderConfig,
    /// PCK@0.1 of the keypoint estimator's answers, its heatmaps decoded by `heatmap::decode`
    /// (the 2D half of every row).
    pub estimator_pck: f64,
    pub estimator_pcp: f64,
    pub estimator_average_error: f64,
    /// Whether every estimator's 2D keypoints were decoded from mirror-averaged heatmaps
    /// (`crate::flip`; the interpreters and Zhou-perp lift the single pass's either way).
    #[serde(default)]
    pub mirror_averaging: bool,
    /// Whether the main model's estimator ran its int8 graph (`Predictor::load_with`).
    #[serde(default)]
    pub estimator_int8: bool,
    pub rows: Vec<RenderedRow>,
    /// True against predicted azimuth of the model's own rows (3D-INN, with refinement).
    #[serde(default)]
    pub azimuth_confusion: Vec<AzimuthConfusion>,
}

/// What one lifting method made of one sample: 3D shape, azimuth, reprojection (plane pixels).
struct Lifted {
    shape: nalgebra::Matrix3xX<f64>,
    azimuth: f64,
    projected: Matrix2xX<f64>,
}

/// The held-out renders a model is measured on: `count` of stream `seed`, drawn as `render` says.
pub struct TestRenders<'a> {
    pub count: usize,
    pub seed: u64,
    pub render: &'a RenderConfig,
}

/// Renders the test objects and runs the estimator of `model_dir` on them; its heatmaps are
/// lifted by the model's interpreter and by Zhou-perp. Each `(name, dir)` of `others` answers
/// with its own estimator and interpreter when it has an estimator, else with its interpreter
/// on the main model's heatmaps. `progress` is told how many renders were done.
pub fn evaluate(
    model_dir: &Path,
    others: &[(String, PathBuf)],
    renders: &TestRenders,
    inference: Inference,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<RenderedEval> {
    let &TestRenders { count, seed, render } = renders;
    let backend = inference.backend;
    // The refinement is a row of its own, on the same answers (`inference.refinement`'s
    // settings, else the defaults); every other row lifts without it.
    let refinement = inference.refinement.unwrap_or_default();
    let hypotheses = inference.view_hypotheses.unwrap_or_default();
    let inference = Inference { refinement: None, view_hypotheses: None, ..inference };
    let mut predictor = Predictor::open(model_dir, inference, 0)?;
    let estimator_int8 = predictor.estimator_int8();
    let skeleton = predictor.skeleton().clone();
    let renderer = Renderer::new(skeleton.clone(), SynthConfig::default(), render.clone(), seed)?;
    let Answers { samples, heatmaps, estimated, inn, refined, hypothesized } =
        answer_renders(&mut predictor, &renderer, count, (&refinement, &hypotheses), progress)?;
    let (estimator_pck, estimator_pcp, estimator_average_error) = two_d(&samples, &estimated);

    let truth: Vec<f64> = samples.iter().map(|s| s.sample.params.angles.azimuth).collect();
    let azimuths =
        |answers: &[Option<Lifted>]| answers.iter().map(|a| a.as_ref().map(|a| a.azimuth)).collect::<Vec<_>>();
    let azimuth_confusion = vec![
        AzimuthConfusion::new("3D-INN", &truth, &azimuths(&inn)),
        AzimuthConfusion::new("3D-INN + refinement", &truth, &azimuths(&refined)),
        AzimuthConfusion::new("3D-INN + view hypotheses", &truth, &azimuths(&hypothesized)),
    ];
    let mut rows = vec![
        row("3D-INN", &samples, &inn),
        row("3D-INN + refinement", &samples, &refined),
        row("3D-INN + view hypotheses", &samples, &hypothesized),
    ];
    let cells = skeleton.num_keypoints() * predictor.interpreter.geometry().cells();
    for (name, dir) in others {
        rows.push(row(name, &samples, &lift_with(dir, inference, &samples, &heatmaps, cells)?));
    }
    rows.push(row("Zhou-perp", &samples, &zhou_perp(&predictor, &heatmaps)));
    let mut for_labels = Interpreter::load_for_labels(model_dir, backend, 0)?;
    let oracle = lift_true_keypoints(&mut for_labels, &samples)?;
    rows.push(row("interpreter for labels on true keypoints", &samples, &oracle));
    Ok(RenderedEval {
        category: skeleton.category.clone(),
        model: model_dir.to_path_buf(),
        test_seed: seed,
        samples: samples.len(),
        render: render.clone(),
        estimator_pck,
        estimator_pcp,
        estimator_average_error,
        mirror_averaging: inference.mirror_averaging,
        estimator_int8,
        rows,
        azimuth_confusion,
    })
}

/// What the main model made of the test renders: the renders, the estimator's heatmaps (the
/// interpreter's input), its decoded keypoints, and the lift of each answer three ways.
struct Answers {
    samples: Vec<RenderedSample>,
    heatmaps: Vec<f32>,
    estimated: Vec<Matrix2xX<f64>>,
    inn: Vec<Option<Lifted>>,
    refined: Vec<Option<Lifted>>,
    hypothesized: Vec<Option<Lifted>>,
}

/// Renders `count` test objects in batches of 16 and answers each: the interpreter, the
/// refinement and the view hypotheses (`settings`) on the same answer.
fn answer_renders(
    predictor: &mut Predictor,
    renderer: &Renderer,
    count: usize,
    (refinement, hypotheses): (&Refinement, &Hypotheses),
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Answers> {
    let skeleton = predictor.skeleton().clone();
    let [iw, _] = predictor.input_size();
    let geometry = predictor.interpreter.geometry();
    let sigma = predictor.model().heatmap.sigma;
    let cells = skeleton.num_keypoints() * geometry.cells();
    let mut all = Answers {
        samples: Vec::with_capacity(count),
        heatmaps: Vec::new(),
        estimated: Vec::with_capacity(count),
        inn: Vec::with_capacity(count),
        refined: Vec::with_capacity(count),
        hypothesized: Vec::with_capacity(count),
    };
    for chunk in (0..count as u64).collect::<Vec<_>>().chunks(16) {
        let batch = render_batch(renderer, chunk)?;
        let crops: Vec<f32> = batch.iter().flat_map(|s| s.network_input(iw)).collect();
        let answer = predictor.estimate(&crops, batch.len())?;
        let (maps, keypoint_maps) = (answer.heatmaps.to_vec(), answer.keypoint_heatmaps.to_vec());
        let answers = predictor.interpreter.lift_decoding(&maps, &keypoint_maps, batch.len())?;
        for (answer, object_maps) in answers.into_iter().zip(keypoint_maps.chunks(cells)) {
            let interpreter = &predictor.interpreter;
            all.hypothesized.push(
                answer
                    .as_ref()
                    .ok()
                    .and_then(|p| interpreter.with_view_hypotheses(p, hypotheses, object_maps).ok().map(lifted)),
            );
            all.refined.push(
                answer
                    .as_ref()
                    .ok()
                    .and_then(|p| interpreter.refined(p, refinement, &p.keypoints_2d, &p.scores).ok().map(lifted)),
            );
            all.inn.push(answer.ok().map(lifted));
        }
        all.estimated.extend(
            keypoint_maps.chunks(cells).map(|h| heatmap::decode(h, skeleton.num_keypoints(), &geometry, sigma).0),
        );
        all.heatmaps.extend(maps);
        all.samples.extend(batch);
        progress(chunk.len() as u64);
    }
    Ok(all)
}

/// Zhou-perp (the optimisation baseline) on each render's heatmaps, projected about the model's
/// principal point.
fn zhou_perp(predictor: &Predictor, heatmaps: &[f32]) -> Vec<Option<Lifted>> {
    let skeleton = predictor.skeleton();
    let geometry = predictor.interpreter.geometry();
    let cells = skeleton.num_keypoints() * geometry.cells();
    let baseline_cfg = BaselineConfig::for_heatmaps();
    let principal_point = predictor.model().crop.principal_point;
    heatmaps
        .par_chunks(cells)
        .map(|h| {
            let fit = baseline::fit_heatmaps(skeleton, h, &geometry, &baseline_cfg).ok()?;
            let projected = crate::camera::project_shape(&fit.keypoints_3d, &fit.params, principal_point).ok()?;
            Some(Lifted { shape: fit.keypoints_3d, azimuth: fit.params.angles.azimuth, projected })
        })
        .collect()
}

fn lifted(p: crate::predict::Prediction) -> Lifted {
    Lifted { shape: p.shape, azimuth: p.params.angles.azimuth, projected: p.projected }
}

/// Another model directory's answer: its own estimator and interpreter when it has an
/// estimator, else its interpreter on the main model's heatmaps.
fn lift_with(
    dir: &Path,
    inference: Inference,
    samples: &[RenderedSample],
    heatmaps: &[f32],
    cells: usize,
) -> Result<Vec<Option<Lifted>>> {
    let mut out = Vec::with_capacity(samples.len());
    if ModelJson::read(&dir.join(MODEL_JSON))?.graphs.keypoints.is_some() {
        let mut predictor = Predictor::open(dir, inference, 0)?;
        let [iw, _] = predictor.input_size();
        for chunk in samples.chunks(16) {
            let crops: Vec<f32> = chunk.iter().flat_map(|s| s.network_input(iw)).collect();
            out.extend(predictor.predict(&crops, chunk.len())?.into_iter().map(|r| r.ok().map(lifted)));
        }
    } else {
        let mut interpreter = Interpreter::load(dir, inference.backend, 0)?;
        for chunk in heatmaps.chunks(16 * cells) {
            let n = chunk.len() / cells;
            out.extend(interpreter.lift(chunk, n)?.into_iter().map(|r| r.ok().map(lifted)));
        }
    }
    Ok(out)
}

/// The interpreter on heatmaps drawn from the renders' true 2D keypoints.
fn lift_true_keypoints(interpreter: &mut Interpreter, samples: &[RenderedSample]) -> Result<Vec<Option<Lifted>>> {
    let mut out = Vec::with_capacity(samples.len());
    for chunk in samples.chunks(16) {
        let maps: Vec<f32> = chunk
            .iter()
            .flat_map(|s| interpreter.heatmaps_for(&s.sample.keypoints_2d, &vec![true; s.sample.keypoints_2d.ncols()]))
            .collect();
        out.extend(interpreter.lift(&maps, chunk.len())?.into_iter().map(|r| r.ok().map(lifted)));
    }
    Ok(out)
}

/// PCK@0.1, PCP and average error of 2D points against the renders' labels (all keypoints).
fn two_d(samples: &[RenderedSample], points: &[Matrix2xX<f64>]) -> (f64, f64, f64) {
    let n = samples.len().max(1) as f64;
    let (mut pck, mut pcp, mut ae) = (0.0, 0.0, 0.0);
    for (s, x) in samples.iter().zip(points) {
        let gt = &s.sample.keypoints_2d;
        let all = vec![true; gt.ncols()];
        let size = (0..2).map(|r| gt.row(r).max() - gt.row(r).min()).fold(0.0, f64::max);
        let sigma = vec![SIGMA_FRACTION * size; gt.ncols()];
        pck += pck_of_box(x, gt);
        pcp += metrics::pcp(x, gt, &all, &sigma);
        ae += metrics::average_error(x, gt, &all, &sigma);
    }
    (pck / n, pcp / n, ae / n)
}

/// A lifting method's row: 2D of its reprojection, 3D of its shape and azimuth. A sample without
/// an answer counts as wrong in the 2D and recall numbers (infinite error).
fn row(method: &str, samples: &[RenderedSample], answers: &[Option<Lifted>]) -> RenderedRow {
    let far = |k: usize| Matrix2xX::from_element(k, f64::INFINITY);
    let projected: Vec<Matrix2xX<f64>> = samples
        .iter()
        .zip(answers)
        .map(|(s, a)| a.as_ref().map_or_else(|| far(s.sample.keypoints_2d.ncols()), |a| a.projected.clone()))
        .collect();
    let (pck, pcp, average_error) = two_d(samples, &projected);
    let (mut rmse, mut aligned, mut azimuth) = (Vec::new(), Vec::new(), Vec::new());
    for (s, a) in samples.iter().zip(answers) {
        let truth = &s.sample.keypoints_3d;
        match a {
            Some(a) => {
                rmse.push(metrics::keypoint_rmse(&a.shape, truth));
                aligned.push(metrics::keypoint_rmse_aligned(&a.shape, truth));
                azimuth.push(metrics::azimuth_error_deg(a.azimuth, s.sample.params.angles.azimuth));
            }
            None => {
                rmse.push(f64::INFINITY);
                aligned.push(f64::INFINITY);
                azimuth.push(180.0);
            }
        }
    }
    let thresholds = metrics::rmse_thresholds();
    RenderedRow {
        method: method.into(),
        answered: answers.iter().filter(|a| a.is_some()).count(),
        pck,
        pcp,
        average_error,
        rmse_3d_median: metrics::median(&rmse),
        rmse_3d_aligned_median: metrics::median(&aligned),
        rmse_3d_average_recall: metrics::average_recall(&rmse, &thresholds),
        azimuth_accuracy_30: 100.0 * azimuth.iter().filter(|&&a| a <= 30.0).count() as f64
            / azimuth.len().max(1) as f64,
        azimuth_error_median_deg: metrics::median(&azimuth),
        rmse_curve: metrics::recall_curve(&rmse, &thresholds),
        azimuth_curve: metrics::recall_curve(&azimuth, &metrics::azimuth_thresholds()),
    }
}

/// The table as Markdown (what the CLI prints and the README shows).
pub fn format_table(e: &RenderedEval) -> String {
    let mut s = format!(
        "Held-out rendered test set, category {} ({} renders, seed {}{}{}; keypoint estimator PCK@0.1 {:.1} %, PCP {:.1} %, AE {:.2})\n\
         | method | answered | reprojected PCK@0.1 % | PCP % | AE | 3D RMSE median | aligned median | 3D avg recall % | azimuth acc@30° % | azimuth median ° |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
        e.category,
        e.samples,
        e.test_seed,
        if e.mirror_averaging { ", mirror averaging" } else { "" },
        if e.estimator_int8 { ", int8 estimator" } else { "" },
        100.0 * e.estimator_pck,
        100.0 * e.estimator_pcp,
        e.estimator_average_error,
    );
    for r in &e.rows {
        s += &format_row(r);
    }
    s
}

/// One row of [`format_table`], with its line end.
pub fn format_row(r: &RenderedRow) -> String {
    format!(
        "| {} | {} | {:.1} | {:.1} | {:.2} | {:.4} | {:.4} | {:.1} | {:.1} | {:.1} |\n",
        r.method,
        r.answered,
        100.0 * r.pck,
        100.0 * r.pcp,
        r.average_error,
        r.rmse_3d_median,
        r.rmse_3d_aligned_median,
        r.rmse_3d_average_recall,
        r.azimuth_accuracy_30,
        r.azimuth_error_median_deg
    )
}

/// A recall figure: file, title, x label, thresholds, the curve of a row.
type Figure<'a> = (&'a Path, &'a str, &'a str, Vec<f64>, fn(&RenderedRow) -> &[f64]);

/// The RMSE–recall curves of every row (the paper's IKEA figure, structure) and the
/// azimuth-error recall curves (viewpoint).
pub fn write_recall_plots(e: &RenderedEval, rmse_png: &Path, azimuth_png: &Path) -> Result<()> {
    let figures: [Figure; 2] = [
        (rmse_png, "3D RMSE-recall", "RMSE threshold (/ diagonal)", metrics::rmse_thresholds(), |r| &r.rmse_curve),
        (azimuth_png, "azimuth recall", "azimuth error threshold (deg)", metrics::azimuth_thresholds(), |r| {
            &r.azimuth_curve
        }),
    ];
    for (path, what, x_label, thresholds, curve) in figures {
        let series: Vec<Series> = e
            .rows
            .iter()
            .map(|r| Series {
                name: r.method.clone(),
                points: thresholds.iter().zip(curve(r)).map(|(&t, &v)| (t, 100.0 * v)).collect(),
            })
            .collect();
        let title = format!("{}: {what} on held-out renders", e.category);
        LinePlot { title: &title, x_label, y_label: "recall %", log_y: false, series: &series }.write_png(path)?;
    }
    Ok(())
}
