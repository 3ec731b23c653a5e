//! A managed node's lifecycle services over ROS 2: `~/change_state`, `~/get_state`,
//! `~/get_available_states`, `~/get_available_transitions` (lifecycle_msgs, as `ros2 lifecycle`
//! calls them) and the `~/transition_event` topic. ros2-client's Enhanced service mapping, as its
//! parameter services use (rmw_fastrtps' and rmw_connextdds'). The state machine is
//! `crate::lifecycle`; what a transition does is `LiveNode`'s.

use inn3d_msgs::lifecycle_msgs::{
    ChangeStateRequest, ChangeStateResponse, EmptyRequest, GetAvailableStatesResponse, GetAvailableTransitionsResponse,
    GetStateResponse, Transition, TransitionEvent,
};
use ros2_client::dds::{Node, Publisher, Server};
use ros2_client::{Message, Name, QosProfile, RmwRequestId, ServiceTypeName};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::{StartError, Wakeup, dds_error};

/// How long a finalized node stays before its process ends: reliable delivery of the shutdown's
/// response and transition events needs the writers alive for a heartbeat round or two.
const FINAL_LINGER: std::time::Duration = std::time::Duration::from_millis(500);
use crate::lifecycle::{Lifecycle, Outcome, Primary, Step, all_states};
use crate::ros::{self, ServiceWire};

/// A request or response of ours as ros2-client's `Message` (the orphan rule keeps the impl off
/// the msgs crate's types): the same CDR.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Wire<T>(pub T);

impl<T: Serialize + DeserializeOwned> Message for Wire<T> {}

type ServerOf<Req, Resp> = Server<Wire<Req>, Wire<Resp>>;

struct LifecycleServices {
    change_state: ServerOf<ChangeStateRequest, ChangeStateResponse>,
    get_state: ServerOf<EmptyRequest, GetStateResponse>,
    get_available_states: ServerOf<EmptyRequest, GetAvailableStatesResponse>,
    get_available_transitions: ServerOf<EmptyRequest, GetAvailableTransitionsResponse>,
    events: Publisher<TransitionEvent>,
}

fn server<Req, Resp>(
    node: &mut Node,
    fqn: &str,
    (name, srv): (&str, &str),
    wire: ServiceWire,
) -> Result<ServerOf<Req, Resp>, StartError>
where
    Req: Serialize + DeserializeOwned + Clone + 'static,
    Resp: Serialize + DeserializeOwned + 'static,
{
    let service = Name::new(fqn, name).map_err(|e| dds_error(&format!("service name {fqn}/{name}"), e))?;
    let qos = QosProfile::publisher_default();
    node.create_server::<Wire<Req>, Wire<Resp>>(
        wire.mapping(),
        &service,
        &ServiceTypeName::new("lifecycle_msgs", srv),
        qos.clone(),
        qos,
    )
    .map_err(|e| dds_error(&format!("service {fqn}/{name}"), e).into())
}

impl LifecycleServices {
    /// The services of the node named `fqn` (fully qualified), each waking `wakeup` on a request.
    pub fn new(
        node: &mut Node,
        fqn: &str,
        wire: ServiceWire,
        wakeup: &mut Wakeup,
    ) -> Result<LifecycleServices, StartError> {
        let mut services = LifecycleServices {
            change_state: server(node, fqn, ("change_state", "ChangeState"), wire)?,
            get_state: server(node, fqn, ("get_state", "GetState"), wire)?,
            get_available_states: server(node, fqn, ("get_available_states", "GetAvailableStates"), wire)?,
            get_available_transitions: server(
                node,
                fqn,
                ("get_available_transitions", "GetAvailableTransitions"),
                wire,
            )?,
            events: ros::publisher(node, &format!("{fqn}/transition_event"), ros::output_qos(10))?,
        };
        let watch = |e| StartError::Wakeup(e);
        wakeup.watch(&mut services.change_state).map_err(watch)?;
        wakeup.watch(&mut services.get_state).map_err(watch)?;
        wakeup.watch(&mut services.get_available_states).map_err(watch)?;
        wakeup.watch(&mut services.get_available_transitions).map_err(watch)?;
        Ok(services)
    }

    /// Answers every waiting query from `lifecycle`, and returns the waiting ChangeState
    /// requests for the caller to carry out and answer ([`Self::answer`]). A request that does
    /// not decode is logged and dropped (ros2-client's reader skips it).
    pub fn poll(&self, lifecycle: &Lifecycle) -> Vec<(RmwRequestId, Transition)> {
        while let Ok(Some((id, _))) = self.get_state.receive_request() {
            let response = GetStateResponse { current_state: lifecycle.state().msg() };
            self.respond(&self.get_state, id, response);
        }
        while let Ok(Some((id, _))) = self.get_available_states.receive_request() {
            let response = GetAvailableStatesResponse { available_states: all_states() };
            self.respond(&self.get_available_states, id, response);
        }
        while let Ok(Some((id, _))) = self.get_available_transitions.receive_request() {
            let response = GetAvailableTransitionsResponse { available_transitions: lifecycle.available() };
            self.respond(&self.get_available_transitions, id, response);
        }
        let mut changes = Vec::new();
        while let Ok(Some((id, Wire(request)))) = self.change_state.receive_request() {
            changes.push((id, request.transition));
        }
        changes
    }

