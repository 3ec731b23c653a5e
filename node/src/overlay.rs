//! The debug overlay: the input image with each object's estimated keypoints (red) and
//! reprojected wireframe (blue), drawn with the model crate's drawing helpers.

use inn3d_model::draw;

use crate::pipeline::ObjectResult;
use inn3d_model::crop::Interleaved8;

/// RGB8 overlay of `frame` (same size).
pub fn render(frame: &Interleaved8<'_>, objects: &[ObjectResult]) -> Option<Vec<u8>> {
    let mut pixmap = draw::pixmap_from_rgb(&frame.to_packed_rgb(), frame.width as u32, frame.height as u32).ok()?;
    let width = (frame.width.max(frame.height) as f32 / 300.0).max(1.5);
    for o in objects {
        draw::draw_skeleton_2d(
            &mut pixmap,
            &o.projected_image,
            &o.skeleton.edges,
            [40, 110, 255, 255],
            [40, 110, 255, 255],
            width,
        );
        draw::draw_points(&mut pixmap, &o.keypoints_image, [230, 30, 30, 255], width * 1.6);
    }
    Some(pixmap.data().chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect())
}
