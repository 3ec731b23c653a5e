//! ROS 2 configuration conventions for inn3d's processes: parameter files
//! (`node: ros__parameters:` YAML with wildcards), the `--ros-args` command line (`-p`, `-r`,
//! `--params-file`), and how they combine. ros2-client does not parse these; rcl's rules are
//! followed so that the same files and command lines work with C++ and Python nodes.

pub mod error;
pub mod param_value;
pub mod params_file;
pub mod ros_args;

pub use error::LaunchError;
pub use param_value::ParamValue;
pub use params_file::{ParamsFile, node_matches};
pub use ros_args::RosArgs;
pub mod launch_file;
pub use launch_file::{LaunchFile, NodeAction};
