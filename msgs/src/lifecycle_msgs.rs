//! `lifecycle_msgs`: states, transitions and the services of a managed (lifecycle) node.

use serde::{Deserialize, Serialize};

/// `lifecycle_msgs/msg/State`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct State {
    pub id: u8,
    pub label: String,
}

impl State {
    pub const PRIMARY_STATE_UNKNOWN: u8 = 0;
    pub const PRIMARY_STATE_UNCONFIGURED: u8 = 1;
    pub const PRIMARY_STATE_INACTIVE: u8 = 2;
    pub const PRIMARY_STATE_ACTIVE: u8 = 3;
    pub const PRIMARY_STATE_FINALIZED: u8 = 4;
    pub const TRANSITION_STATE_CONFIGURING: u8 = 10;
    pub const TRANSITION_STATE_CLEANINGUP: u8 = 11;
    pub const TRANSITION_STATE_SHUTTINGDOWN: u8 = 12;
    pub const TRANSITION_STATE_ACTIVATING: u8 = 13;
    pub const TRANSITION_STATE_DEACTIVATING: u8 = 14;
    pub const TRANSITION_STATE_ERRORPROCESSING: u8 = 15;
}

/// `lifecycle_msgs/msg/Transition`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    pub id: u8,
    pub label: String,
}

impl Transition {
    pub const TRANSITION_CREATE: u8 = 0;
    pub const TRANSITION_CONFIGURE: u8 = 1;
    pub const TRANSITION_CLEANUP: u8 = 2;
    pub const TRANSITION_ACTIVATE: u8 = 3;
    pub const TRANSITION_DEACTIVATE: u8 = 4;
    pub const TRANSITION_UNCONFIGURED_SHUTDOWN: u8 = 5;
    pub const TRANSITION_INACTIVE_SHUTDOWN: u8 = 6;
    pub const TRANSITION_ACTIVE_SHUTDOWN: u8 = 7;
    pub const TRANSITION_DESTROY: u8 = 8;
}

/// `lifecycle_msgs/msg/TransitionDescription`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TransitionDescription {
    pub transition: Transition,
    pub start_state: State,
    pub goal_state: State,
}

/// `lifecycle_msgs/msg/TransitionEvent` (`timestamp` in ns).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TransitionEvent {
    pub timestamp: u64,
    pub transition: Transition,
    pub start_state: State,
    pub goal_state: State,
}

/// `lifecycle_msgs/srv/ChangeState_Request`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ChangeStateRequest {
    pub transition: Transition,
}
/// `lifecycle_msgs/srv/ChangeState_Response`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ChangeStateResponse {
    pub success: bool,
}

/// `lifecycle_msgs/srv/GetState_Request` (empty: one placeholder byte).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GetStateRequest {
    pub structure_needs_at_least_one_member: u8,
}
/// `lifecycle_msgs/srv/GetState_Response`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GetStateResponse {
    pub current_state: State,
}

/// `lifecycle_msgs/srv/GetAvailableStates_Request`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GetAvailableStatesRequest {
    pub structure_needs_at_least_one_member: u8,
}
/// `lifecycle_msgs/srv/GetAvailableStates_Response`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GetAvailableStatesResponse {
    pub available_states: Vec<State>,
}

/// `lifecycle_msgs/srv/GetAvailableTransitions_Request`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GetAvailableTransitionsRequest {
    pub structure_needs_at_least_one_member: u8,
}
/// `lifecycle_msgs/srv/GetAvailableTransitions_Response`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GetAvailableTransitionsResponse {
    pub available_transitions: Vec<TransitionDescription>,
}

crate::ros_message! {
    State => "lifecycle_msgs/msg/State",
    Transition => "lifecycle_msgs/msg/Transition",
    TransitionDescription => "lifecycle_msgs/msg/TransitionDescription",
    TransitionEvent => "lifecycle_msgs/msg/TransitionEvent",
    ChangeStateRequest => "lifecycle_msgs/srv/ChangeState_Request",
    ChangeStateResponse => "lifecycle_msgs/srv/ChangeState_Response",
    GetStateRequest => "lifecycle_msgs/srv/GetState_Request",
    GetStateResponse => "lifecycle_msgs/srv/GetState_Response",
    GetAvailableStatesRequest => "lifecycle_msgs/srv/GetAvailableStates_Request",
    GetAvailableStatesResponse => "lifecycle_msgs/srv/GetAvailableStates_Response",
    GetAvailableTransitionsRequest => "lifecycle_msgs/srv/GetAvailableTransitions_Request",
    GetAvailableTransitionsResponse => "lifecycle_msgs/srv/GetAvailableTransitions_Response",
}

crate::ros_service! {
    ChangeState { ChangeStateRequest, ChangeStateResponse } => "lifecycle_msgs/srv/ChangeState",
    GetState { GetStateRequest, GetStateResponse } => "lifecycle_msgs/srv/GetState",
    GetAvailableStates { GetAvailableStatesRequest, GetAvailableStatesResponse } => "lifecycle_msgs/srv/GetAvailableStates",
    GetAvailableTransitions { GetAvailableTransitionsRequest, GetAvailableTransitionsResponse } => "lifecycle_msgs/srv/GetAvailableTransitions",
}
