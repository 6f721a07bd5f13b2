//! `action_msgs` and `unique_identifier_msgs`: the parts every ROS 2 action is made of (goal ids,
//! goal status, cancel requests).

use crate::builtin_interfaces::Time;
use serde::{Deserialize, Serialize};

/// `unique_identifier_msgs/msg/UUID`.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize,
)]
pub struct Uuid {
    pub uuid: [u8; 16],
}

impl Uuid {
    pub fn is_zero(&self) -> bool {
        self.uuid == [0; 16]
    }
}

/// `action_msgs/msg/GoalInfo`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct GoalInfo {
    pub goal_id: Uuid,
    pub stamp: Time,
}

/// `action_msgs/msg/GoalStatus`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct GoalStatus {
    pub goal_info: GoalInfo,
    pub status: i8,
}

impl GoalStatus {
    pub const STATUS_UNKNOWN: i8 = 0;
    pub const STATUS_ACCEPTED: i8 = 1;
    pub const STATUS_EXECUTING: i8 = 2;
    pub const STATUS_CANCELING: i8 = 3;
    pub const STATUS_SUCCEEDED: i8 = 4;
    pub const STATUS_CANCELED: i8 = 5;
    pub const STATUS_ABORTED: i8 = 6;
}

/// `action_msgs/msg/GoalStatusArray` (an action's `_action/status` topic).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GoalStatusArray {
    pub status_list: Vec<GoalStatus>,
}

/// `action_msgs/srv/CancelGoal_Request`: a zero id and a zero stamp cancel every goal; a zero id
/// with a stamp, every goal accepted at or before it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct CancelGoalRequest {
    pub goal_info: GoalInfo,
}

/// `action_msgs/srv/CancelGoal_Response`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CancelGoalResponse {
    pub return_code: i8,
    pub goals_canceling: Vec<GoalInfo>,
}

impl CancelGoalResponse {
    pub const ERROR_NONE: i8 = 0;
    pub const ERROR_REJECTED: i8 = 1;
    pub const ERROR_UNKNOWN_GOAL_ID: i8 = 2;
    pub const ERROR_GOAL_TERMINATED: i8 = 3;
}

crate::ros_message! {
    Uuid => "unique_identifier_msgs/msg/UUID",
    GoalInfo => "action_msgs/msg/GoalInfo",
    GoalStatus => "action_msgs/msg/GoalStatus",
    GoalStatusArray => "action_msgs/msg/GoalStatusArray",
    CancelGoalRequest => "action_msgs/srv/CancelGoal_Request",
    CancelGoalResponse => "action_msgs/srv/CancelGoal_Response",
}

crate::ros_service! {
    CancelGoal { CancelGoalRequest, CancelGoalResponse } => "action_msgs/srv/CancelGoal",
}
