//! Real furniture meshes: the Sweet Home 3D import on a two-catalogue fixture (CC0 and CC-BY pieces
//! from Debian's sweethome3d-furniture, `tests/data/sweethome3d`), the keypoint placement, the
//! library's checks, and mesh renders (labels and visibility).

use std::path::{Path, PathBuf};

use inn3d_model::camera;
use inn3d_model::camera::project_shape;
use inn3d_model::meshes::library::{LIBRARY_FILE, MeshLibrary};
use inn3d_model::meshes::{MeshSplit, sweethome3d};
use inn3d_model::render::{MeshSource, RenderConfig, Renderer};
use inn3d_model::skeleton::Skeleton;
use inn3d_model::synth::SynthConfig;
use nalgebra::{Matrix3xX, Vector3};

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/sweethome3d")
}

fn import() -> (tempfile::TempDir, MeshLibrary) {
    let out = tempfile::tempdir().unwrap();
    let library = sweethome3d::import(&fixture(), out.path(), |_| {}).unwrap();
    (out, library)
}

fn keypoint(library: &MeshLibrary, id: &str, name: &str) -> Vector3<f64> {
    let m = library.meshes.iter().find(|m| m.id == id).unwrap();
    let s = Skeleton::builtin(&m.category).unwrap();
    Vector3::from(m.keypoints[s.keypoint_index(name).unwrap()])
}

#[test]
fn import_places_keypoints_on_tables_and_chairs_and_refuses_a_pedestal_with_why() {
    let (out, library) = import();
    let mut ids: Vec<&str> = library.meshes.iter().map(|m| m.id.as_str()).collect();
    ids.sort();
    assert_eq!(
        ids,
        ["Blend Swap CC-0#chair2", "Blend Swap CC-0#table", "Scopia#convertible-sofa-BZ-closed", "Scopia#table4"]
    );
    assert_eq!(library.refused.len(), 1);
    assert_eq!(library.refused[0].id, "Scopia#coffee_table");
    assert!(library.refused[0].reason.contains("legs do not stand apart"), "{}", library.refused[0].reason);
    for m in &library.meshes {
        assert!(out.path().join(&m.obj).is_file(), "{} copied", m.obj.display());
        assert!(!m.license.is_empty() && !m.creator.is_empty(), "{}: licence and creator kept", m.id);
        assert!(m.basis_residual <= 0.1);
    }
    assert!(out.path().join("blendswap-cc-0/LICENSE.TXT").is_file());
    assert!(out.path().join(LIBRARY_FILE).is_file());
}

#[test]
fn placed_keypoints_sit_where_their_names_say() {
    let (_out, library) = import();
    for id in ["Blend Swap CC-0#table", "Scopia#table4"] {
        let k = |n: &str| keypoint(&library, id, n);
        let height = k("top_front_left").y;
        for side in ["front_left", "front_right", "back_left", "back_right"] {
            assert!(k(&format!("leg_{side}")).y < 0.04 * height, "{id}: leg {side} on the floor");
            assert!((k(&format!("top_{side}")).y - height).abs() < 0.06 * height, "{id}: top {side} level");
        }
        assert!(k("top_front_left").z > k("top_back_left").z && k("leg_front_right").z > k("leg_back_right").z);
        assert!(k("top_front_left").x > k("top_front_right").x && k("leg_back_left").x > k("leg_back_right").x);
    }
    let id = "Blend Swap CC-0#chair2";
    let k = |n: &str| keypoint(&library, id, n);
    let seat = k("seat_front_left").y;
    assert!(k("leg_front_left").y < 0.1 * seat && seat < 0.8 * k("top_left").y, "legs < seat < back top");
    assert!(k("seat_front_left").z > k("seat_back_left").z, "the seat's front is at +z");
    assert!(k("top_left").z < k("seat_front_left").z, "the back is behind the seat's front");
    assert!(k("top_left").x > k("top_right").x && k("seat_front_left").x > k("seat_front_right").x);
    let id = "Scopia#convertible-sofa-BZ-closed";
    let k = |n: &str| keypoint(&library, id, n);
    for lr in ["left", "right"] {
        let (front, back) = (k(&format!("arm_front_{lr}")), k(&format!("arm_back_{lr}")));
        // This sofa's arms are as high as its back (85.8 and 84.5 units).
        let (seat, top) = (k(&format!("seat_front_{lr}")).y, k(&format!("top_{lr}")).y);
        assert!(front.y > seat && front.y <= 1.05 * top, "{lr} arm above the seat, not above the back");
        assert!(front.z > back.z && back.z > k(&format!("top_{lr}")).z, "{lr} arm runs from the back forwards");
    }
    assert!(k("arm_front_left").x > k("seat_front_left").x - 0.2 * (k("seat_front_left").x - k("seat_front_right").x));
    assert!(k("arm_front_left").x > 0.0 && k("arm_front_right").x < 0.0, "left at +x");
    // The seat of this 86.8 cm chair is 44 cm high in its catalogue (dropOnTopElevation).
    let height = k("top_left").y.max(k("top_right").y);
    assert!((seat / height - 44.0 / 86.8).abs() < 0.06, "seat at {:.2} of the height", seat / height);
}

