//! The mock camera's scenes with a mesh library (`-p mesh_library:=LIB`): every object is the
//! library's mesh, and its ground truth is that mesh's keypoints, scaled and moved.

mod common;

use common::*;
use inn3d_model::contract::{MODEL_JSON, ModelJson};
use inn3d_model::meshes::library::MeshLibrary;
use inn3d_model::meshes::{MeshSplit, sweethome3d};
use inn3d_model::render::{MeshSource, RenderConfig};
use inn3d_msgs::builtin_interfaces::Time;
use inn3d_msgs::std_msgs::Header;
use inn3d_node::scene::SceneMaker;
use nalgebra::Matrix3xX;

#[test]
fn mesh_scenes_carry_the_mesh_keypoints_as_ground_truth() {
    let library = tempfile::tempdir().unwrap();
    sweethome3d::import(&repo().join("model/tests/data/sweethome3d"), library.path(), |_| {}).unwrap();
    let model = ModelJson::read(&repo().join("models/chair").join(MODEL_JSON)).unwrap();
    let placed = MeshLibrary::load(library.path(), &model.skeleton(), MeshSplit::Train).unwrap();
    assert_eq!(placed.len(), 1, "the fixture's one chair");
    let mesh_keypoints = &placed[0].keypoints;
    let meshes = MeshSource { library: library.path().to_path_buf(), split: MeshSplit::Train, probability: 1.0 };
    let render = RenderConfig { meshes: Some(meshes), ..RenderConfig::default() };
    let mut with_meshes = SceneMaker::with_render(model.clone(), 640, 480, 2, 77, render).unwrap();
    let mut sticks = SceneMaker::new(model, 640, 480, 2, 77).unwrap();
    for i in 0..3 {
        let header = Header { stamp: Time { sec: i, nanosec: 0 }, frame_id: "camera_optical_frame".into() };
        let scene = with_meshes.next(&header).unwrap();
        assert_ne!(scene.image.data, sticks.next(&header).unwrap().image.data, "frame {i}: meshes, not sticks");
        for s in &scene.skeletons.skeletons {
            let y = Matrix3xX::from_fn(s.points.len(), |r, c| [s.points[c].x, s.points[c].y, s.points[c].z][r]);
            // y = scale · keypoints + shift, exactly (up to rounding).
            let n = y.ncols() as f64;
            let (my, mk) = (y.column_sum() / n, mesh_keypoints.column_sum() / n);
            let scale = (y.column(0) - my).norm() / (mesh_keypoints.column(0) - mk).norm();
            let mut expected = mesh_keypoints * scale;
            for mut c in expected.column_iter_mut() {
                c += my - mk * scale;
            }
            assert!((expected - &y).amax() < 1e-6 * scale, "frame {i}: the ground truth is the mesh's keypoints");
        }
    }
}
