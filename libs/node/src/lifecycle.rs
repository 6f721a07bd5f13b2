//! A managed (lifecycle) node's state machine and its services, as `ros2 lifecycle` uses them:
//! `~/change_state`, `~/get_state`, `~/get_available_states`, `~/get_available_transitions` and the
//! `~/transition_event` topic. For the plant (and a hardware driver) **active = armed**: only then
//! are commands applied; every other state applies the safe state.
//!
//! The services run on the service thread; `change_state` hands the request to the node loop (which
//! owns the actuator guard) and waits, bounded, for its verdict.

use limbact_msgs::lifecycle_msgs::*;
use limbact_ros::services::{ServiceDef, ServiceServer};
use limbact_ros::{NodeError, RosNode};
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::Duration;

pub const UNCONFIGURED: u8 = State::PRIMARY_STATE_UNCONFIGURED;
pub const INACTIVE: u8 = State::PRIMARY_STATE_INACTIVE;
pub const ACTIVE: u8 = State::PRIMARY_STATE_ACTIVE;
pub const FINALIZED: u8 = State::PRIMARY_STATE_FINALIZED;

pub fn state_label(id: u8) -> &'static str {
    match id {
        UNCONFIGURED => "unconfigured",
        INACTIVE => "inactive",
        ACTIVE => "active",
        FINALIZED => "finalized",
        _ => "unknown",
    }
}

pub fn state(id: u8) -> State {
    State {
        id,
        label: state_label(id).into(),
    }
}

/// (transition id, label, from, to) of the primary transitions.
pub const TRANSITIONS: &[(u8, &str, u8, u8)] = &[
    (
        Transition::TRANSITION_CONFIGURE,
        "configure",
        UNCONFIGURED,
        INACTIVE,
    ),
    (
        Transition::TRANSITION_CLEANUP,
        "cleanup",
        INACTIVE,
        UNCONFIGURED,
    ),
    (
        Transition::TRANSITION_ACTIVATE,
        "activate",
        INACTIVE,
        ACTIVE,
    ),
    (
        Transition::TRANSITION_DEACTIVATE,
        "deactivate",
        ACTIVE,
        INACTIVE,
    ),
    (
        Transition::TRANSITION_UNCONFIGURED_SHUTDOWN,
        "shutdown",
        UNCONFIGURED,
        FINALIZED,
    ),
    (
        Transition::TRANSITION_INACTIVE_SHUTDOWN,
        "shutdown",
        INACTIVE,
        FINALIZED,
    ),
    (
        Transition::TRANSITION_ACTIVE_SHUTDOWN,
        "shutdown",
        ACTIVE,
        FINALIZED,
    ),
];

/// The transition a request asks for from `current`: by id, or by label when the id is 0 (as
/// `ros2 lifecycle set NODE activate` may send).
pub fn resolve(current: u8, t: &Transition) -> Option<(u8, &'static str, u8)> {
    TRANSITIONS
        .iter()
        .find(|(id, label, from, _)| {
            *from == current
                && ((t.id != 0 && *id == t.id)
                    || (t.id == 0 && !t.label.is_empty() && *label == t.label))
        })
        .map(|(id, label, _, to)| (*id, *label, *to))
}

/// The `shutdown` transition from `current` (id, label, goal): `None` once finalized.
pub fn shutdown_from(current: u8) -> Option<(u8, &'static str, u8)> {
    TRANSITIONS
        .iter()
        .find(|(_, label, from, _)| *from == current && *label == "shutdown")
        .map(|(id, label, _, to)| (*id, *label, *to))
}

/// Why `~/change_state` refused a transition that does not exist from `current` (or at all), as
/// the node logs it on `/rosout`: `ChangeState`'s response has no text, so the log line is where a
/// caller (`ros2 lifecycle set`, an rclpy test) reads the reason, as with rcl's lifecycle.
pub fn refusal(current: u8, t: &Transition) -> String {
    let asked = match (t.id, t.label.is_empty()) {
        (0, true) => "an empty transition (id 0, no label)".to_string(),
        (0, false) => format!("transition '{}'", t.label),
        (id, true) => format!("transition id {id}"),
        (id, false) => format!("transition id {id} ('{}')", t.label),
    };
    let available: Vec<&str> = TRANSITIONS
        .iter()
        .filter(|(_, _, from, _)| *from == current)
        .map(|(_, label, _, _)| *label)
        .collect();
    format!(
        "change_state refused: no {asked} from the state '{}' (available: {})",
        state_label(current),
        if available.is_empty() {
            "none".to_string()
        } else {
            available.join(", ")
        }
    )
}

/// A change asked for through `~/change_state`, resolved against the current state.
pub struct ChangeRequest {
    pub transition_id: u8,
    pub label: &'static str,
    pub goal: u8,
    reply: mpsc::Sender<bool>,
}

impl ChangeRequest {
    /// The node loop's verdict: `true` when the node is now in `goal`.
    pub fn done(self, success: bool) {
        let _ = self.reply.send(success);
    }
}

