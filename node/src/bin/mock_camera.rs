//! `mock_camera`: a camera driver stand-in publishing rendered scenes (with their truth) or a
//! folder of photos at a fixed rate (`inn3d_node::mock_camera` says what and how).
//!
//! `mock_camera --ros-args -p model_dir:=models/chair -p rate:=5.0 -p frames:=0`
//! `-p trajectory:=orbit` (or `dolly`, `shake`), `-p image_dir:=photos`,
//! `-p transport:=iceoryx2`, `-p bag:=DIR`, `-p depth:=true`.

use anyhow::Result;
use inn3d_launch::RosArgs;
use inn3d_node::mock_camera::MockCamera;

fn main() -> Result<()> {
    inn3d_node::logging::init("info,rustdds=warn,ros2_client=warn");
    let args = RosArgs::parse(std::env::args().skip(1))?;
    MockCamera::start(&args)?.run()?;
    Ok(())
}
