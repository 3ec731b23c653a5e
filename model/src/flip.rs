//! Test-time mirror averaging: the keypoint estimator sees each crop and its mirror image, and
//! the two heatmap sets are averaged with left and right swapped back. The categories are
//! left-right symmetric, so the mirror image of a chair is a chair whose `leg_front_left` sits
//! where the original's `leg_front_right` is; averaging the two estimates halves independent
//! errors of the one network (not in the paper; a common pose-estimation practice). The 2D
//! keypoints are decoded from the averaged heatmaps; the 3D interpreter keeps lifting the single
//! pass's, which stage 3 fitted it to (`Predictor::set_mirror_averaging`).

/// Per keypoint, the index of its mirror partner: the keypoint whose name has `left` and `right`
/// swapped, the keypoint itself when its name has neither (`base_center`), and `None` when the
/// swapped name is not in the skeleton (the swivel chair's fifth wheel, `wheel_left`). Mirror
/// averaging leaves a keypoint without a partner to the unmirrored pass.
pub fn mirror_partners(names: &[String]) -> Vec<Option<usize>> {
    names
        .iter()
        .enumerate()
        .map(|(k, name)| match swap_sides(name) {
            None => Some(k),
            Some(mirrored) => names.iter().position(|n| *n == mirrored),
        })
        .collect()
}

/// `name` with the words `left` and `right` exchanged, or `None` when it names no side.
fn swap_sides(name: &str) -> Option<String> {
    if !name.contains("left") && !name.contains("right") {
        return None;
    }
    Some(name.split("left").map(|part| part.replace("right", "left")).collect::<Vec<_>>().join("right"))
}

/// Appends the mirror image (columns reversed) of each of the `batch` planar images
/// (`[batch, channels, height, width]`, row-major) to `out`.
pub fn mirror_images(images: &[f32], width: usize, out: &mut Vec<f32>) {
    for row in images.chunks_exact(width) {
        out.extend(row.iter().rev());
    }
}

/// Averages heatmaps `[batch, K, h, w]` (`size` = `[w, h]`) with those of the mirrored crops
/// (same layout): map `k` becomes the mean of itself and the column-reversed map of `k`'s mirror
/// partner; a keypoint without a partner keeps its own map.
pub fn average_mirrored(heatmaps: &mut [f32], mirrored: &[f32], partners: &[Option<usize>], size: [usize; 2]) {
    let [width, height] = size;
    let map = width * height;
    let object = partners.len() * map;
    if object == 0 {
        return;
    }
    for (maps, mirrored_maps) in heatmaps.chunks_exact_mut(object).zip(mirrored.chunks_exact(object)) {
        for (k, partner) in partners.iter().enumerate() {
            let Some(partner) = *partner else { continue };
            let own = &mut maps[k * map..(k + 1) * map];
            let other = &mirrored_maps[partner * map..(partner + 1) * map];
            for (own_row, other_row) in own.chunks_exact_mut(width).zip(other.chunks_exact(width)) {
                for (value, mirrored_value) in own_row.iter_mut().zip(other_row.iter().rev()) {
                    *value = 0.5 * (*value + mirrored_value);
                }
            }
        }
    }
}
