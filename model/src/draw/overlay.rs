//! Figures of predictions: the overlay on the input image, the 3D skeleton from other
//! viewpoints, and a retrieval contact sheet.

use nalgebra::{Matrix2xX, Matrix3xX};
use tiny_skia::{Color, Pixmap, PixmapPaint, Rect, Stroke, Transform};

use super::{BLUE, GREY, ORANGE, PANEL, Rgba, draw_edges, draw_points, draw_skeleton_2d, paint, pixmap_from_rgb, view};
use crate::camera::Angles;
use crate::error::{ModelError, Result};
use crate::image_objects::{RgbImage, box_to_corner};
use crate::lifter::LiftedObject;

/// One colour per object, cycling.
const OBJECT_COLOURS: [Rgba; 4] = [[0, 220, 90, 255], [255, 200, 0, 255], [0, 200, 255, 255], [255, 80, 200, 255]];
const KEYPOINT: Rgba = [230, 30, 30, 255];

/// The image with, per object, its box and crop window (thin), the reprojected 3D wireframe
/// (the object's colour) and the estimator's keypoints, its decoded heatmap peaks (red dots).
pub fn prediction_overlay(image: &RgbImage, objects: &[LiftedObject], edges: &[[usize; 2]]) -> Result<Pixmap> {
    let mut pixmap = pixmap_from_rgb(&image.rgb, image.width as u32, image.height as u32)?;
    let line = (image.width.max(image.height) as f32 / 240.0).clamp(1.5, 5.0);
    for (i, o) in objects.iter().enumerate() {
        let colour = OBJECT_COLOURS[i % OBJECT_COLOURS.len()];
        stroke_box(&mut pixmap, box_to_corner(&o.detection), colour, line * 0.75);
        stroke_box(&mut pixmap, box_to_corner(&o.window.region), [colour[0], colour[1], colour[2], 110], line * 0.5);
        draw_edges(&mut pixmap, &o.reprojected, edges, colour, line * 1.5);
        draw_points(&mut pixmap, &o.keypoints, KEYPOINT, line * 2.0);
    }
    Ok(pixmap)
}

fn stroke_box(pixmap: &mut Pixmap, [x, y, w, h]: [f64; 4], colour: Rgba, width: f32) {
    if let Some(rect) = Rect::from_xywh(x as f32, y as f32, w as f32, h as f32) {
        let path = tiny_skia::PathBuilder::from_rect(rect);
        pixmap.stroke_path(&path, &paint(colour), &Stroke { width, ..Stroke::default() }, Transform::identity(), None);
    }
}

/// Each object's 3D skeleton (`shape` in the object frame, seen from `angles` by the camera) in a
/// row of two panels, parallel projection: turned 90° in azimuth from the camera's viewpoint
/// (what the image could not show), and the canonical three-quarter view from above.
pub fn skeleton_views(objects: &[(&Matrix3xX<f64>, Angles)], edges: &[[usize; 2]]) -> Result<Pixmap> {
    let rows = objects.len().max(1) as u32;
    let mut pixmap =
        Pixmap::new(2 * PANEL, rows * PANEL).ok_or_else(|| ModelError::InvalidConfig("empty figure".into()))?;
    pixmap.fill(Color::WHITE);
    for (row, (shape, seen)) in objects.iter().enumerate() {
        let turned = Angles { azimuth: seen.azimuth + std::f64::consts::FRAC_PI_2, roll: 0.0, ..*seen };
        let three_quarter = super::figure_viewpoints()[1];
        let extent = shape.column_iter().map(|c| c.norm()).fold(0.0, f64::max).max(1e-9);
        let scale = 0.42 * PANEL as f64 / extent;
        for (col, angles) in [turned, three_quarter].into_iter().enumerate() {
            let centre = [(col as f64 + 0.5) * PANEL as f64, (row as f64 + 0.5) * PANEL as f64];
            let x = view(shape, angles, scale, centre);
            draw_skeleton_2d(&mut pixmap, &x, edges, BLUE, KEYPOINT, 2.0);
            let corner = [col as f64 * PANEL as f64 + 0.5, row as f64 * PANEL as f64 + 0.5];
            stroke_box(&mut pixmap, [corner[0], corner[1], PANEL as f64 - 1.0, PANEL as f64 - 1.0], GREY, 1.0);
        }
    }
    Ok(pixmap)
}

/// One lifted annotation for [`lift_sheet`]: its labels and the reprojected skeleton (image
/// pixels), the 3D skeleton in the object frame and the viewpoint it was lifted to.
pub struct LiftedView<'a> {
    pub labels: &'a Matrix2xX<f64>,
    pub present: &'a [bool],
    pub reprojected: &'a Matrix2xX<f64>,
    pub shape: &'a Matrix3xX<f64>,
    pub seen: Angles,
}

