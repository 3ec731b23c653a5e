//! `inn3d_node`: image (+ detections, camera_info) in; keypoints, skeletons, detections_3d,
//! markers, debug_image, /diagnostics and /tf out. Parameters and remaps in ROS 2 conventions:
//! `inn3d_node --ros-args --params-file launch_cfg/params/inn3d.yaml -p model_dir:=models/chair -r image:=/camera/image_raw`.
//! The node itself is `inn3d_node::live::LiveNode`; this is its wiring.

use anyhow::Result;
use inn3d_launch::RosArgs;
use inn3d_node::live::LiveNode;

/// mimalloc instead of glibc's malloc: the 900 KB frame buffers freed on other threads fragment
/// glibc's arenas (RSS +11-14 % over a 10-minute soak; with mimalloc within -3.9..+3.2 % in two
/// such soaks, docs/benchmarks.md "Soak and overload").
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> Result<()> {
    let args = RosArgs::parse(std::env::args().skip(1))?;
    let level = args.log_level.clone().unwrap_or_else(|| "info".into());
    inn3d_node::logging::init(&format!("{level},rustdds=warn,ros2_client=warn"));
    LiveNode::start(&args)?.spin();
    Ok(())
}
