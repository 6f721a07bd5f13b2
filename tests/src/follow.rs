//! A FollowJointTrajectory client on the probe's node (ros2-client's action client, as an
//! independent peer of the position controller's action server): send a goal, wait for its
//! result, read its feedback, cancel it.

use crate::Probe;
use limbact_msgs::builtin_interfaces::Duration as RosDuration;
use limbact_msgs::control_msgs::{
    FollowJointTrajectoryFeedback, FollowJointTrajectoryGoal, FollowJointTrajectoryResult,
};
use limbact_msgs::trajectory_msgs::{JointTrajectory, JointTrajectoryPoint};
use limbact_ros::qos::TopicQos;
use ros2_client::action::{ActionClient, ActionClientQosPolicies, GoalId, GoalStatusEnum};
use ros2_client::{ActionTypeName, Name, ServiceMapping};
use std::time::{Duration, Instant};

pub type Client = ActionClient<
    FollowJointTrajectoryGoal,
    FollowJointTrajectoryResult,
    FollowJointTrajectoryFeedback,
>;

pub struct Follower {
    pub client: Client,
    action: String,
}

/// A goal of one point at `t_s` with velocity and acceleration 0: from rest, a minimum-jerk move.
pub fn min_jerk_goal(joint: &str, target_rad: f64, t_s: f64) -> FollowJointTrajectoryGoal {
    points_goal(joint, &[(target_rad, Some(0.0), Some(0.0), t_s)])
}

/// A goal of points (position, velocity, acceleration, time from start).
pub fn points_goal(
    joint: &str,
    points: &[(f64, Option<f64>, Option<f64>, f64)],
) -> FollowJointTrajectoryGoal {
    FollowJointTrajectoryGoal {
        trajectory: JointTrajectory {
            joint_names: vec![joint.into()],
            points: points
                .iter()
                .map(|&(q, v, a, t)| JointTrajectoryPoint {
                    positions: vec![q],
                    velocities: v.into_iter().collect(),
                    accelerations: a.into_iter().collect(),
                    effort: Vec::new(),
                    time_from_start: RosDuration {
                        sec: t.trunc() as i32,
                        nanosec: ((t.fract()) * 1e9).round() as u32,
                    },
                })
                .collect(),
            ..Default::default()
        },
        ..Default::default()
    }
}

impl Follower {
    /// A client of `action` (e.g. `/t/position_controller/follow_joint_trajectory`).
    pub fn new(probe: &mut Probe, action: &str) -> Self {
        let (base, leaf) = action
            .rsplit_once('/')
            .expect("action name with a namespace");
        let svc = TopicQos::Events.profile();
        let qos = ActionClientQosPolicies {
            goal_service: svc.clone(),
            result_service: svc.clone(),
            cancel_service: svc.clone(),
            feedback_subscription: svc,
            status_subscription: TopicQos::Latched.profile(),
        };
        let client = probe
            .node
            .ros2_client_node()
            .create_action_client(
                ServiceMapping::Enhanced,
                &Name::new(base, leaf).expect("action name"),
                &ActionTypeName::new("control_msgs", "FollowJointTrajectory"),
                qos,
            )
            .expect("action client");
        Self {
            client,
            action: action.to_string(),
        }
    }

    /// Waits until the server's status writer is known, then a moment for the matching of the
    /// service topics both ways (a goal request is never resent: it would be a second goal).
    pub fn wait_for_server(&self, probe: &Probe, timeout: Duration) {
        let topic = format!("{}/_action/status", self.action);
        let start = Instant::now();
        while !probe.node.writer_known(&topic).unwrap_or(false) {
            assert!(
                start.elapsed() < timeout,
                "no action server {} within {timeout:?}",
                self.action
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        std::thread::sleep(Duration::from_millis(1500));
    }

    /// Sends `goal`; the goal id and whether it was accepted, and how long the answer took.
    pub fn send(&self, goal: FollowJointTrajectoryGoal) -> (GoalId, bool, Duration) {
        let sent = Instant::now();
        let (req, id) = self.client.send_goal(goal).expect("send_goal");
        while sent.elapsed() < Duration::from_secs(15) {
            match self.client.receive_goal_response(req) {
                Ok(Some(r)) => return (id, r.accepted, sent.elapsed()),
                Ok(None) => std::thread::sleep(Duration::from_micros(100)),
                Err(e) => panic!("goal response: {e:?}"),
            }
        }
        panic!("no answer to send_goal within 15 s");
    }

    /// The goal's end: its status and result (asked again every 5 s, the request being idempotent).
    pub fn result(
        &self,
        id: GoalId,
        timeout: Duration,
    ) -> (GoalStatusEnum, FollowJointTrajectoryResult) {
        let start = Instant::now();
        while start.elapsed() < timeout {
            let req = self.client.request_result(id).expect("get_result");
            let asked = Instant::now();
            while asked.elapsed() < Duration::from_secs(5) && start.elapsed() < timeout {
                match self.client.receive_result(req) {
                    Ok(Some(r)) => return r,
                    Ok(None) => std::thread::sleep(Duration::from_millis(2)),
                    Err(e) => panic!("result: {e:?}"),
                }
            }
        }
        panic!("no result within {timeout:?}");
    }

    /// The feedback received so far for goal `id`.
    pub fn feedback(&self, id: GoalId) -> Vec<FollowJointTrajectoryFeedback> {
        let mut out = Vec::new();
        while let Ok(Some(f)) = self.client.receive_feedback(id) {
            out.push(f);
        }
        out
    }

    /// Cancels goal `id`; the ids the server is canceling.
    pub fn cancel(&self, id: GoalId) -> Vec<GoalId> {
        let req = self.client.cancel_goal(id).expect("cancel_goal");
        let sent = Instant::now();
        while sent.elapsed() < Duration::from_secs(15) {
            match self.client.receive_cancel_response(req) {
                Ok(Some(r)) => return r.goals_canceling.iter().map(|g| g.goal_id).collect(),
                Ok(None) => std::thread::sleep(Duration::from_millis(1)),
                Err(e) => panic!("cancel response: {e:?}"),
            }
        }
        panic!("no answer to cancel_goal within 15 s");
    }
}
