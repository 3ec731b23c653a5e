//! The shipped skeletons: counts, names, edges that join the parts they should, asset errors,
//! and how well the bases reconstruct real shapes.

use inn3d_model::ModelError;
use inn3d_model::skeleton::{BUILTIN, Skeleton, SkeletonFile, cad_cars, keypointnet, validation};

fn has_edge(s: &Skeleton, a: &str, b: &str) -> bool {
    let (ia, ib) = (
        s.keypoint_index(a).unwrap_or_else(|| panic!("{} has no keypoint {a}", s.category)),
        s.keypoint_index(b).unwrap_or_else(|| panic!("{} has no keypoint {b}", s.category)),
    );
    s.edges.iter().any(|e| (e[0] == ia && e[1] == ib) || (e[0] == ib && e[1] == ia))
}

fn assert_edges(s: &Skeleton, pairs: &[(&str, &str)]) {
    for (a, b) in pairs {
        assert!(has_edge(s, a, b), "{}: no edge {a} - {b}", s.category);
    }
}

const CORNERS: [&str; 4] = ["front_left", "front_right", "back_left", "back_right"];

#[test]
fn categories_have_the_papers_keypoint_and_basis_counts() {
    for (name, n, k) in [
        ("chair", 10, 5),
        ("swivelchair", 13, 7),
        ("bed", 10, 5),
        ("sofa", 14, 7),
        ("table", 8, 6),
        ("car", 12, 6),
        ("chair_keypointnet", 10, 5),
    ] {
        let s = Skeleton::builtin(name).unwrap();
        assert_eq!((s.num_keypoints(), s.num_bases()), (n, k), "{name}");
        assert_eq!(s.ranges.shape.len(), k - 1, "{name}");
        assert!(!s.attribution.is_empty());
    }
}

#[test]
fn chair_leg_feet_connect_to_seat_corners_and_back_posts_to_the_top() {
    let s = Skeleton::builtin("chair").unwrap();
    for c in CORNERS {
        assert_edges(&s, &[(&format!("leg_{c}") as &str, &format!("seat_{c}") as &str)]);
    }
    assert_edges(&s, &[("seat_back_left", "top_left"), ("seat_back_right", "top_right"), ("top_left", "top_right")]);
    assert_edges(
        &s,
        &[
            ("seat_front_left", "seat_front_right"),
            ("seat_front_left", "seat_back_left"),
            ("seat_back_left", "seat_back_right"),
            ("seat_front_right", "seat_back_right"),
        ],
    );
    assert_eq!(s.edges.len(), 11);
    // Geometry agrees with the names: legs below the seat, top above, front at +z, left at +x.
    let y = &s.base_shapes[0];
    let p = |n: &str| y.column(s.keypoint_index(n).unwrap()).into_owned();
    assert!(p("leg_front_left").y < p("seat_front_left").y && p("top_left").y > p("seat_back_left").y);
    assert!(p("seat_front_left").z > p("seat_back_left").z && p("seat_front_left").x > p("seat_front_right").x);
}

#[test]
fn keypointnet_chair_shares_the_paper_chair_skeleton() {
    let (paper, learned) = (Skeleton::builtin("chair").unwrap(), Skeleton::builtin("chair_keypointnet").unwrap());
    assert_eq!(paper.keypoint_names, learned.keypoint_names);
    assert_eq!(paper.edges, learned.edges);
}

#[test]
fn swivel_chair_wheels_meet_at_the_base_and_the_column_carries_the_seat() {
    let s = Skeleton::builtin("swivelchair").unwrap();
    for w in ["wheel_front_left", "wheel_front_right", "wheel_back_right", "wheel_back_left", "wheel_left"] {
        assert_edges(&s, &[(w, "base_center")]);
    }
    assert_edges(
        &s,
        &[
            ("base_center", "seat_center"),
            ("seat_back_left", "top_left"),
            ("seat_back_right", "top_right"),
            ("top_left", "top_right"),
        ],
    );
    assert_edges(&s, &[("seat_front_left", "seat_front_right"), ("seat_back_left", "seat_back_right")]);
}