#[test]
fn a_library_whose_keypoints_disagree_with_the_placement_is_refused() {
    let (out, mut library) = import();
    let skeleton = Skeleton::builtin("table").unwrap();
    assert_eq!(MeshLibrary::load(out.path(), &skeleton, MeshSplit::Train).unwrap().len(), 2);
    library.meshes.iter_mut().find(|m| m.id == "Scopia#table4").unwrap().keypoints[0][1] += 1.0;
    library.write(out.path()).unwrap();
    let err = MeshLibrary::load(out.path(), &skeleton, MeshSplit::Train).unwrap_err().to_string();
    assert!(err.contains("import it again"), "{err}");
    let none = MeshLibrary::load(out.path(), &Skeleton::builtin("chair").unwrap(), MeshSplit::Test).unwrap_err();
    assert!(none.to_string().contains("no Test mesh of category chair"), "{none}");
    // A preset whose config names a library that was never made says how to make it.
    let missing = MeshLibrary::load(&out.path().join("runs/meshes-all"), &skeleton, MeshSplit::Train).unwrap_err();
    assert!(missing.to_string().contains("inn3d meshes import --sweethome3d"), "{missing}");
}

#[test]
fn every_fourth_mesh_of_a_category_is_held_out() {
    let (_out, mut library) = import();
    let template = library.meshes[0].clone();
    library.meshes =
        (0..9).map(|i| inn3d_model::meshes::LibraryMesh { id: format!("m{i}"), ..template.clone() }).collect();
    library.assign_splits();
    let test: Vec<&str> = library.meshes.iter().filter(|m| m.split == MeshSplit::Test).map(|m| m.id.as_str()).collect();
    assert_eq!(test, ["m3", "m7"]);
}

#[test]
fn the_listed_held_out_meshes_stay_held_out_when_another_mesh_is_refused() {
    let (_out, mut library) = import();
    let template = inn3d_model::meshes::LibraryMesh { category: "chair".into(), ..library.meshes[0].clone() };
    let chair = |id: &str| inn3d_model::meshes::LibraryMesh { id: id.into(), ..template.clone() };
    // Three of the held-out chairs (HELD_OUT_MESHES) among the training chairs beside them by id.
    let ids = [
        "Blend Swap CC-0#chair",
        "Blend Swap CC-0#chair2",
        "Blend Swap CC-0#oakChair",
        "Scopia#bar_chair",
        "Scopia#bar_stool",
        "Scopia#kids_desk_chair",
        "Scopia#ryokanChair",
    ];
    library.meshes = ids.iter().map(|id| chair(id)).collect();
    let held_out = |library: &MeshLibrary| -> Vec<String> {
        library.meshes.iter().filter(|m| m.split == MeshSplit::Test).map(|m| m.id.clone()).collect()
    };
    library.assign_splits();
    assert_eq!(held_out(&library), ["Blend Swap CC-0#chair", "Blend Swap CC-0#oakChair", "Scopia#bar_chair"]);
    // Refusing one (the kids' desk chair, since the 60 % cross-section check) moves no other.
    library.meshes.retain(|m| m.id != "Scopia#kids_desk_chair");
    library.assign_splits();
    assert_eq!(held_out(&library), ["Blend Swap CC-0#chair", "Blend Swap CC-0#oakChair", "Scopia#bar_chair"]);
}

