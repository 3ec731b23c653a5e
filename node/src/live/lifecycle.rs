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
use ros2_client::{Message, Name, QosProfile, RmwRequestId, ServiceMapping, ServiceTypeName};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::{StartError, Wakeup, dds_error};
use crate::lifecycle::{Lifecycle, all_states};
use crate::ros;

/// A request or response of ours as ros2-client's `Message` (the orphan rule keeps the impl off
/// the msgs crate's types): the same CDR.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Wire<T>(pub T);

impl<T: Serialize + DeserializeOwned> Message for Wire<T> {}

type ServerOf<Req, Resp> = Server<Wire<Req>, Wire<Resp>>;

pub struct LifecycleServices {
    change_state: ServerOf<ChangeStateRequest, ChangeStateResponse>,
    get_state: ServerOf<EmptyRequest, GetStateResponse>,
    get_available_states: ServerOf<EmptyRequest, GetAvailableStatesResponse>,
    get_available_transitions: ServerOf<EmptyRequest, GetAvailableTransitionsResponse>,
    events: Publisher<TransitionEvent>,
}

fn server<Req, Resp>(node: &mut Node, fqn: &str, name: &str, srv: &str) -> Result<ServerOf<Req, Resp>, StartError>
where
    Req: Serialize + DeserializeOwned + Clone + 'static,
    Resp: Serialize + DeserializeOwned + 'static,
{
    let service = Name::new(fqn, name).map_err(|e| dds_error(&format!("service name {fqn}/{name}"), e))?;
    let qos = QosProfile::publisher_default();
    node.create_server::<Wire<Req>, Wire<Resp>>(
        ServiceMapping::Enhanced,
        &service,
        &ServiceTypeName::new("lifecycle_msgs", srv),
        qos.clone(),
        qos,
    )
    .map_err(|e| dds_error(&format!("service {fqn}/{name}"), e).into())
}

impl LifecycleServices {
    /// The services of the node named `fqn` (fully qualified), each waking `wakeup` on a request.
    pub fn new(node: &mut Node, fqn: &str, wakeup: &mut Wakeup) -> Result<LifecycleServices, StartError> {
        let mut services = LifecycleServices {
            change_state: server(node, fqn, "change_state", "ChangeState")?,
            get_state: server(node, fqn, "get_state", "GetState")?,
            get_available_states: server(node, fqn, "get_available_states", "GetAvailableStates")?,
            get_available_transitions: server(node, fqn, "get_available_transitions", "GetAvailableTransitions")?,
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
