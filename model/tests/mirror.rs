//! Test-time mirror averaging (`inn3d_model::flip`): left/right partners from the keypoint
//! names, heatmaps of a mirrored skeleton averaged back onto the original's, and the shipped
//! chair's answers on a crop and on its mirror image being each other's mirror.

use std::path::Path;

use inn3d_model::flip::{average_mirrored, mirror_images, mirror_partners};
use inn3d_model::heatmap::{self, HeatmapGeometry};
use inn3d_model::infer::Backend;
use inn3d_model::infer::int8::Int8Mode;
use inn3d_model::predict::{Inference, Predictor};
use inn3d_model::render::{RenderConfig, Renderer};
use inn3d_model::skeleton::Skeleton;
use inn3d_model::synth::SynthConfig;
use nalgebra::Matrix2xX;

/// The category's keypoint index by name, and its mirror partners.
fn partners_of(category: &str) -> (impl Fn(&str) -> usize, Vec<Option<usize>>) {
    let skeleton = Skeleton::builtin(category).unwrap();
    let partners = mirror_partners(&skeleton.keypoint_names);
    (move |name: &str| skeleton.keypoint_index(name).unwrap(), partners)
}

#[test]
fn partners_swap_left_and_right_and_keep_the_middle() {
    let (index, partners) = partners_of("chair");
    assert_eq!(partners[index("leg_front_left")], Some(index("leg_front_right")));
    assert_eq!(partners[index("top_right")], Some(index("top_left")));
    let (index, partners) = partners_of("car");
    assert_eq!(partners[index("left_back_trunk")], Some(index("right_back_trunk")));
    assert_eq!(partners[index("upper_right_windshield")], Some(index("upper_left_windshield")));
    // The swivel chair's centre points are their own partners; its fifth wheel has none.
    let (index, partners) = partners_of("swivelchair");
    assert_eq!(partners[index("base_center")], Some(index("base_center")));
    assert_eq!(partners[index("wheel_left")], None);
    // Every category: the partner relation is its own inverse.
    for category in ["chair", "swivelchair", "bed", "sofa", "table", "car"] {
        let (_, partners) = partners_of(category);
        for (k, p) in partners.iter().enumerate() {
            if let Some(p) = p {
                assert_eq!(partners[*p], Some(k), "{category}: keypoint {k}");
            }
        }
    }
}

#[test]
fn mirrored_heatmaps_of_the_mirrored_skeleton_average_back_to_the_original() {
    let (_, partners) = partners_of("chair");
    let geometry = HeatmapGeometry { width: 30, height: 40, input_size: [120, 160] };
    let x =
        Matrix2xX::from_fn(partners.len(), |r, c| if r == 0 { 20.0 + 7.3 * c as f64 } else { 30.0 + 9.1 * c as f64 });
    // The mirror image: x → width − x, and keypoint k is drawn as its partner.
    let mut mirrored_x = x.clone();
    for (k, p) in partners.iter().enumerate() {
        let p = p.unwrap();
        mirrored_x[(0, p)] = 120.0 - x[(0, k)];
        mirrored_x[(1, p)] = x[(1, k)];
    }
    let original = heatmap::render(&x, &geometry, 1.0);
    let mirrored = heatmap::render(&mirrored_x, &geometry, 1.0);
    let mut averaged = original.clone();
    average_mirrored(&mut averaged, &mirrored, &partners, [30, 40]);
    let worst = averaged.iter().zip(&original).map(|(a, o)| (a - o).abs()).fold(0.0f32, f32::max);
    assert!(worst < 1e-5, "averaged maps differ from the original by {worst}");
    // A wrong partner table moves the peaks: the check above can fail.
    let mut wrong = original.clone();
    let identity: Vec<Option<usize>> = (0..partners.len()).map(Some).collect();
    average_mirrored(&mut wrong, &mirrored, &identity, [30, 40]);
    assert!(wrong.iter().zip(&original).any(|(a, o)| (a - o).abs() > 0.1));
}

#[test]
fn mirroring_reverses_each_row_and_twice_is_the_identity() {
    let image: Vec<f32> = (0..2 * 3 * 4 * 5).map(|v| v as f32).collect();
    let mut once = Vec::new();
    mirror_images(&image, 5, &mut once);
    assert_eq!(&once[..5], &[4.0, 3.0, 2.0, 1.0, 0.0]);
    let mut twice = Vec::new();
    mirror_images(&once, 5, &mut twice);
    assert_eq!(twice, image);
}

#[test]
fn the_chair_model_answers_a_mirrored_crop_with_the_mirrored_keypoints() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/chair");
    let mut predictor = Predictor::open(
        &dir,
        Inference {
            backend: Backend::Tract,
            int8_estimator: Int8Mode::Off,
            mirror_averaging: true,
            refinement: None,
            view_hypotheses: None,
        },
        1,
    )
    .unwrap();
    let skeleton = predictor.skeleton().clone();
    let partners = mirror_partners(&skeleton.keypoint_names);
    let renderer = Renderer::new(skeleton, SynthConfig::default(), RenderConfig::default(), 4242).unwrap();
    let [width, _] = predictor.input_size();
    let crop = renderer.render(3).unwrap().network_input(width);
    // Answers are in input-plane pixels.
    let plane_width = predictor.plane_size()[0] as f64;
    let mut mirrored_crop = Vec::new();
    mirror_images(&crop, width, &mut mirrored_crop);
    let both: Vec<f32> = crop.iter().chain(&mirrored_crop).copied().collect();
    let answers = predictor.predict(&both, 2).unwrap();
    let (a, b) = (answers[0].as_ref().unwrap(), answers[1].as_ref().unwrap());
    // With averaging the two passes are one computation: keypoint k of the crop is the mirror of
    // its partner in the mirrored crop's answer, to rounding.
    for (k, p) in partners.iter().enumerate() {
        let p = p.unwrap();
        assert!((a.keypoints_2d[(0, k)] - (plane_width - b.keypoints_2d[(0, p)])).abs() < 1e-3, "keypoint {k} x");
        assert!((a.keypoints_2d[(1, k)] - b.keypoints_2d[(1, p)]).abs() < 1e-3, "keypoint {k} y");
    }
    // Without averaging the keypoints differ (the network alone is not mirror-symmetric) and the
    // 3D answer is the same: the interpreter lifts the single pass's heatmaps either way.
    predictor.set_mirror_averaging(false);
    let plain = predictor.predict(&both, 2).unwrap();
    let gap = (plain[0].as_ref().unwrap().params.to_vector() - a.params.to_vector()).amax();
    assert!(gap < 1e-4, "the 3D parameters moved by {gap}");
    let (a, b) = (plain[0].as_ref().unwrap(), plain[1].as_ref().unwrap());
    let gap = partners
        .iter()
        .enumerate()
        .map(|(k, p)| (a.keypoints_2d[(0, k)] - (plane_width - b.keypoints_2d[(0, p.unwrap())])).abs())
        .fold(0.0, f64::max);
    assert!(gap > 1e-3, "plain passes are already mirror images ({gap})");
}
