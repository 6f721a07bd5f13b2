//! `control_msgs` (ROS 2 Jazzy, control_msgs 5.x): what a joint trajectory controller speaks.
//! Field for field as the Jazzy definitions, a copy of which is kept in
//! `tests/python/interfaces/control_msgs/` to generate them with rosidl for the byte tests
//! (control_msgs is not on the Python package index).

use crate::action_msgs::Uuid;
use crate::builtin_interfaces::{Duration, Time};
use crate::std_msgs::Header;
use crate::trajectory_msgs::{
    JointTrajectory, JointTrajectoryPoint, MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint,
};
use serde::{Deserialize, Serialize};

/// `control_msgs/msg/JointTolerance`: 0 = the controller's default, −1 = no check, > 0 the bound
/// (rad, rad/s, rad/s²).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTolerance {
    pub name: String,
    pub position: f64,
    pub velocity: f64,
    pub acceleration: f64,
}

/// `control_msgs/msg/JointComponentTolerance` (for multi-DOF joints; limbact refuses none but
/// uses none).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointComponentTolerance {
    pub joint_name: String,
    pub component: u16,
    pub position: f64,
    pub velocity: f64,
    pub acceleration: f64,
}

/// `control_msgs/msg/JointTrajectoryControllerState`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectoryControllerState {
    pub header: Header,
    pub joint_names: Vec<String>,
    pub reference: JointTrajectoryPoint,
    pub feedback: JointTrajectoryPoint,
    pub error: JointTrajectoryPoint,
    pub output: JointTrajectoryPoint,
    pub multi_dof_joint_names: Vec<String>,
    pub multi_dof_reference: MultiDOFJointTrajectoryPoint,
    pub multi_dof_feedback: MultiDOFJointTrajectoryPoint,
    pub multi_dof_error: MultiDOFJointTrajectoryPoint,
    pub multi_dof_output: MultiDOFJointTrajectoryPoint,
}

/// `control_msgs/action/FollowJointTrajectory_Goal`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectoryGoal {
    pub trajectory: JointTrajectory,
    pub multi_dof_trajectory: MultiDOFJointTrajectory,
    pub path_tolerance: Vec<JointTolerance>,
    pub component_path_tolerance: Vec<JointComponentTolerance>,
    pub goal_tolerance: Vec<JointTolerance>,
    pub component_goal_tolerance: Vec<JointComponentTolerance>,
    pub goal_time_tolerance: Duration,
}

/// `control_msgs/action/FollowJointTrajectory_Result`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectoryResult {
    pub error_code: i32,
    pub error_string: String,
}

impl FollowJointTrajectoryResult {
    pub const SUCCESSFUL: i32 = 0;
    pub const INVALID_GOAL: i32 = -1;
    pub const INVALID_JOINTS: i32 = -2;
    pub const OLD_HEADER_TIMESTAMP: i32 = -3;
    pub const PATH_TOLERANCE_VIOLATED: i32 = -4;
    pub const GOAL_TOLERANCE_VIOLATED: i32 = -5;
}

/// `control_msgs/action/FollowJointTrajectory_Feedback`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectoryFeedback {
    pub header: Header,
    pub joint_names: Vec<String>,
    pub desired: JointTrajectoryPoint,
    pub actual: JointTrajectoryPoint,
    pub error: JointTrajectoryPoint,
    pub multi_dof_joint_names: Vec<String>,
    pub multi_dof_desired: MultiDOFJointTrajectoryPoint,
    pub multi_dof_actual: MultiDOFJointTrajectoryPoint,
    pub multi_dof_error: MultiDOFJointTrajectoryPoint,
}

/// `control_msgs/srv/QueryTrajectoryState_Request`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct QueryTrajectoryStateRequest {
    pub time: Time,
}

/// `control_msgs/srv/QueryTrajectoryState_Response`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct QueryTrajectoryStateResponse {
    pub success: bool,
    pub message: String,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub acceleration: Vec<f64>,
}

crate::ros_message! {
    JointTolerance => "control_msgs/msg/JointTolerance",
    JointComponentTolerance => "control_msgs/msg/JointComponentTolerance",
    JointTrajectoryControllerState => "control_msgs/msg/JointTrajectoryControllerState",
    FollowJointTrajectoryGoal => "control_msgs/action/FollowJointTrajectory_Goal",
    FollowJointTrajectoryResult => "control_msgs/action/FollowJointTrajectory_Result",
    FollowJointTrajectoryFeedback => "control_msgs/action/FollowJointTrajectory_Feedback",
    QueryTrajectoryStateRequest => "control_msgs/srv/QueryTrajectoryState_Request",
    QueryTrajectoryStateResponse => "control_msgs/srv/QueryTrajectoryState_Response",
}

crate::ros_service! {
    QueryTrajectoryState { QueryTrajectoryStateRequest, QueryTrajectoryStateResponse } => "control_msgs/srv/QueryTrajectoryState",
}

/// `control_msgs/action/FollowJointTrajectory_SendGoal_Request` (the action's `send_goal`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectorySendGoalRequest {
    pub goal_id: Uuid,
    pub goal: FollowJointTrajectoryGoal,
}

/// `control_msgs/action/FollowJointTrajectory_SendGoal_Response`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectorySendGoalResponse {
    pub accepted: bool,
    pub stamp: Time,
}

/// `control_msgs/action/FollowJointTrajectory_GetResult_Request`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectoryGetResultRequest {
    pub goal_id: Uuid,
}

/// `control_msgs/action/FollowJointTrajectory_GetResult_Response` (`status`: a
/// [`crate::action_msgs::GoalStatus`] code).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectoryGetResultResponse {
    pub status: i8,
    pub result: FollowJointTrajectoryResult,
}

/// `control_msgs/action/FollowJointTrajectory_FeedbackMessage` (the action's `feedback` topic).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectoryFeedbackMessage {
    pub goal_id: Uuid,
    pub feedback: FollowJointTrajectoryFeedback,
}

crate::ros_message! {
    FollowJointTrajectorySendGoalRequest => "control_msgs/action/FollowJointTrajectory_SendGoal_Request",
    FollowJointTrajectorySendGoalResponse => "control_msgs/action/FollowJointTrajectory_SendGoal_Response",
    FollowJointTrajectoryGetResultRequest => "control_msgs/action/FollowJointTrajectory_GetResult_Request",
    FollowJointTrajectoryGetResultResponse => "control_msgs/action/FollowJointTrajectory_GetResult_Response",
    FollowJointTrajectoryFeedbackMessage => "control_msgs/action/FollowJointTrajectory_FeedbackMessage",
}