#[test]
fn a_pedestal_whose_feet_flare_past_mid_height_is_refused_and_four_legs_are_placed() {
    let skeleton = Skeleton::builtin("table").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let top = ([-0.5, 0.70, -0.4], [0.5, 0.75, 0.4]);
    let place = |boxes: &[([f64; 3], [f64; 3])]| {
        let path = dir.path().join("table.obj");
        std::fs::write(&path, boxes_obj(boxes)).unwrap();
        let mut mesh = inn3d_model::meshes::FurnitureMesh::load_obj(&path, None).unwrap();
        inn3d_model::meshes::placement::place(&skeleton, &mut mesh)
    };
    let corners = [(-0.48, -0.38), (0.43, -0.38), (-0.48, 0.33), (0.43, 0.33)];
    // Four legs up to the top: placed.
    let mut legs = vec![top];
    legs.extend(corners.iter().map(|&(x, z)| ([x, 0.0, z], [x + 0.05, 0.70, z + 0.05])));
    assert!(place(&legs).is_ok(), "{:?}", place(&legs).err());
    // A column on feet that reach 0.2 up: wide at 45 % of half the height (0.17), a column at 60 % (0.225).
    let mut pedestal = vec![top, ([-0.05, 0.0, -0.05], [0.05, 0.70, 0.05])];
    pedestal.extend(corners.iter().map(|&(x, z)| ([x, 0.0, z], [x + 0.05, 0.2, z + 0.05])));
    pedestal.extend([([-0.48, 0.15, -0.03], [0.48, 0.2, 0.03]), ([-0.03, 0.15, -0.38], [0.03, 0.2, 0.38])]);
    let err = place(&pedestal).unwrap_err().to_string();
    assert!(err.contains("a pedestal, not legs") && err.contains("at height 0.225"), "{err}");
}

fn mesh_renderer(library: &Path, category: &str) -> Renderer {
    let meshes = Some(MeshSource { library: library.to_path_buf(), split: MeshSplit::Train, probability: 1.0 });
    let config = RenderConfig { meshes, ..RenderConfig::plain() };
    Renderer::new(Skeleton::builtin(category).unwrap(), SynthConfig::default(), config, 9).unwrap()
}

#[test]
fn mesh_renders_label_the_projected_mesh_keypoints_and_are_deterministic() {
    let (out, _) = import();
    let r = mesh_renderer(out.path(), "table");
    let plain =
        Renderer::new(Skeleton::builtin("table").unwrap(), SynthConfig::default(), RenderConfig::default(), 9).unwrap();
    let [w, h] = r.skeleton().image_size;
    let centre = [w as f64 / 2.0, h as f64 / 2.0];
    for i in 0..6 {
        let a = r.render(i).unwrap();
        let x = project_shape(&a.sample.keypoints_3d, &a.sample.params, centre).unwrap();
        assert_eq!(x, a.sample.keypoints_2d, "sample {i}");
        // The labels' 3D shape is a mesh's, expressed in the basis for alpha.
        let fit = r.skeleton().fit_shape(&a.sample.keypoints_3d);
        assert_eq!(fit.alpha, a.sample.params.alpha);
        assert_ne!(a.sample.keypoints_3d, plain.render(i).unwrap().sample.keypoints_3d, "the mesh replaced the shape");
        assert_eq!(a.rgb, r.render(i).unwrap().rgb, "same index, same image");
    }
}

/// Whether the segment from `point` to the camera centre (view frame; Eq. 3 puts it at
/// z = −f) passes through a triangle farther than `margin` from `point` (Möller–Trumbore).
fn hidden_by_ray(
    point: Vector3<f64>,
    inv_focal: f64,
    view: &Matrix3xX<f64>,
    triangles: &[[u32; 3]],
    margin: f64,
) -> bool {
    let eye = Vector3::new(0.0, 0.0, -1.0 / inv_focal);
    let dir = eye - point;
    let length = dir.norm();
    triangles.iter().any(|t| {
        let [a, b, c] = t.map(|i| view.column(i as usize).into_owned());
        let (e1, e2) = (b - a, c - a);
        let p = dir.cross(&e2);
        let det = e1.dot(&p);
        if det.abs() < 1e-12 {
            return false;
        }
        let s = point - a;
        let u = s.dot(&p) / det;
        let q = s.cross(&e1);
        let v = dir.dot(&q) / det;
        let t = e2.dot(&q) / det;
        u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t * length > margin && t < 1.0
    })
}

#[test]
fn mesh_visibility_agrees_with_ray_casting() {
    let (out, _) = import();
    let r = mesh_renderer(out.path(), "chair");
    let placed = MeshLibrary::load(out.path(), r.skeleton(), MeshSplit::Train).unwrap();
    assert_eq!(placed.len(), 1, "one chair in the fixture, so every render is it");
    let mesh = &placed[0];
    let (mut agree, mut total, mut hidden) = (0, 0, 0);
    for i in 0..30 {
        let a = r.render(i).unwrap();
        // Recover the render's placement of the mesh from its keypoints (scale and shift).
        let k = &a.sample.keypoints_3d;
        let n = k.ncols() as f64;
        let (mk, mm) = (k.column_sum() / n, mesh.keypoints.column_sum() / n);
        let scale = (k.column(0) - mk).norm() / (mesh.keypoints.column(0) - mm).norm();
        let mut vertices = &mesh.mesh.vertices * scale;
        for mut c in vertices.column_iter_mut() {
            c += mk - mm * scale;
        }
        let view = camera::transform(&vertices, &a.sample.params);
        let keypoints = camera::transform(k, &a.sample.params);
        let margin = 0.03 * Skeleton::diagonal(k);
        for (j, q) in keypoints.column_iter().enumerate() {
            let ray_hidden =
                hidden_by_ray(q.into_owned(), a.sample.params.inv_focal, &view, &mesh.mesh.triangles, margin);
            hidden += ray_hidden as usize;
            agree += (a.visible[j] != ray_hidden) as usize;
            total += 1;
        }
    }
    assert!(hidden > 0, "some keypoints are hidden by the chair itself");
    assert!(agree as f64 >= 0.9 * total as f64, "z-buffer and rays agree on {agree} of {total} keypoints");
}

