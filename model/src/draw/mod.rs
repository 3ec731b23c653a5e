//! Pictures a person can check by eye: skeletons drawn with the camera model (tiny-skia raster).

use std::path::Path;

use nalgebra::{Matrix2xX, Matrix3xX, Vector3};
use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, Stroke, Transform};

use crate::camera::{self, Angles, SkeletonParams};
use crate::error::{ModelError, Result};
use crate::skeleton::Skeleton;

/// RGBA colour.
pub type Rgba = [u8; 4];

const PANEL: u32 = 220;
const GREY: Rgba = [170, 170, 170, 255];
const BLUE: Rgba = [30, 90, 200, 255];
const ORANGE: Rgba = [230, 120, 20, 255];
const RED: Rgba = [200, 30, 30, 255];

/// The three viewpoints of the base-shape figure: front, three-quarter, side (seen slightly from above).
pub fn figure_viewpoints() -> [Angles; 3] {
    let el = std::f64::consts::PI + 0.25;
    [
        Angles { elevation: el, azimuth: 0.0, roll: 0.0 },
        Angles { elevation: el, azimuth: std::f64::consts::FRAC_PI_4, roll: 0.0 },
        Angles { elevation: el, azimuth: std::f64::consts::FRAC_PI_2, roll: 0.0 },
    ]
}

fn paint(c: Rgba) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color(Color::from_rgba8(c[0], c[1], c[2], c[3]));
    p.anti_alias = true;
    p
}

/// Draws a 2D skeleton (`x` in pixmap pixels) with its edges and keypoints.
pub fn draw_skeleton_2d(
    pixmap: &mut Pixmap,
    x: &Matrix2xX<f64>,
    edges: &[[usize; 2]],
    edge_colour: Rgba,
    point_colour: Rgba,
    width: f32,
) {
    draw_edges(pixmap, x, edges, edge_colour, width);
    draw_points(pixmap, x, point_colour, width * 1.6);
}

/// Strokes the `edges` between points `x` (pixmap pixels).
pub fn draw_edges(pixmap: &mut Pixmap, x: &Matrix2xX<f64>, edges: &[[usize; 2]], colour: Rgba, width: f32) {
    let mut pb = PathBuilder::new();
    for &[a, b] in edges {
        pb.move_to(x[(0, a)] as f32, x[(1, a)] as f32);
        pb.line_to(x[(0, b)] as f32, x[(1, b)] as f32);
    }
    if let Some(path) = pb.finish() {
        let stroke = Stroke { width, ..Stroke::default() };
        pixmap.stroke_path(&path, &paint(colour), &stroke, Transform::identity(), None);
    }
}

/// Fills a disc of `radius` at every point of `x` (pixmap pixels).
pub fn draw_points(pixmap: &mut Pixmap, x: &Matrix2xX<f64>, colour: Rgba, radius: f32) {
    let mut pb = PathBuilder::new();
    for c in x.column_iter() {
        pb.push_circle(c[0] as f32, c[1] as f32, radius);
    }
    if let Some(path) = pb.finish() {
        pixmap.fill_path(&path, &paint(colour), FillRule::Winding, Transform::identity(), None);
    }
}

/// Parallel projection of object-frame points `y` seen from `angles`, centred at `centre`.
fn view(y: &Matrix3xX<f64>, angles: Angles, scale: f64, centre: [f64; 2]) -> Matrix2xX<f64> {
    let p = SkeletonParams { alpha: Default::default(), angles, translation: Vector3::zeros(), inv_focal: 0.0 };
    let q = camera::transform(&(y * scale), &p);
    Matrix2xX::from_fn(q.ncols(), |r, c| q[(r, c)] + centre[r])
}