    /// Answers a ChangeState request.
    pub fn answer(&self, id: RmwRequestId, success: bool) {
        self.respond(&self.change_state, id, ChangeStateResponse { success });
    }

    /// Publishes a transition's events on `~/transition_event`.
    pub fn publish(&self, events: [TransitionEvent; 2]) {
        for event in events {
            if let Err(e) = self.events.publish(event) {
                tracing::warn!(error = ?e, "transition_event not published");
            }
        }
    }

    fn respond<Req: Message + 'static, Resp: Serialize + DeserializeOwned + 'static>(
        &self,
        server: &Server<Req, Wire<Resp>>,
        id: RmwRequestId,
        response: Resp,
    ) {
        if let Err(e) = server.send_response(id, Wire(response)) {
            tracing::warn!(error = ?e, "lifecycle service response not sent");
        }
    }
}

/// A managed node's loop apart from its lifecycle (`LiveNode`, `LiveDetector`): what each step
/// of the lifecycle does, and one pass over its parameters and inputs.
pub trait Steps {
    fn step(&mut self, step: Step) -> Result<(), StartError>;
    /// Takes in parameter changes; true when any arrived.
    fn parameters(&mut self) -> bool;
    /// While active, one pass over the inputs (and diagnostics when due); true when any input
    /// arrived.
    fn serve(&mut self) -> bool;
    /// Waits for the next input, request or parameter change (while active, at most until
    /// diagnostics are due).
    fn idle(&mut self);
}

/// A managed node's lifecycle on the wire: the state machine and its services.
pub struct Managed {
    fqn: String,
    lifecycle: Lifecycle,
    services: LifecycleServices,
}

impl Managed {
    /// Unconfigured, with the services of the node `fqn` laid out as `wire` (each waking
    /// `wakeup` on a request).
    pub fn new(node: &mut Node, fqn: &str, wire: ServiceWire, wakeup: &mut Wakeup) -> Result<Managed, StartError> {
        let services = LifecycleServices::new(node, fqn, wire, wakeup)?;
        Ok(Managed { fqn: fqn.into(), lifecycle: Lifecycle::default(), services })
    }

    pub fn state(&self) -> Primary {
        self.lifecycle.state()
    }

    /// Configures and activates `node`, as `autostart` asks; a failure is an error here.
    pub fn autostart(&mut self, node: &mut impl Steps) -> Result<(), StartError> {
        for id in [Transition::TRANSITION_CONFIGURE, Transition::TRANSITION_ACTIVATE] {
            self.transition(node, &Transition { id, label: String::new() })?;
        }
        Ok(())
    }

    /// Carries out `requested` on `node`: refused when the state has no such transition,
    /// otherwise the step's work, then its two transition events.
    pub fn transition(&mut self, node: &mut impl Steps, requested: &Transition) -> Result<(), StartError> {
        let (transition, step) = self.lifecycle.request(requested)?;
        let result = node.step(step);
        let outcome = if result.is_ok() { Outcome::Success } else { Outcome::Failure };
        let stamp = ros::now().as_nanos().max(0) as u64;
        self.services.publish(self.lifecycle.finish(transition, step, outcome, stamp));
        tracing::info!(node = %self.fqn, state = self.lifecycle.state().msg().label, "lifecycle");
        result
    }

    /// Serves `node` until it is shut down: parameter changes, lifecycle requests, then its
    /// inputs; between passes with nothing to do it waits. Then it lingers a moment, so that
    /// reliable delivery of the shutdown's response and events completes before the process ends.
    pub fn spin(&mut self, node: &mut impl Steps) {
        while self.state() != Primary::Finalized {
            let busy = node.parameters() | self.serve(node) | node.serve();
            if !busy {
                node.idle();
            }
        }
        tracing::info!(node = %self.fqn, "finalized");
        std::thread::sleep(FINAL_LINGER);
    }

    /// Answers the waiting queries and carries out the waiting ChangeState requests on `node`;
    /// true when any request arrived.
    pub fn serve(&mut self, node: &mut impl Steps) -> bool {
        let requests = self.services.poll(&self.lifecycle);
        let busy = !requests.is_empty();
        for (id, transition) in requests {
            let succeeded = match self.transition(node, &transition) {
                Ok(()) => true,
                Err(e) => {
                    tracing::warn!(error = %inn3d_model::error::Chain(&e), "lifecycle transition failed");
                    false
                }
            };
            self.services.answer(id, succeeded);
        }
        busy
    }
}