/// An OBJ of axis-aligned boxes `(min, max)`, each as six quads.
fn boxes_obj(boxes: &[([f64; 3], [f64; 3])]) -> String {
    let mut obj = String::new();
    for (b, (lo, hi)) in boxes.iter().enumerate() {
        for i in 0..8 {
            let pick = |axis: usize| if i >> axis & 1 == 1 { hi[axis] } else { lo[axis] };
            obj += &format!("v {} {} {}\n", pick(0), pick(1), pick(2));
        }
        let o = 8 * b + 1;
        for [a, c, d, e] in [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]] {
            obj += &format!("f {} {} {} {}\n", o + a, o + c, o + d, o + e);
        }
    }
    obj
}

#[test]
fn keypointnet_chairs_keep_their_annotated_keypoints_and_measure_the_placement() {
    // A box chair in ShapeNet's frame (front towards −z, so the back is at +z), and its annotation
    // in KeypointNet's format: 0–1 back top, 2–5 seat corners, 17–20 leg ends.
    let dir = tempfile::tempdir().unwrap();
    let shapenet = dir.path().join("shapenet");
    let mesh_dir = shapenet.join("03001627/boxchair/models");
    std::fs::create_dir_all(&mesh_dir).unwrap();
    let mut boxes = vec![([-0.25, 0.45, -0.25], [0.25, 0.5, 0.25]), ([-0.25, 0.5, 0.21], [0.25, 1.0, 0.25])];
    for (x, z) in [(-0.25, -0.25), (0.21, -0.25), (-0.25, 0.21), (0.21, 0.21)] {
        boxes.push(([x, 0.0, z], [x + 0.04, 0.45, z + 0.04]));
    }
    std::fs::write(mesh_dir.join("model_normalized.obj"), boxes_obj(&boxes)).unwrap();
    let mut points = vec![(0, [0.25, 1.0, 0.23]), (1, [-0.25, 1.0, 0.23])];
    for (i, (x, z)) in [(0.25, 0.25), (-0.25, 0.25), (0.25, -0.25), (-0.25, -0.25)].into_iter().enumerate() {
        points.push((2 + i, [x, 0.5, z]));
        points.push((17 + i, [x * 0.92, 0.0, z * 0.92]));
    }
    let keypoints: Vec<serde_json::Value> =
        points.iter().map(|(id, xyz)| serde_json::json!({"semantic_id": id, "xyz": xyz})).collect();
    let annotations = dir.path().join("chair.json");
    let json = serde_json::json!([{"class_id": "03001627", "model_id": "boxchair", "keypoints": keypoints}]);
    std::fs::write(&annotations, json.to_string()).unwrap();

    let out = dir.path().join("library");
    let (library, missing) = inn3d_model::meshes::keypointnet::import(&annotations, &shapenet, &out).unwrap();
    assert_eq!(missing, 0);
    let m = &library.meshes[0];
    assert!(m.annotated && m.id == "KeypointNet#boxchair" && m.split == MeshSplit::Train);
    let skeleton = Skeleton::builtin("chair").unwrap();
    // Turned into our frame (front +z, left +x): the back top left is ShapeNet's (−0.25, 1, 0.23)
    // turned to (0.25, 1, −0.23), then moved with the mesh (centred in x and z, on the floor).
    let top_left = Vector3::from(m.keypoints[skeleton.keypoint_index("top_left").unwrap()]);
    assert!((top_left - Vector3::new(0.25, 1.0, -0.23)).norm() < 1e-9, "{top_left:?}");
    let error = m.placement_error.expect("the procedure places this chair");
    assert!(error < 0.05, "placement against the annotation: {error:.3} of the diagonal");
    let loaded = MeshLibrary::load(&out, &skeleton, MeshSplit::Train).unwrap();
    assert_eq!(loaded[0].keypoints.column(9), top_left, "an annotated mesh keeps its stored keypoints");
}
