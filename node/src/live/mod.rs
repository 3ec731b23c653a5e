//! The live node: [`Inn3dNode`] wired to ROS 2 (a DDS participant on `ROS_DOMAIN_ID`, the
//! subscriptions, publishers and parameter services) and, where configured, to iceoryx2.
//! `inn3d_node`'s `main` is `LiveNode::start(args)?.spin()`.

pub mod detector;
mod inputs;
mod params;
mod publishers;
mod wakeup;

use std::path::PathBuf;
use std::sync::mpsc::Receiver;

use inn3d_launch::{LaunchError, ParamValue, RosArgs};
use ros2_client::dds::Node;

pub use inputs::Inputs;
pub use publishers::Publishers;
pub use wakeup::Wakeup;

use crate::config::{ConfigError, NodeConfig};
use crate::node::Inn3dNode;
use crate::pipeline::Pipeline;
use crate::resolve_model_dir;
use crate::ros::{self, RosError};
use crate::shm::ShmError;

pub const NODE_NAME: &str = "inn3d_node";

#[derive(Debug, thiserror::Error)]
pub enum StartError {
    #[error("reading the node's arguments and parameters")]
    Arguments(#[from] LaunchError),
    #[error("the node's parameters")]
    Config(#[from] ConfigError),
    #[error("loading the model from {}", dir.display())]
    Model {
        dir: PathBuf,
        #[source]
        source: inn3d_model::ModelError,
    },
    #[error(transparent)]
    Ros(#[from] RosError),
    #[error("the loop's wake-up (mio)")]
    Wakeup(#[source] std::io::Error),
    #[error("{what} over iceoryx2")]
    Shm {
        what: &'static str,
        #[source]
        source: ShmError,
    },
}

pub struct LiveNode {
    core: Inn3dNode,
    ros_node: Node,
    inputs: Inputs,
    publishers: Publishers,
    parameter_changes: Receiver<(String, ParamValue)>,
    wakeup: Wakeup,
}

impl LiveNode {
    /// Loads the model, joins the ROS graph and subscribes; the node spins its services in the
    /// background from here on.
    pub fn start(args: &RosArgs) -> Result<LiveNode, StartError> {
        let fqn = args.fully_qualified_name(NODE_NAME);
        let params = args.resolve_parameters(&fqn, NodeConfig::defaults())?;
        let config = NodeConfig::from_params(&params)?;
        let dir = resolve_model_dir(config.model_dir.as_deref());
        let pipeline =
            Pipeline::new(&dir, config.clone()).map_err(|source| StartError::Model { dir: dir.clone(), source })?;
        tracing::info!(model = %dir.display(), category = pipeline.category(), backend = pipeline.predictor.backend(), estimator = pipeline.predictor.estimator_graph(), "model loaded");

        let context = ros::context_from_env()?;
        let mut wakeup = Wakeup::new().map_err(StartError::Wakeup)?;
        let (options, parameter_changes) = params::declare(&params, crate::config::check_update, wakeup.waker());
        let mut ros_node = context.new_node(ros::node_name(&fqn)?, options).map_err(|e| dds_error("node", e))?;
        tracing::info!(node = %fqn, domain = context.domain_id(), "node started");
        let mut inputs = Inputs::new(&mut ros_node, args, &config, NODE_NAME)?;
        inputs.watch(&mut wakeup).map_err(StartError::Wakeup)?;
        let publishers = Publishers::new(&mut ros_node, args, &config, NODE_NAME)?;
        let spinner = ros_node.spinner().map_err(|e| dds_error("the node's spinner", e))?;
        smol::spawn(spinner.spin()).detach();
        let core = Inn3dNode::new(&fqn, params, pipeline);
        Ok(LiveNode { core, ros_node, inputs, publishers, parameter_changes, wakeup })
    }

    /// Serves until the process ends: parameter changes, then inputs, then the newest ready
    /// frame, then diagnostics when due; between passes with nothing to do it waits for an
    /// input or a parameter change, or until diagnostics are due.
    pub fn spin(mut self) -> ! {
        loop {
            let busy = self.pass();
            if !busy {
                self.wakeup.idle(self.core.until_diagnostics());
            }
        }
    }

    /// One pass of the loop; true when any input arrived.
    fn pass(&mut self) -> bool {
        for (name, value) in self.parameter_changes.try_iter() {
            self.core.set_parameter(name, value);
        }
        let busy = self.inputs.poll(&mut self.core);
        if let Some(frame) = self.core.take_frame() {
            self.core.on_frame(frame, &mut self.publishers.sink(&self.ros_node));
        }
        let sim_time = self.core.config().use_sim_time.then_some(self.inputs.sim_now);
        let stamp = || match sim_time {
            Some(now) => now.unwrap_or_default(),
            None => ros::now(),
        };
        if let Some(msg) = self.core.diagnostics_due(stamp) {
            self.publishers.diagnostics(msg);
        }
        busy
    }
}

pub(crate) fn dds_error(what: &str, e: impl std::fmt::Debug) -> RosError {
    RosError::Dds { what: what.into(), reason: format!("{e:?}") }
}
