//! The live node: [`Inn3dNode`] wired to ROS 2 (a DDS participant on `ROS_DOMAIN_ID`, the
//! subscriptions, publishers, parameter services and lifecycle services) and, where configured,
//! to iceoryx2. `inn3d_node`'s `main` is `LiveNode::start(args)?.spin()`.
//!
//! A managed node (`lifecycle`): unconfigured at start; configure loads the model, activate
//! creates the subscriptions and publishers, deactivate drops them (an inactive node waits on its
//! services only), cleanup unloads the model, shutdown ends the process. `autostart` (default)
//! configures and activates at start, as a plain node does.

pub mod detector;
mod inputs;
pub mod lifecycle;
mod params;
mod publishers;
mod wakeup;

use std::path::PathBuf;
use std::sync::mpsc::Receiver;
use std::time::Duration;

use inn3d_launch::{LaunchError, ParamValue, RosArgs};
use ros2_client::dds::Node;
use ros2_client::dds::rustdds::DomainParticipant;

pub use inputs::Inputs;
pub use publishers::Publishers;
pub(crate) use publishers::publish;
pub use wakeup::Wakeup;

use crate::config::{self, ConfigError, NodeConfig};
use crate::lifecycle::Step;
use crate::node::{Inn3dNode, Params};
use crate::pipeline::Pipeline;
use crate::ros::{self, RosError, ServiceWire};
use crate::shm::ShmError;
use lifecycle::{Managed, Steps};

pub const NODE_NAME: &str = "inn3d_node";

/// How long an inactive or unconfigured node sleeps when nothing wakes it (its services do).
pub(crate) const IDLE_WAIT: Duration = Duration::from_secs(1);

/// What keeps the node from starting, or a lifecycle transition from completing.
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
    #[error("lifecycle")]
    Unavailable(#[from] crate::lifecycle::Unavailable),
    #[error("{what} over iceoryx2")]
    Shm {
        what: &'static str,
        #[source]
        source: ShmError,
    },
}

pub struct LiveNode {
    managed: Managed,
    node: ManagedNode,
}

/// Everything of the live node but its lifecycle: what the lifecycle's steps change.
struct ManagedNode {
    shell: Shell,
    /// From configure to cleanup: the model and the node's behaviour.
    core: Option<Inn3dNode>,
    /// While active: the subscriptions and publishers.
    io: Option<(Inputs, Publishers)>,
}

impl LiveNode {
    /// Joins the ROS graph with the parameter and lifecycle services (spun in the background
    /// from here on); with `autostart`, configures and activates, and a failure there is an
    /// error here.
    pub fn start(args: &RosArgs) -> Result<LiveNode, StartError> {
        let fqn = args.fully_qualified_name(NODE_NAME);
        let params = args.resolve_parameters(&fqn, NodeConfig::defaults())?;
        let config = NodeConfig::from_params(&params)?;
        let (shell, managed) = join(args, fqn, params, config.service_mapping, config::check_update)?;
        let node = ManagedNode { shell, core: None, io: None };
        let mut live = LiveNode { managed, node };
        if config.autostart {
            live.managed.autostart(&mut live.node)?;
        }
        Ok(live)
    }

    /// Serves until the node is shut down (`Managed::spin`).
    pub fn spin(mut self) {
        self.managed.spin(&mut self.node);
    }
}

impl Steps for ManagedNode {
    /// While active: inputs, the newest ready frame, diagnostics when due; true when any input
    /// arrived.
    fn serve(&mut self) -> bool {
        let (Some(core), Some((inputs, publishers))) = (&mut self.core, &mut self.io) else { return false };
        let busy = inputs.poll(core);
        if let Some(frame) = core.take_frame() {
            core.on_frame(frame, &mut publishers.sink(&self.shell.ros_node));
        }
        let sim_time = core.config().use_sim_time.then_some(inputs.sim_now);
        let stamp = || match sim_time {
            Some(now) => now.unwrap_or_default(),
            None => ros::now(),
        };
        if let Some(msg) = core.diagnostics_due(stamp) {
            publishers.diagnostics(msg);
        }
        busy
    }