#[test]
fn table_legs_hang_from_the_top_corners() {
    let s = Skeleton::builtin("table").unwrap();
    for c in CORNERS {
        assert_edges(&s, &[(&format!("leg_{c}") as &str, &format!("top_{c}") as &str)]);
    }
    assert_edges(
        &s,
        &[
            ("top_front_left", "top_front_right"),
            ("top_back_left", "top_back_right"),
            ("top_front_left", "top_back_left"),
            ("top_front_right", "top_back_right"),
        ],
    );
}

#[test]
fn bed_legs_hold_the_frame_and_the_headboard_rises_at_the_back() {
    // The bed is one of the categories the original code permutes: a wrong permutation of
    // base shapes or edges would join the wrong points here.
    let s = Skeleton::builtin("bed").unwrap();
    for c in CORNERS {
        assert_edges(&s, &[(&format!("leg_{c}") as &str, &format!("frame_{c}") as &str)]);
    }
    assert_edges(
        &s,
        &[
            ("frame_back_left", "headboard_top_left"),
            ("frame_back_right", "headboard_top_right"),
            ("headboard_top_left", "headboard_top_right"),
        ],
    );
    assert_edges(
        &s,
        &[
            ("frame_front_left", "frame_front_right"),
            ("frame_front_left", "frame_back_left"),
            ("frame_back_left", "frame_back_right"),
        ],
    );
    let y = &s.base_shapes[0];
    let p = |n: &str| y.column(s.keypoint_index(n).unwrap()).into_owned();
    assert!(p("headboard_top_left").y > p("frame_back_left").y && p("frame_back_left").y > p("leg_back_left").y);
    assert!(p("frame_front_left").z > p("frame_back_left").z);
}

#[test]
fn sofa_legs_hold_the_seat_and_the_arms_rest_on_its_front() {
    let s = Skeleton::builtin("sofa").unwrap();
    for c in CORNERS {
        assert_edges(&s, &[(&format!("leg_{c}") as &str, &format!("seat_{c}") as &str)]);
    }
    for side in ["left", "right"] {
        assert_edges(
            &s,
            &[
                (&format!("arm_back_{side}") as &str, &format!("arm_front_{side}") as &str),
                (&format!("arm_front_{side}"), &format!("seat_front_{side}")),
                (&format!("seat_back_{side}"), &format!("top_{side}")),
            ],
        );
    }
    assert_edges(&s, &[("top_left", "top_right"), ("seat_front_left", "seat_front_right")]);
}

#[test]
fn car_wheels_lights_and_roof_are_joined_like_a_car() {
    let s = Skeleton::builtin("car").unwrap();
    assert_edges(
        &s,
        &[
            ("left_front_wheel", "left_back_wheel"),
            ("right_front_wheel", "right_back_wheel"),
            ("left_front_wheel", "left_front_light"),
            ("left_back_wheel", "left_back_trunk"),
            ("left_front_light", "right_front_light"),
            ("left_front_light", "upper_left_windshield"),
            ("upper_left_windshield", "upper_right_windshield"),
            ("upper_left_windshield", "upper_left_rearwindow"),
            ("upper_left_rearwindow", "left_back_trunk"),
            ("upper_left_rearwindow", "upper_right_rearwindow"),
        ],
    );
    assert_eq!(s.base_names, ["mean", "length", "width", "height", "hood", "trunk"]);
}

#[test]
fn unknown_category_is_a_typed_error_listing_the_known_ones() {
    let err = Skeleton::builtin("giraffe").unwrap_err();
    assert!(matches!(&err, ModelError::UnknownCategory { name, .. } if name == "giraffe"));
    for name in BUILTIN {
        assert!(err.to_string().contains(name), "{err}");
    }
}

#[test]
fn malformed_skeleton_files_are_rejected_with_the_reason() {
    let good = Skeleton::builtin("table").unwrap().to_file();
    let round = good.clone().into_skeleton().unwrap();
    assert_eq!(round, Skeleton::builtin("table").unwrap());

    let mut bad_edge = good.clone();
    bad_edge.edges.push([0, 99]);
    let err = bad_edge.into_skeleton().unwrap_err().to_string();
    assert!(err.contains("[0, 99]"), "{err}");

    let mut nan = good.clone();
    nan.base_shapes[1][2][0] = f64::NAN;
    let err = nan.into_skeleton().unwrap_err().to_string();
    assert!(err.contains("NaN"), "{err}");

    let mut short = good.clone();
    short.base_shapes[0].pop();
    assert!(short.into_skeleton().unwrap_err().to_string().contains("7 points, expected 8"));

    let mut range = good;
    range.ranges.focal = [-1.0, 10.0];
    assert!(range.into_skeleton().unwrap_err().to_string().contains("focal"));

    assert!(matches!(SkeletonFile::from_json("x.json", "{\"category\": 3}"), Err(ModelError::AssetJson { .. })));
    let missing = Skeleton::from_file(std::path::Path::new("/nonexistent/skeleton.json")).unwrap_err();
    assert!(missing.to_string().contains("/nonexistent/skeleton.json"));
}