/// Per lifted annotation a strip of three panels, `columns` strips a row: the labels (red) with
/// the reprojected wireframe (orange) as the photo shows them, then [`skeleton_views`]' two
/// other viewpoints of the 3D skeleton, where a depth flip or an implausible shape shows.
pub fn lift_sheet(objects: &[LiftedView<'_>], edges: &[[usize; 2]], columns: u32) -> Result<Pixmap> {
    let columns = columns.max(1);
    let rows = (objects.len() as u32).div_ceil(columns).max(1);
    let mut pixmap = Pixmap::new(3 * PANEL * columns, rows * PANEL)
        .ok_or_else(|| ModelError::InvalidConfig("empty figure".into()))?;
    pixmap.fill(Color::WHITE);
    for (i, o) in objects.iter().enumerate() {
        let (x0, y0) = ((i as u32 % columns) * 3 * PANEL, (i as u32 / columns) * PANEL);
        let strip = lifted_strip(o, edges)?;
        pixmap.draw_pixmap(x0 as i32, y0 as i32, strip.as_ref(), &PixmapPaint::default(), Transform::identity(), None);
    }
    Ok(pixmap)
}

/// One annotation's three panels of [`lift_sheet`].
fn lifted_strip(o: &LiftedView<'_>, edges: &[[usize; 2]]) -> Result<Pixmap> {
    let mut strip = Pixmap::new(3 * PANEL, PANEL).ok_or_else(|| ModelError::InvalidConfig("empty figure".into()))?;
    strip.fill(Color::WHITE);
    let present: Vec<usize> = (0..o.labels.ncols()).filter(|&i| o.present[i]).collect();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for &i in &present {
        for d in 0..2 {
            lo[d] = lo[d].min(o.labels[(d, i)]);
            hi[d] = hi[d].max(o.labels[(d, i)]);
        }
    }
    let scale = 0.8 * PANEL as f64 / (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1.0);
    let fit = |x: &Matrix2xX<f64>| {
        Matrix2xX::from_fn(x.ncols(), |r, c| (x[(r, c)] - (lo[r] + hi[r]) / 2.0) * scale + PANEL as f64 / 2.0)
    };
    draw_edges(&mut strip, &fit(o.reprojected), edges, ORANGE, 2.0);
    let labels = fit(o.labels);
    draw_points(&mut strip, &Matrix2xX::from_fn(present.len(), |r, c| labels[(r, present[c])]), KEYPOINT, 3.5);
    stroke_box(&mut strip, [0.5, 0.5, PANEL as f64 - 1.0, PANEL as f64 - 1.0], GREY, 1.0);
    let views = skeleton_views(&[(o.shape, o.seen)], edges)?;
    strip.draw_pixmap(PANEL as i32, 0, views.as_ref(), &PixmapPaint::default(), Transform::identity(), None);
    Ok(strip)
}

/// A retrieval contact sheet: the query in the first tile (framed blue), then the results in
/// rank order, each framed with a bar whose length is its distance relative to the largest shown.
pub fn retrieval_sheet(query: &Pixmap, results: &[(Pixmap, f64)], tile: u32, columns: u32) -> Result<Pixmap> {
    let count = 1 + results.len() as u32;
    let rows = count.div_ceil(columns.max(1));
    let bar = 8;
    let mut sheet = Pixmap::new(tile * columns, (tile + bar) * rows)
        .ok_or_else(|| ModelError::InvalidConfig("empty contact sheet".into()))?;
    sheet.fill(Color::WHITE);
    let max_distance = results.iter().map(|(_, d)| *d).fold(0.0, f64::max).max(1e-12);
    let tiles = std::iter::once((query, None)).chain(results.iter().map(|(p, d)| (p, Some(*d))));
    for (i, (image, distance)) in tiles.enumerate() {
        let (x, y) = ((i as u32 % columns) * tile, (i as u32 / columns) * (tile + bar));
        let s = (tile as f32 / image.width() as f32).min(tile as f32 / image.height() as f32);
        let transform = Transform::from_scale(s, s).post_translate(x as f32, y as f32);
        sheet.draw_pixmap(0, 0, image.as_ref(), &PixmapPaint::default(), transform, None);
        let frame = if distance.is_none() { BLUE } else { GREY };
        stroke_box(&mut sheet, [x as f64 + 1.0, y as f64 + 1.0, tile as f64 - 2.0, tile as f64 - 2.0], frame, 2.0);
        if let Some(d) = distance {
            let length = (d / max_distance) as f32 * (tile as f32 - 4.0);
            if let Some(r) = Rect::from_xywh(x as f32 + 2.0, (y + tile) as f32 + 1.0, length.max(1.0), bar as f32 - 2.0)
            {
                sheet.fill_rect(r, &paint(ORANGE), Transform::identity(), None);
            }
        }
    }
    Ok(sheet)
}
