//! `inn3d_detector`: image in; vision_msgs/Detection2DArray on `detections` (COCO class names,
//! the image's stamp and frame_id) and /diagnostics out, for `inn3d_node` on a camera without a
//! detector of its own:
//! `inn3d_detector --ros-args --params-file launch_cfg/params/detector.yaml -r image:=/camera/image_raw`.
//! The node itself is `inn3d_node::live::detector::LiveDetector`; this is its wiring.

use anyhow::Result;
use inn3d_launch::RosArgs;
use inn3d_node::live::detector::LiveDetector;

fn main() -> Result<()> {
    let args = RosArgs::parse(std::env::args().skip(1))?;
    let level = args.log_level.clone().unwrap_or_else(|| "info".into());
    inn3d_node::logging::init(&format!("{level},rustdds=warn,ros2_client=warn"));
    LiveDetector::start(&args)?.spin();
    Ok(())
}