#[test]
fn shape_rejects_nan_alpha_naming_it() {
    let s = Skeleton::builtin("chair").unwrap();
    let err = s.shape(&[40.0, 1.0, f64::NAN, 0.0, 0.0]).unwrap_err();
    assert!(matches!(&err, ModelError::NonFinite { name, .. } if name == "alpha[2]"), "{err}");
    assert!(matches!(s.shape(&[1.0; 3]), Err(ModelError::ShapeMismatch { expected: 5, got: 3, .. })));
}

#[test]
fn shipped_keypointnet_basis_is_what_the_pca_of_the_shipped_chairs_gives() {
    let (chairs, rejected) = keypointnet::read_chairs(keypointnet::CHAIRS_JSON).unwrap();
    assert_eq!(chairs.len() + rejected.len(), 920);
    assert!(rejected.len() < 20, "{} chairs could not be named", rejected.len());
    let splits = keypointnet::splits().unwrap();
    let train: Vec<_> = chairs.iter().filter(|c| splits.train.contains(&c.model_id)).cloned().collect();
    let learned = keypointnet::pca_chair(&train, 4, &Skeleton::builtin("chair").unwrap()).unwrap();
    let shipped = Skeleton::builtin("chair_keypointnet").unwrap();
    for (a, b) in learned.base_shapes.iter().zip(&shipped.base_shapes) {
        assert!(
            (a - b).abs().max() < 1e-9,
            "regenerate with `inn3d assets keypointnet-pca --out model/assets/chair_keypointnet_pca.json`"
        );
    }
    assert_eq!(learned.ranges, shipped.ranges);
}

#[test]
fn learned_chair_basis_reconstructs_held_out_chairs_better_than_the_mean() {
    let (chairs, _) = keypointnet::read_chairs(keypointnet::CHAIRS_JSON).unwrap();
    let splits = keypointnet::splits().unwrap();
    let test: Vec<_> =
        chairs.iter().filter(|c| splits.test.contains(&c.model_id)).map(|c| c.keypoints.clone()).collect();
    assert!(test.len() > 150);
    let paper = Skeleton::builtin("chair").unwrap();
    let mean = validation::reconstruction_report(&validation::mean_only(&paper), &test).unwrap().mean_rmse;
    let hand = validation::reconstruction_report(&paper, &test).unwrap().mean_rmse;
    let pca =
        validation::reconstruction_report(&Skeleton::builtin("chair_keypointnet").unwrap(), &test).unwrap().mean_rmse;
    assert!(hand < 0.6 * mean && pca < hand, "mean {mean:.4}, paper bases {hand:.4}, PCA {pca:.4}");
}

#[test]
fn hand_designed_car_bases_reconstruct_real_cad_cars() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/occlusion_net/pca_3d_cad.npy");
    let car = Skeleton::builtin("car").unwrap();
    let (cars, rejected) = cad_cars::read_occlusion_net(&path, &car).unwrap();
    assert_eq!(cars.len() + rejected, 472);
    assert!(rejected < 20, "{rejected} cars could not be named");
    let mean = validation::reconstruction_report(&validation::mean_only(&car), &cars).unwrap();
    let full = validation::reconstruction_report(&car, &cars).unwrap();
    // Measured: mean only 0.051, with the five bases 0.022 of the diagonal.
    assert!(
        full.mean_rmse < 0.03 && full.mean_rmse < 0.6 * mean.mean_rmse,
        "mean {:.4} vs bases {:.4}",
        mean.mean_rmse,
        full.mean_rmse
    );
    for (name, e) in &full.per_keypoint {
        assert!(*e < 0.035, "{name}: {e:.4} of the diagonal");
    }
}
