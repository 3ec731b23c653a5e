//! The `refine` parameter (issue 19): the pipeline the node runs per frame lifts the same frame
//! to other skeletons with the refinement after the interpreter on, and back to the same ones
//! when it is switched off again (it is a runtime parameter: read per frame).

use inn3d_launch::ParamValue;
use inn3d_model::contract::{MODEL_JSON, ModelJson};
use inn3d_msgs::std_msgs::Header;
use inn3d_node::config::{NodeConfig, check_update};
use inn3d_node::pipeline::Pipeline;
use inn3d_node::scene::SceneMaker;

fn bundled_model() -> std::path::PathBuf {
    inn3d_node::resolve_model_dir(None)
}

#[test]
fn refine_changes_the_skeletons_of_the_same_frame() {
    let dir = bundled_model();
    let mut params = NodeConfig::defaults();
    params.insert("backend".into(), ParamValue::String("tract".into()));
    params.insert("inference_threads".into(), ParamValue::Integer(1));
    let config = NodeConfig::from_params(&params).unwrap();
    assert!(!config.refine, "off by default: on estimated keypoints it lowered accuracy on renders");
    let mut pipeline = Pipeline::new(&dir, config).unwrap();
    let model = ModelJson::read(&dir.join(MODEL_JSON)).unwrap();
    let mut scenes = SceneMaker::new(model, 640, 480, 2, 5).unwrap();
    let scene = scenes.next(&Header::default()).unwrap();
    let lift = |pipeline: &mut Pipeline| {
        let result = pipeline.process_message(&scene.image, Some(&scene.detections), None).unwrap();
        assert_eq!(result.objects.len(), 2);
        result.objects.iter().map(|o| o.projected_image.clone()).collect::<Vec<_>>()
    };
    let plain = lift(&mut pipeline);
    // `ros2 param set /inn3d_node refine true`, as the node applies it.
    pipeline.set_config(check_update(&params, "refine", &ParamValue::Bool(true)).unwrap());
    let refined = lift(&mut pipeline);
    for (a, b) in plain.iter().zip(&refined) {
        assert!((a - b).norm() > 1e-3, "refinement left a skeleton unchanged");
    }
    pipeline.set_config(NodeConfig { refine: false, ..pipeline.config().clone() });
    assert_eq!(lift(&mut pipeline), plain, "switched off again: the interpreter's answer");
}