/// The node's current primary state, shared with the service thread.
#[derive(Clone)]
pub struct SharedState(Arc<AtomicU8>);

impl SharedState {
    pub fn get(&self) -> u8 {
        self.0.load(Ordering::SeqCst)
    }
    pub fn set(&self, id: u8) {
        self.0.store(id, Ordering::SeqCst)
    }
}

/// Starts the four services; returns them, the shared state (starting `unconfigured`) and the
/// channel of change requests for the node loop.
pub fn serve(
    node: &mut RosNode,
) -> Result<(ServiceServer, SharedState, mpsc::Receiver<ChangeRequest>), NodeError> {
    let shared = SharedState(Arc::new(AtomicU8::new(UNCONFIGURED)));
    let (tx, rx) = mpsc::channel::<ChangeRequest>();
    let tx = Mutex::new(tx);
    let logger = node.logger().clone();
    let name = |leaf: &str| node.resolve(&format!("~/{leaf}"));
    let s = shared.clone();
    let change = ServiceDef::new(name("change_state")?, move |req: &ChangeStateRequest| {
        let current = s.get();
        let Some((transition_id, label, goal)) = resolve(current, &req.transition) else {
            logger.warn(&refusal(current, &req.transition));
            return ChangeStateResponse { success: false };
        };
        let (reply, answer) = mpsc::channel();
        let sent = tx
            .lock()
            .map(|t| {
                t.send(ChangeRequest {
                    transition_id,
                    label,
                    goal,
                    reply,
                })
                .is_ok()
            })
            .unwrap_or(false);
        ChangeStateResponse {
            success: sent && answer.recv_timeout(Duration::from_secs(2)).unwrap_or(false),
        }
    });
    let s = shared.clone();
    let get = ServiceDef::new(name("get_state")?, move |_: &GetStateRequest| {
        GetStateResponse {
            current_state: state(s.get()),
        }
    });
    let states = ServiceDef::new(
        name("get_available_states")?,
        |_: &GetAvailableStatesRequest| GetAvailableStatesResponse {
            available_states: [UNCONFIGURED, INACTIVE, ACTIVE, FINALIZED]
                .into_iter()
                .map(state)
                .collect(),
        },
    );
    let s = shared.clone();
    let transitions = ServiceDef::new(
        name("get_available_transitions")?,
        move |_: &GetAvailableTransitionsRequest| GetAvailableTransitionsResponse {
            available_transitions: TRANSITIONS
                .iter()
                .filter(|(_, _, from, _)| *from == s.get())
                .map(|(id, label, from, to)| TransitionDescription {
                    transition: Transition {
                        id: *id,
                        label: (*label).into(),
                    },
                    start_state: state(*from),
                    goal_state: state(*to),
                })
                .collect(),
        },
    );
    let server = node.serve(vec![change, get, states, transitions])?;
    Ok((server, shared, rx))
}

/// The `~/transition_event` message of a transition taken at `timestamp_ns`.
pub fn event(
    timestamp_ns: u64,
    transition_id: u8,
    label: &str,
    from: u8,
    to: u8,
) -> TransitionEvent {
    TransitionEvent {
        timestamp: timestamp_ns,
        transition: Transition {
            id: transition_id,
            label: label.into(),
        },
        start_state: state(from),
        goal_state: state(to),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refusal_names_the_transition_asked_for_the_state_and_what_is_available() {
        let by_label = Transition {
            id: 0,
            label: "no_such_transition".into(),
        };
        assert_eq!(
            refusal(INACTIVE, &by_label),
            "change_state refused: no transition 'no_such_transition' from the state 'inactive' \
             (available: cleanup, activate, shutdown)"
        );
        let by_id = Transition {
            id: 77,
            label: String::new(),
        };
        assert!(refusal(ACTIVE, &by_id).contains("no transition id 77 from the state 'active'"));
        assert!(refusal(FINALIZED, &by_id).ends_with("(available: none)"));
    }

    #[test]
    fn transitions_resolve_by_id_or_label_from_the_current_state_only() {
        let by_label = Transition {
            id: 0,
            label: "activate".into(),
        };
        assert_eq!(
            resolve(INACTIVE, &by_label),
            Some((Transition::TRANSITION_ACTIVATE, "activate", ACTIVE))
        );
        assert_eq!(resolve(UNCONFIGURED, &by_label), None);
        let by_id = Transition {
            id: Transition::TRANSITION_DEACTIVATE,
            label: String::new(),
        };
        assert_eq!(
            resolve(ACTIVE, &by_id),
            Some((Transition::TRANSITION_DEACTIVATE, "deactivate", INACTIVE))
        );
        let shutdown = Transition {
            id: 0,
            label: "shutdown".into(),
        };
        assert_eq!(resolve(ACTIVE, &shutdown).map(|t| t.2), Some(FINALIZED));
        assert_eq!(
            shutdown_from(INACTIVE),
            Some((
                Transition::TRANSITION_INACTIVE_SHUTDOWN,
                "shutdown",
                FINALIZED
            ))
        );
        assert_eq!(shutdown_from(FINALIZED), None);
    }
}
