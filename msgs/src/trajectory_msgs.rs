//! `trajectory_msgs`: joint trajectories (what `control_msgs/action/FollowJointTrajectory` and a
//! joint trajectory controller's `~/joint_trajectory` topic carry).

use crate::builtin_interfaces::Duration;
use crate::geometry_msgs::{Transform, Twist};
use crate::std_msgs::Header;
use serde::{Deserialize, Serialize};

/// `trajectory_msgs/msg/JointTrajectoryPoint`: one waypoint, each array empty or one value per
/// joint (rad, rad/s, rad/s², N·m for a revolute joint), reached `time_from_start` after the
/// trajectory's start (`header.stamp`, or "now" when it is zero).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectoryPoint {
    pub positions: Vec<f64>,
    pub velocities: Vec<f64>,
    pub accelerations: Vec<f64>,
    pub effort: Vec<f64>,
    pub time_from_start: Duration,
}

/// `trajectory_msgs/msg/JointTrajectory`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectory {
    pub header: Header,
    pub joint_names: Vec<String>,
    pub points: Vec<JointTrajectoryPoint>,
}

/// `trajectory_msgs/msg/MultiDOFJointTrajectoryPoint`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiDOFJointTrajectoryPoint {
    pub transforms: Vec<Transform>,
    pub velocities: Vec<Twist>,
    pub accelerations: Vec<Twist>,
    pub time_from_start: Duration,
}

/// `trajectory_msgs/msg/MultiDOFJointTrajectory`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiDOFJointTrajectory {
    pub header: Header,
    pub joint_names: Vec<String>,
    pub points: Vec<MultiDOFJointTrajectoryPoint>,
}

crate::ros_message! {
    JointTrajectoryPoint => "trajectory_msgs/msg/JointTrajectoryPoint",
    JointTrajectory => "trajectory_msgs/msg/JointTrajectory",
    MultiDOFJointTrajectoryPoint => "trajectory_msgs/msg/MultiDOFJointTrajectoryPoint",
    MultiDOFJointTrajectory => "trajectory_msgs/msg/MultiDOFJointTrajectory",
}
