//! The ROS 2 managed-node state machine (design article "Managed nodes", as rclcpp_lifecycle
//! behaves): the primary states unconfigured → inactive → active → finalized, the transitions
//! between them, and the two `TransitionEvent`s each transition publishes (into its transition
//! state, then out of it). What a transition does to the node is the live shell's
//! (`live::LiveNode`: configure loads the model, activate creates the subscriptions and
//! publishers); this type only says which transitions exist and where they lead.

use inn3d_msgs::lifecycle_msgs::{State, Transition, TransitionDescription, TransitionEvent};

/// A primary state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Primary {
    Unconfigured,
    Inactive,
    Active,
    Finalized,
}

/// What a transition does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    Configure,
    Cleanup,
    Activate,
    Deactivate,
    Shutdown,
}

/// How a transition's work ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    Success,
    /// The work was refused (e.g. a model that does not load): back to the start state.
    Failure,
}

/// A ChangeState request that names no transition available from the current state.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("transition {requested:?} is not available from {state} (available: {available})")]
pub struct Unavailable {
    pub requested: String,
    pub state: String,
    pub available: String,
}

fn state(id: u8, label: &str) -> State {
    State { id, label: label.into() }
}

fn transition(id: u8, label: &str) -> Transition {
    Transition { id, label: label.into() }
}

impl Primary {
    pub fn msg(self) -> State {
        match self {
            Primary::Unconfigured => state(State::PRIMARY_STATE_UNCONFIGURED, "unconfigured"),
            Primary::Inactive => state(State::PRIMARY_STATE_INACTIVE, "inactive"),
            Primary::Active => state(State::PRIMARY_STATE_ACTIVE, "active"),
            Primary::Finalized => state(State::PRIMARY_STATE_FINALIZED, "finalized"),
        }
    }

    /// Every transition out of this state: (its message, what it does, where success leads).
    fn transitions(self) -> Vec<(Transition, Step, Primary)> {
        use Primary::*;
        match self {
            Unconfigured => vec![
                (transition(Transition::TRANSITION_CONFIGURE, "configure"), Step::Configure, Inactive),
                (transition(Transition::TRANSITION_UNCONFIGURED_SHUTDOWN, "shutdown"), Step::Shutdown, Finalized),
            ],
            Inactive => vec![
                (transition(Transition::TRANSITION_CLEANUP, "cleanup"), Step::Cleanup, Unconfigured),
                (transition(Transition::TRANSITION_ACTIVATE, "activate"), Step::Activate, Active),
                (transition(Transition::TRANSITION_INACTIVE_SHUTDOWN, "shutdown"), Step::Shutdown, Finalized),
            ],
            Active => vec![
                (transition(Transition::TRANSITION_DEACTIVATE, "deactivate"), Step::Deactivate, Inactive),
                (transition(Transition::TRANSITION_ACTIVE_SHUTDOWN, "shutdown"), Step::Shutdown, Finalized),
            ],
            Finalized => vec![],
        }
    }
}

impl Step {
    /// The transition state the node is in while the step runs.
    fn transition_state(self) -> State {
        match self {
            Step::Configure => state(State::TRANSITION_STATE_CONFIGURING, "configuring"),
            Step::Cleanup => state(State::TRANSITION_STATE_CLEANINGUP, "cleaningup"),
            Step::Activate => state(State::TRANSITION_STATE_ACTIVATING, "activating"),
            Step::Deactivate => state(State::TRANSITION_STATE_DEACTIVATING, "deactivating"),
            Step::Shutdown => state(State::TRANSITION_STATE_SHUTTINGDOWN, "shuttingdown"),
        }
    }

    /// The transition out of the transition state.
    fn completion(self, outcome: Outcome) -> Transition {
        let (success, label) = match self {
            Step::Configure => (Transition::TRANSITION_ON_CONFIGURE_SUCCESS, "on_configure"),
            Step::Cleanup => (Transition::TRANSITION_ON_CLEANUP_SUCCESS, "on_cleanup"),
            Step::Activate => (Transition::TRANSITION_ON_ACTIVATE_SUCCESS, "on_activate"),
            Step::Deactivate => (Transition::TRANSITION_ON_DEACTIVATE_SUCCESS, "on_deactivate"),
            Step::Shutdown => (Transition::TRANSITION_ON_SHUTDOWN_SUCCESS, "on_shutdown"),
        };
        match outcome {
            Outcome::Success => transition(success, &format!("{label}_success")),
            Outcome::Failure => transition(success + 1, &format!("{label}_failure")),
        }
    }
}

