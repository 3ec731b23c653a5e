//! The track filter in the node (`smoothing`), in process: along a rendered orbit the filtered
//! node's poses step more steadily than the raw node's, lag no more than a frame and are no
//! further from the truth; off, the node publishes the frame's own lift.

use inn3d_launch::ParamValue;
use inn3d_model::contract::{MODEL_JSON, ModelJson};
use inn3d_model::render::Trajectory;
use inn3d_node::config::NodeConfig;
use inn3d_node::node::Inn3dNode;
use inn3d_node::pipeline::Pipeline;
use inn3d_node::scene::SceneMaker;
use inn3d_node::trajectory_eval::{PathRun, path_row, run_path};

const FRAMES: usize = 40;
const RATE_HZ: f64 = 10.0;

fn orbit(smoothing: bool) -> (PathRun, Inn3dNode) {
    let dir = inn3d_node::resolve_model_dir(None);
    let mut params = NodeConfig::defaults();
    params.insert("backend".into(), ParamValue::String("tract".into()));
    params.insert("inference_threads".into(), ParamValue::Integer(1));
    params.insert("smoothing".into(), ParamValue::Bool(smoothing));
    let pipeline = Pipeline::new(&dir, NodeConfig::from_params(&params).unwrap()).unwrap();
    let mut node = Inn3dNode::new("/inn3d_node", params, pipeline);
    let model = ModelJson::read(&dir.join(MODEL_JSON)).unwrap();
    let mut scenes = SceneMaker::new(model, 640, 480, 1, 11).unwrap().with_trajectory(Trajectory::Orbit, RATE_HZ);
    (run_path(&mut node, &mut scenes, FRAMES, RATE_HZ).unwrap(), node)
}

#[test]
fn filtered_poses_follow_an_orbit_more_steadily() {
    let (raw, _) = orbit(false);
    let (filtered, node) = orbit(true);
    let row = path_row("orbit", 0, &raw, &filtered);
    let (r, f) = (&row.raw, &row.filtered);
    if std::env::var_os("INN3D_DEBUG_SERIES").is_some() {
        let ((a, t), (b, _)) = (raw.series(0), filtered.series(0));
        for k in 0..t.len() {
            eprintln!(
                "{k} truth {:.0} raw {:.0} filtered {:.0} | pos {:?} raw {:?} filt {:?}",
                t[k].azimuth.to_degrees(),
                a[k].unwrap().azimuth.to_degrees(),
                b[k].unwrap().azimuth.to_degrees(),
                t[k].position.as_slice(),
                a[k].unwrap().position.as_slice(),
                b[k].unwrap().position.as_slice()
            );
        }
    }
    eprintln!("orbit, raw: {r:?}\norbit, filtered: {f:?}\ngates: {:?}", node.stats().filter_steps);
    assert_eq!((r.answered, f.answered), (FRAMES, FRAMES), "every frame answered");
    // Measured here (tract): azimuth jitter 16.3 → 3.5°, wrong views 10 → 0 % (a four-frame flip
    // held), azimuth error 16.2 → 11.6°.
    assert!(
        f.azimuth_jitter_deg * 2.0 < r.azimuth_jitter_deg,
        "azimuth jitter {} against raw {}",
        f.azimuth_jitter_deg,
        r.azimuth_jitter_deg
    );
    assert!(f.wrong_view < r.wrong_view, "wrong views {} against raw {}", f.wrong_view, r.wrong_view);
    assert!(
        f.position_jitter * 1.3 < r.position_jitter,
        "translation jitter {} against raw {}",
        f.position_jitter,
        r.position_jitter
    );
    assert!(row.lag_frames <= 1, "the filter lags {} frames", row.lag_frames);
    assert!(
        f.azimuth_error_deg <= r.azimuth_error_deg + 2.0,
        "error {} against raw {}",
        f.azimuth_error_deg,
        r.azimuth_error_deg
    );
    // The published skeleton is placed at the published pose: its points' centroid is the position.
    for answer in &filtered.answers {
        let s = &answer.skeletons[0];
        let n = s.points.len() as f64;
        let centroid = s.points.iter().fold([0.0; 3], |c, p| [c[0] + p.x / n, c[1] + p.y / n, c[2] + p.z / n]);
        let p = &s.pose.pose.position;
        assert!((centroid[0] - p.x).abs() + (centroid[1] - p.y).abs() + (centroid[2] - p.z).abs() < 1e-6);
    }
}
