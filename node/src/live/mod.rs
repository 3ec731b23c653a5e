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
use inn3d_msgs::lifecycle_msgs::Transition;
use ros2_client::dds::Node;

pub use inputs::Inputs;
pub use publishers::Publishers;
pub use wakeup::Wakeup;

use crate::config::{self, ConfigError, NodeConfig};
use crate::lifecycle::{Lifecycle, Outcome, Primary, Step};
use crate::node::{Inn3dNode, Params};
use crate::pipeline::Pipeline;
use crate::resolve_model_dir;
use crate::ros::{self, RosError};
use crate::shm::ShmError;
use lifecycle::LifecycleServices;

pub const NODE_NAME: &str = "inn3d_node";

/// How long an inactive or unconfigured node sleeps when nothing wakes it (its services do).
const IDLE_WAIT: Duration = Duration::from_secs(1);
/// How long a finalized node stays before its process ends: reliable delivery of the shutdown's
/// response and transition events needs the writers alive for a heartbeat round or two.
const FINAL_LINGER: Duration = Duration::from_millis(500);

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
    fqn: String,
    args: RosArgs,
    /// The parameters while no model is loaded (the core holds them from configure on).
    params: Params,
    ros_node: Node,
    lifecycle: Lifecycle,
    services: LifecycleServices,
    parameter_changes: Receiver<(String, ParamValue)>,
    wakeup: Wakeup,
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
        let context = ros::context_from_env()?;
        let mut wakeup = Wakeup::new().map_err(StartError::Wakeup)?;
        let (options, parameter_changes) = params::declare(&params, config::check_update, wakeup.waker());
        let mut ros_node = context.new_node(ros::node_name(&fqn)?, options).map_err(|e| dds_error("node", e))?;
        let services = LifecycleServices::new(&mut ros_node, &fqn, &mut wakeup)?;
        let spinner = ros_node.spinner().map_err(|e| dds_error("the node's spinner", e))?;
        smol::spawn(spinner.spin()).detach();
        tracing::info!(node = %fqn, domain = context.domain_id(), autostart = config.autostart, "node started");
        let mut node = LiveNode {
            fqn,
            args: args.clone(),
            params,
            ros_node,
            lifecycle: Lifecycle::default(),
            services,
            parameter_changes,
            wakeup,
            core: None,
            io: None,
        };
        if config.autostart {
            for id in [Transition::TRANSITION_CONFIGURE, Transition::TRANSITION_ACTIVATE] {
                node.transition(&Transition { id, label: String::new() })?;
            }
        }
        Ok(node)
    }

    /// Serves until the node is shut down: parameter changes, lifecycle requests, then (while
    /// active) inputs, the newest ready frame and diagnostics when due; between passes with
    /// nothing to do it waits for an input, a request or a parameter change.
    pub fn spin(mut self) {
        while self.lifecycle.state() != Primary::Finalized {
            if !self.pass() {
                let timeout = match (&self.core, &self.io) {
                    (Some(core), Some(_)) => core.until_diagnostics(),
                    _ => IDLE_WAIT,
                };
                self.wakeup.idle(timeout);
            }
        }
        tracing::info!(node = %self.fqn, "finalized");
        std::thread::sleep(FINAL_LINGER);
    }

    /// One pass of the loop; true when anything arrived.
    fn pass(&mut self) -> bool {
        for (name, value) in self.parameter_changes.try_iter() {
            match &mut self.core {
                Some(core) => core.set_parameter(name, value),
                None => {
                    config::apply_update(&mut self.params, name, value, config::check_update);
                }
            }
        }
        let requests = self.services.poll(&self.lifecycle);
        let mut busy = !requests.is_empty();
        for (id, transition) in requests {
            let succeeded = match self.transition(&transition) {
                Ok(()) => true,
                Err(e) => {
                    tracing::warn!(error = %inn3d_model::error::Chain(&e), "lifecycle transition failed");
                    false
                }
            };
            self.services.answer(id, succeeded);
        }
        let (Some(core), Some((inputs, publishers))) = (&mut self.core, &mut self.io) else { return busy };
        busy |= inputs.poll(core);
        if let Some(frame) = core.take_frame() {
            core.on_frame(frame, &mut publishers.sink(&self.ros_node));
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

    /// Carries out a ChangeState request: refused when the state has no such transition,
    /// otherwise the step's work, then its two transition events.
    fn transition(&mut self, requested: &Transition) -> Result<(), StartError> {
        let (transition, step) = self.lifecycle.request(requested)?;
        let result = self.step(step);
        let outcome = if result.is_ok() { Outcome::Success } else { Outcome::Failure };
        let stamp = ros::now().as_nanos().max(0) as u64;
        self.services.publish(self.lifecycle.finish(transition, step, outcome, stamp));
        tracing::info!(node = %self.fqn, state = self.lifecycle.state().msg().label, "lifecycle");
        result
    }

    fn step(&mut self, step: Step) -> Result<(), StartError> {
        match step {
            Step::Configure => {
                let config = NodeConfig::from_params(&self.params)?;
                let dir = resolve_model_dir(config.model_dir.as_deref());
                let pipeline =
                    Pipeline::new(&dir, config).map_err(|source| StartError::Model { dir: dir.clone(), source })?;
                tracing::info!(model = %dir.display(), category = pipeline.category(), backend = pipeline.predictor.backend(), estimator = pipeline.predictor.estimator_graph(), "model loaded");
                self.core = Some(Inn3dNode::new(&self.fqn, self.params.clone(), pipeline));
            }
            Step::Activate => {
                let Some(core) = &self.core else { return Ok(()) };
                let mut inputs = Inputs::new(&mut self.ros_node, &self.args, core.config(), NODE_NAME)?;
                inputs.watch(&mut self.wakeup).map_err(StartError::Wakeup)?;
                let publishers = Publishers::new(&mut self.ros_node, &self.args, core.config(), NODE_NAME)?;
                self.io = Some((inputs, publishers));
            }
            Step::Deactivate => self.io = None,
            Step::Cleanup | Step::Shutdown => {
                self.io = None;
                if let Some(core) = self.core.take() {
                    self.params = core.params().clone();
                }
            }
        }
        Ok(())
    }
}

pub(crate) fn dds_error(what: &str, e: impl std::fmt::Debug) -> RosError {
    RosError::Dds { what: what.into(), reason: format!("{e:?}") }
}