/// Every state a managed node can be in, primary and transition states.
pub fn all_states() -> Vec<State> {
    let primary = [Primary::Unconfigured, Primary::Inactive, Primary::Active, Primary::Finalized].map(Primary::msg);
    let steps = [Step::Configure, Step::Cleanup, Step::Shutdown, Step::Activate, Step::Deactivate];
    let mut states = vec![state(State::PRIMARY_STATE_UNKNOWN, "unknown")];
    states.extend(primary);
    states.extend(steps.map(Step::transition_state));
    states.push(state(State::TRANSITION_STATE_ERRORPROCESSING, "errorprocessing"));
    states
}

/// A node's lifecycle state.
#[derive(Debug, Clone)]
pub struct Lifecycle {
    state: Primary,
}

impl Default for Lifecycle {
    fn default() -> Self {
        Lifecycle { state: Primary::Unconfigured }
    }
}

impl Lifecycle {
    pub fn state(&self) -> Primary {
        self.state
    }

    /// The transitions available now, as GetAvailableTransitions answers.
    pub fn available(&self) -> Vec<TransitionDescription> {
        self.state
            .transitions()
            .into_iter()
            .map(|(transition, _, goal)| TransitionDescription {
                transition,
                start_state: self.state.msg(),
                goal_state: goal.msg(),
            })
            .collect()
    }

    /// The step a ChangeState request asks for: by id, or by label when its id is 0 (as
    /// rclcpp_lifecycle accepts).
    pub fn request(&self, requested: &Transition) -> Result<(Transition, Step), Unavailable> {
        self.state
            .transitions()
            .into_iter()
            .find(|(t, _, _)| match requested.id {
                0 => t.label == requested.label,
                id => t.id == id,
            })
            .map(|(t, step, _)| (t, step))
            .ok_or_else(|| Unavailable {
                requested: if requested.id == 0 { requested.label.clone() } else { requested.id.to_string() },
                state: self.state.msg().label,
                available: self
                    .state
                    .transitions()
                    .iter()
                    .map(|(t, ..)| t.label.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// Ends a transition with `outcome`: the state moves to the step's goal on success and
    /// stays on failure. Returns the two events to publish, stamped `timestamp` (ns).
    pub fn finish(
        &mut self,
        started: Transition,
        step: Step,
        outcome: Outcome,
        timestamp: u64,
    ) -> [TransitionEvent; 2] {
        let start = self.state;
        let goal = self.state.transitions().into_iter().find(|(_, s, _)| *s == step).map_or(start, |(_, _, goal)| goal);
        let end = if outcome == Outcome::Success { goal } else { start };
        self.state = end;
        let middle = step.transition_state();
        [
            TransitionEvent { timestamp, transition: started, start_state: start.msg(), goal_state: middle.clone() },
            TransitionEvent {
                timestamp,
                transition: step.completion(outcome),
                start_state: middle,
                goal_state: end.msg(),
            },
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn by_label(label: &str) -> Transition {
        Transition { id: 0, label: label.into() }
    }

    #[test]
    fn the_managed_node_graph() {
        let mut l = Lifecycle::default();
        assert_eq!(l.state(), Primary::Unconfigured);
        assert!(l.request(&by_label("activate")).is_err(), "activate needs a configured node");
        let (t, step) = l.request(&Transition { id: Transition::TRANSITION_CONFIGURE, label: String::new() }).unwrap();
        assert_eq!(step, Step::Configure);
        let [into, out] = l.finish(t, step, Outcome::Success, 7);
        assert_eq!((into.start_state.id, into.goal_state.id), (1, State::TRANSITION_STATE_CONFIGURING));
        assert_eq!((out.transition.id, out.goal_state.id), (Transition::TRANSITION_ON_CONFIGURE_SUCCESS, 2));
        assert_eq!(l.state(), Primary::Inactive);
        let labels: Vec<String> = l.available().into_iter().map(|d| d.transition.label).collect();
        assert_eq!(labels, ["cleanup", "activate", "shutdown"]);
        let (t, step) = l.request(&by_label("activate")).unwrap();
        l.finish(t, step, Outcome::Success, 8);
        assert_eq!(l.state(), Primary::Active);
        // A failed deactivation stays where it was, and says so.
        let (t, step) = l.request(&by_label("deactivate")).unwrap();
        let [_, out] = l.finish(t, step, Outcome::Failure, 9);
        assert_eq!((out.transition.id, l.state()), (Transition::TRANSITION_ON_DEACTIVATE_FAILURE, Primary::Active));
        // Shutdown by label from any primary state; nothing leaves finalized.
        let (t, step) = l.request(&by_label("shutdown")).unwrap();
        assert_eq!(t.id, Transition::TRANSITION_ACTIVE_SHUTDOWN);
        l.finish(t, step, Outcome::Success, 10);
        assert_eq!(l.state(), Primary::Finalized);
        assert!(l.available().is_empty());
        let e = l.request(&by_label("configure")).unwrap_err().to_string();
        assert!(e.contains("finalized"), "{e}");
        assert_eq!(all_states().len(), 11);
    }
}