    fn parameters(&mut self) -> bool {
        let core = self.core.as_mut().map(|core| |name, value| core.set_parameter(name, value));
        params::take_changes(&self.shell.parameter_changes, &mut self.shell.params, core, config::check_update)
    }

    fn idle(&mut self) {
        let timeout = match (&self.core, &self.io) {
            (Some(core), Some(_)) => core.until_diagnostics(),
            _ => IDLE_WAIT,
        };
        self.shell.wakeup.idle(timeout);
    }

    fn step(&mut self, step: Step) -> Result<(), StartError> {
        match step {
            Step::Configure => {
                let config = NodeConfig::from_params(&self.shell.params)?;
                let pipeline =
                    Pipeline::from_config(config).map_err(|e| StartError::Model { dir: e.dir, source: e.source })?;
                for (dir, predictor) in pipeline.models() {
                    let (category, backend) = (&predictor.model().category, predictor.backend());
                    tracing::info!(model = %dir.display(), category, backend, estimator = predictor.estimator_graph(), "model loaded");
                }
                self.core = Some(Inn3dNode::new(&self.shell.fqn, self.shell.params.clone(), pipeline));
            }
            Step::Activate => {
                let Some(core) = &self.core else { return Ok(()) };
                let mut inputs = Inputs::new(
                    &self.shell.participant,
                    &mut self.shell.ros_node,
                    &self.shell.args,
                    core.config(),
                    NODE_NAME,
                )?;
                inputs.watch(&mut self.shell.wakeup).map_err(StartError::Wakeup)?;
                let publishers = Publishers::new(&mut self.shell.ros_node, &self.shell.args, core.config(), NODE_NAME)?;
                self.io = Some((inputs, publishers));
            }
            Step::Deactivate => self.io = None,
            Step::Cleanup | Step::Shutdown => {
                self.io = None;
                if let Some(core) = self.core.take() {
                    self.shell.params = core.params().clone();
                }
            }
        }
        Ok(())
    }
}

/// What a live node holds whatever it serves (the node and the detector share it): its name,
/// arguments and parameters, its DDS node (parameters declared, spun in the background) and
/// participant, the accepted parameter changes and the loop's wake-up.
pub(crate) struct Shell {
    pub fqn: String,
    pub args: RosArgs,
    /// The parameters while nothing is loaded (the core holds them from configure on).
    pub params: Params,
    pub ros_node: Node,
    /// The node's DDS participant (for topics ros2-client cannot make: `ros::subscribe_bounded`).
    pub participant: DomainParticipant,
    pub parameter_changes: Receiver<(String, ParamValue)>,
    pub wakeup: Wakeup,
}

/// Joins the graph as `fqn` on `ROS_DOMAIN_ID`, declaring `params` (a change is accepted when
/// `check` accepts it): the node's shell and its lifecycle services.
pub(crate) fn join<T>(
    args: &RosArgs,
    fqn: String,
    params: Params,
    wire: ServiceWire,
    check: impl Fn(&Params, &str, &ParamValue) -> Result<T, ConfigError> + Send + Sync + 'static,
) -> Result<(Shell, Managed), StartError> {
    let context = ros::context_from_env()?;
    let mut wakeup = Wakeup::new().map_err(StartError::Wakeup)?;
    let (options, parameter_changes) = params::declare(&params, check, wakeup.waker());
    let mut ros_node = context.new_node(ros::node_name(&fqn)?, options).map_err(|e| dds_error("node", e))?;
    let managed = Managed::new(&mut ros_node, &fqn, wire, &mut wakeup)?;
    let spinner = ros_node.spinner().map_err(|e| dds_error("the node's spinner", e))?;
    smol::spawn(spinner.spin()).detach();
    tracing::info!(node = %fqn, domain = context.domain_id(), "node started");
    let participant = context.domain_participant();
    let args = args.clone();
    Ok((Shell { fqn, args, params, ros_node, participant, parameter_changes, wakeup }, managed))
}

pub(crate) fn dds_error(what: &str, e: impl std::fmt::Debug) -> RosError {
    RosError::Dds { what: what.into(), reason: format!("{e:?}") }
}