/// The base-shape figure (like the paper's): row 0 the mean shape, row k the mean (grey) and the
/// mean deformed by basis k at the low (orange) and high (blue) end of its range; three viewpoints.
pub fn base_shape_figure(skeleton: &Skeleton, path: &Path) -> Result<()> {
    let rows = skeleton.num_bases() as u32;
    let mut pixmap =
        Pixmap::new(3 * PANEL, rows * PANEL).ok_or_else(|| ModelError::InvalidConfig("empty figure".into()))?;
    pixmap.fill(Color::WHITE);
    let mean = skeleton.base_shapes[0].clone();
    let deformed = |k: usize, a: f64| &mean + &skeleton.base_shapes[k] * a;
    let mut shapes_per_row: Vec<Vec<(Matrix3xX<f64>, Rgba)>> = vec![vec![(mean.clone(), BLUE)]];
    for k in 1..skeleton.num_bases() {
        let [lo, hi] = skeleton.ranges.shape[k - 1];
        shapes_per_row.push(vec![(mean.clone(), GREY), (deformed(k, lo), ORANGE), (deformed(k, hi), BLUE)]);
    }
    // One scale for the whole figure so rows compare: fit the largest extent into a panel.
    let extent = shapes_per_row
        .iter()
        .flatten()
        .map(|(y, _)| y.column_iter().map(|c| c.norm()).fold(0.0, f64::max))
        .fold(0.0, f64::max);
    let scale = 0.42 * PANEL as f64 / extent.max(1e-9);
    let frame = {
        let mut pb = PathBuilder::new();
        for r in 0..rows {
            for c in 0..3 {
                pb.push_rect(
                    tiny_skia::Rect::from_xywh(
                        (c * PANEL) as f32 + 0.5,
                        (r * PANEL) as f32 + 0.5,
                        PANEL as f32 - 1.0,
                        PANEL as f32 - 1.0,
                    )
                    .expect("positive rect"),
                );
            }
        }
        pb.finish()
    };
    if let Some(f) = frame {
        pixmap.stroke_path(&f, &paint([225, 225, 225, 255]), &Stroke::default(), Transform::identity(), None);
    }
    for (r, shapes) in shapes_per_row.iter().enumerate() {
        for (c, angles) in figure_viewpoints().into_iter().enumerate() {
            let centre = [(c as f64 + 0.5) * PANEL as f64, (r as f64 + 0.5) * PANEL as f64];
            for (y, colour) in shapes {
                let x = view(y, angles, scale, centre);
                let point = if *colour == GREY { GREY } else { RED };
                draw_skeleton_2d(&mut pixmap, &x, &skeleton.edges, *colour, point, 2.0);
            }
        }
    }
    save_png(&pixmap, path)
}

/// An RGB8 image as a pixmap.
pub fn pixmap_from_rgb(rgb: &[u8], width: u32, height: u32) -> Result<Pixmap> {
    let mut pixmap =
        Pixmap::new(width, height).ok_or_else(|| ModelError::InvalidConfig(format!("empty image {width}x{height}")))?;
    for (dst, src) in pixmap.data_mut().chunks_exact_mut(4).zip(rgb.chunks_exact(3)) {
        dst.copy_from_slice(&[src[0], src[1], src[2], 255]);
    }
    Ok(pixmap)
}

/// A grid of images (all the same size), each with its keypoints: visible ones red, hidden ones
/// blue, and the skeleton's edges in white.
pub fn contact_sheet(
    tiles: &[(&[u8], Matrix2xX<f64>, Vec<bool>)],
    size: [u32; 2],
    edges: &[[usize; 2]],
    columns: u32,
    path: &Path,
) -> Result<()> {
    let [w, h] = size;
    let rows = (tiles.len() as u32).div_ceil(columns.max(1));
    let mut sheet = Pixmap::new(w * columns, h * rows.max(1))
        .ok_or_else(|| ModelError::InvalidConfig("empty contact sheet".into()))?;
    for (i, (rgb, x, visible)) in tiles.iter().enumerate() {
        let mut tile = pixmap_from_rgb(rgb, w, h)?;
        draw_edges(&mut tile, x, edges, [255, 255, 255, 160], 1.0);
        for (k, p) in x.column_iter().enumerate() {
            let colour = if visible.get(k).copied().unwrap_or(true) { RED } else { BLUE };
            draw_points(&mut tile, &Matrix2xX::from_column_slice(&[p[0], p[1]]), colour, 3.0);
        }
        let (cx, cy) = ((i as u32 % columns) * w, (i as u32 / columns) * h);
        sheet.draw_pixmap(
            cx as i32,
            cy as i32,
            tile.as_ref(),
            &tiny_skia::PixmapPaint::default(),
            Transform::identity(),
            None,
        );
    }
    save_png(&sheet, path)
}

mod overlay;
pub use overlay::{LiftedView, lift_sheet, prediction_overlay, retrieval_sheet, skeleton_views};

/// Saves a pixmap as PNG, naming the path in the error.
pub fn save_png(pixmap: &Pixmap, path: &Path) -> Result<()> {
    pixmap.save_png(path).map_err(|e| ModelError::Io { path: path.to_path_buf(), source: std::io::Error::other(e) })
}
