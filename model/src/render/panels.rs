//! Solid panels spanned by keypoints — a seat, a chair back, sofa arms, a table top, a mattress and
//! headboard, a car's body — drawn with the limbs so a render looks like the furniture and not
//! only its stick figure. Each panel is a quadrilateral of four keypoints (two triangles, so it
//! need not be planar) and passes through them, so the labels stay the projected keypoints and a
//! panel hides exactly the keypoints behind it in the z-buffer.

use crate::skeleton::Skeleton;

/// The panels of a builtin category by keypoint names, in order around each quadrilateral.
const PANELS: &[(&str, &[[&str; 4]])] = &[
    ("chair", CHAIR),
    ("chair_keypointnet", CHAIR),
    ("swivelchair", CHAIR),
    (
        "sofa",
        &[
            ["seat_front_right", "seat_front_left", "seat_back_left", "seat_back_right"],
            ["seat_back_right", "seat_back_left", "top_left", "top_right"],
            ["arm_back_right", "arm_front_right", "seat_front_right", "seat_back_right"],
            ["arm_back_left", "arm_front_left", "seat_front_left", "seat_back_left"],
        ],
    ),
    (
        "bed",
        &[
            ["frame_front_right", "frame_front_left", "frame_back_left", "frame_back_right"],
            ["frame_back_right", "frame_back_left", "headboard_top_left", "headboard_top_right"],
        ],
    ),
    ("table", &[["top_front_right", "top_front_left", "top_back_left", "top_back_right"]]),
    (
        "car",
        &[
            ["left_front_light", "right_front_light", "upper_right_windshield", "upper_left_windshield"],
            ["upper_left_windshield", "upper_right_windshield", "upper_right_rearwindow", "upper_left_rearwindow"],
            ["upper_left_rearwindow", "upper_right_rearwindow", "right_back_trunk", "left_back_trunk"],
            ["left_front_wheel", "left_back_wheel", "left_back_trunk", "left_front_light"],
            ["right_front_wheel", "right_back_wheel", "right_back_trunk", "right_front_light"],
            ["left_front_wheel", "right_front_wheel", "right_front_light", "left_front_light"],
            ["left_back_wheel", "right_back_wheel", "right_back_trunk", "left_back_trunk"],
        ],
    ),
];

const CHAIR: &[[&str; 4]] = &[
    ["seat_front_right", "seat_front_left", "seat_back_left", "seat_back_right"],
    ["seat_back_right", "seat_back_left", "top_left", "top_right"],
];

/// Keypoint indices of `skeleton`'s panels; none for a category without a table here, and a
/// panel naming a keypoint the skeleton lacks is left out.
pub fn panels(skeleton: &Skeleton) -> Vec<[usize; 4]> {
    let Some((_, quads)) = PANELS.iter().find(|(c, _)| *c == skeleton.category) else { return Vec::new() };
    quads
        .iter()
        .filter_map(|names| {
            let mut quad = [0; 4];
            for (slot, name) in quad.iter_mut().zip(names) {
                *slot = skeleton.keypoint_index(name)?;
            }
            Some(quad)
        })
        .collect()
}
