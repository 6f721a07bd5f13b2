//! The position controller's trajectory side, as ros2_control's joint_trajectory_controller
//! presents it: the `~/follow_joint_trajectory` action (control_msgs/action/FollowJointTrajectory),
//! the `~/joint_trajectory` topic, `~/joint_commands` (topic_based_ros2_control's JointState
//! position commands), `~/controller_state` and `~/query_state`. The per-period logic is
//! `limbact_trajectory`; this file is its DDS side. Decision 0024.
//!
//! The trajectory's desired position becomes each period's reference through the same gate as
//! `position_reference` (it is given to the core stamped with the period's state); while a
//! trajectory or its hold owns the reference, `position_reference` messages are not followed.
//! The action's three services are served by limbact_ros's service server (both request styles,
//! reply after match); a `get_result` request waits for its goal to end, as rcl_action does.

use crate::params as p;
use limbact_control::JointFeedback;
use limbact_cores::controller::PositionInput;
use limbact_cores::StampNs;
use limbact_msgs::action_msgs::{
    CancelGoalRequest, CancelGoalResponse, GoalInfo, GoalStatus, GoalStatusArray, Uuid,
};
use limbact_msgs::builtin_interfaces::{Duration, Time};
use limbact_msgs::control_msgs::{
    FollowJointTrajectoryFeedback, FollowJointTrajectoryFeedbackMessage,
    FollowJointTrajectoryGetResultRequest, FollowJointTrajectoryGetResultResponse,
    FollowJointTrajectoryGoal, FollowJointTrajectoryResult, FollowJointTrajectorySendGoalRequest,
    FollowJointTrajectorySendGoalResponse, JointTolerance, JointTrajectoryControllerState,
    QueryTrajectoryStateRequest, QueryTrajectoryStateResponse,
};
use limbact_msgs::sensor_msgs::JointState;
use limbact_msgs::std_msgs::Header;
use limbact_msgs::trajectory_msgs::{JointTrajectory, JointTrajectoryPoint};
use limbact_node::runner::{Before, Companion, CompanionTask, RunnerError, Shell};
use limbact_ros::params::Params;
use limbact_ros::qos::TopicQos;
use limbact_ros::rosout::Logger;
use limbact_ros::services::{ServiceDef, ServiceServer};
use limbact_ros::spec::ValueError;
use limbact_trajectory::{
    codes, Constraints, Executor, GoalSpec, JointSample, Limits, PointSpec, Progress, Settings,
    Tolerance, ToleranceSpec,
};
use ros2_client::Publisher;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::Duration as StdDuration;

/// Terminal goals kept for late `get_result` requests and the status array.
const KEPT_GOALS: usize = 16;

/// One goal the action server knows.
#[derive(Debug, Clone)]
struct GoalRecord {
    id: Uuid,
    stamp: Time,
    status: i8,
    result: FollowJointTrajectoryResult,
}

fn terminal(status: i8) -> bool {
    matches!(
        status,
        GoalStatus::STATUS_SUCCEEDED | GoalStatus::STATUS_CANCELED | GoalStatus::STATUS_ABORTED
    )
}

/// What the loop, the service threads and the topic task share.
struct Shared {
    executor: Executor,
    active: bool,
    /// the newest state: its stamp and the load joint's measured state
    state: Option<(i64, JointSample)>,
    goals: Vec<GoalRecord>,
    /// the goal that owns the executor
    current: Option<Uuid>,
    status: Publisher<GoalStatusArray>,
    closing: bool,
}

impl Shared {
    fn publish_status(&self, logger: &Logger) {
        let msg = GoalStatusArray {
            status_list: self
                .goals
                .iter()
                .map(|g| GoalStatus {
                    goal_info: GoalInfo {
                        goal_id: g.id,
                        stamp: g.stamp,
                    },
                    status: g.status,
                })
                .collect(),
        };
        if let Err(e) = self.status.publish(msg) {
            logger.warn(&format!("follow_joint_trajectory status: {e:?}"));
        }
    }

    /// Ends goal `id` (if it is not ended yet) with `status` and the result.
    fn end(&mut self, id: Uuid, status: i8, code: i32, reason: &str) -> bool {
        if self.current == Some(id) {
            self.current = None;
        }
        match self.goals.iter_mut().find(|g| g.id == id) {
            Some(g) if !terminal(g.status) => {
                g.status = status;
                g.result = FollowJointTrajectoryResult {
                    error_code: code,
                    error_string: reason.to_string(),
                };
                true
            }
            _ => false,
        }
    }

    /// Ends the current goal, if any; true when one ended.
    fn end_current(&mut self, status: i8, code: i32, reason: &str) -> bool {
        match self.current {
            Some(id) => self.end(id, status, code, reason),
            None => false,
        }
    }

    fn add(&mut self, record: GoalRecord) {
        self.goals.push(record);
        while self.goals.len() > KEPT_GOALS {
            match self.goals.iter().position(|g| terminal(g.status)) {
                Some(i) => {
                    self.goals.remove(i);
                }
                None => break,
            }
        }
    }
}

struct Hub {
    shared: Mutex<Shared>,
    changed: Condvar,
    logger: Logger,
    params: Params,
    joint: String,
}

impl Hub {
    fn lock(&self) -> MutexGuard<'_, Shared> {
        // a panic while holding the lock is a bug; the state stays usable
        self.shared.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Publishes the status and wakes `get_result` waiters after a change.
    fn changed(&self, s: &Shared) {
        s.publish_status(&self.logger);
        self.changed.notify_all();
    }

    /// The settings of the node's current parameters (read at each goal: they are live).
    fn settings(&self) -> Result<Settings, ValueError> {
        let f = |name: &str| self.params.f64(name);
        Ok(Settings {
            joint: self.joint.clone(),
            limits: Limits {
                position_max_rad: f(p::POSITION_MAX)?,
                velocity_max_rad_s: f(p::VELOCITY_MAX)?,
            },
            constraints: Constraints {
                path: Tolerance {
                    position_rad: f(p::PATH)?,
                    ..Default::default()
                },
                goal: Tolerance {
                    position_rad: f(p::GOAL)?,
                    velocity_rad_s: f(p::STOPPED_VELOCITY)?,
                    acceleration_rad_s2: 0.0,
                },
                goal_time_s: f(p::GOAL_TIME)?,
            },
            allow_nonzero_velocity_at_trajectory_end: self
                .params
                .bool(p::ALLOW_NONZERO_END_VELOCITY)?,
        })
    }

    /// Starts a trajectory from the topic or the action (`id`). Err: why it was not started.
    fn start(
        &self,
        s: &mut Shared,
        spec: &GoalSpec,
        replaced_by: &str,
    ) -> Result<(), (i32, String)> {
        if !s.active {
            return Err((
                codes::INVALID_GOAL,
                "the controller is not active (lifecycle)".into(),
            ));
        }
        let Some((now, actual)) = s.state else {
            return Err((
                codes::INVALID_GOAL,
                "no joint_states received yet: the trajectory has no state to start from".into(),
            ));
        };
        let settings = self
            .settings()
            .map_err(|e| (codes::INVALID_GOAL, e.to_string()))?;
        s.executor.set_settings(settings);
        s.executor
            .start(spec, now, actual)
            .map_err(|o| (o.code, o.reason))?;
        s.end_current(
            GoalStatus::STATUS_ABORTED,
            codes::INVALID_GOAL,
            &format!("replaced by {replaced_by}"),
        );
        Ok(())
    }
}

fn duration_ns(d: &Duration) -> i64 {
    d.sec as i64 * 1_000_000_000 + d.nanosec as i64
}

fn tolerances(t: &[JointTolerance]) -> Vec<ToleranceSpec> {
    t.iter()
        .map(|t| ToleranceSpec {
            joint: t.name.clone(),
            position: t.position,
            velocity: t.velocity,
            acceleration: t.acceleration,
        })
        .collect()
}

/// A `trajectory_msgs/JointTrajectory` as the executor's goal.
pub fn goal_spec(t: &JointTrajectory) -> GoalSpec {
    GoalSpec {
        joint_names: t.joint_names.clone(),
        stamp_ns: t.header.stamp.to_nanos(),
        points: t
            .points
            .iter()
            .map(|p| PointSpec {
                positions: p.positions.clone(),
                velocities: p.velocities.clone(),
                accelerations: p.accelerations.clone(),
                time_from_start_ns: duration_ns(&p.time_from_start),
            })
            .collect(),
        ..Default::default()
    }
}

/// A FollowJointTrajectory goal as the executor's goal (multi-DOF parts refused).
pub fn action_goal_spec(g: &FollowJointTrajectoryGoal) -> Result<GoalSpec, (i32, String)> {
    if !g.multi_dof_trajectory.joint_names.is_empty() || !g.multi_dof_trajectory.points.is_empty() {
        return Err((
            codes::INVALID_JOINTS,
            "multi_dof_trajectory: this controller drives one revolute joint".into(),
        ));
    }
    let mut spec = goal_spec(&g.trajectory);
    spec.path_tolerance = tolerances(&g.path_tolerance);
    spec.goal_tolerance = tolerances(&g.goal_tolerance);
    spec.goal_time_tolerance_ns = duration_ns(&g.goal_time_tolerance);
    Ok(spec)
}

fn point(s: JointSample, t_from_start_ns: i64) -> JointTrajectoryPoint {
    JointTrajectoryPoint {
        positions: vec![s.position_rad],
        velocities: vec![s.velocity_rad_s],
        accelerations: vec![s.acceleration_rad_s2],
        effort: Vec::new(),
        time_from_start: Duration {
            sec: (t_from_start_ns.max(0) / 1_000_000_000) as i32,
            nanosec: (t_from_start_ns.max(0) % 1_000_000_000) as u32,
        },
    }
}

fn error_of(d: JointSample, a: JointSample) -> JointSample {
    JointSample {
        position_rad: d.position_rad - a.position_rad,
        velocity_rad_s: d.velocity_rad_s - a.velocity_rad_s,
        acceleration_rad_s2: d.acceleration_rad_s2 - a.acceleration_rad_s2,
    }
}

/// The loop side: each period's reference, feedback and controller state.
struct Follow {
    hub: Arc<Hub>,
    feedback: Publisher<FollowJointTrajectoryFeedbackMessage>,
    controller_state: Publisher<JointTrajectoryControllerState>,
    feedback_period_ns: i64,
    state_period_ns: i64,
    /// `trajectory_reference_lead_s`
    lead_ns: i64,
    next_feedback_ns: i64,
    next_state_ns: i64,
    last_desired: Option<JointSample>,
}

impl Follow {
    fn abort_current(&mut self, reason: &str) {
        let mut s = self.hub.lock();
        let ended = s.end_current(GoalStatus::STATUS_ABORTED, codes::INVALID_GOAL, reason);
        if s.executor.owns_reference() {
            s.executor.release();
            self.hub
                .logger
                .warn(&format!("trajectory stopped: {reason}"));
        }
        if ended {
            self.hub.changed(&s);
        }
    }

    fn publish_state(&mut self, t: i64, desired: Option<JointSample>, actual: JointSample) {
        let stamp = Time::from_nanos(t);
        let reference = desired.unwrap_or(actual);
        let msg = JointTrajectoryControllerState {
            header: Header::new(stamp, ""),
            joint_names: vec![self.hub.joint.clone()],
            reference: point(reference, 0),
            feedback: point(actual, 0),
            error: point(error_of(reference, actual), 0),
            output: JointTrajectoryPoint {
                positions: vec![reference.position_rad],
                ..Default::default()
            },
            ..Default::default()
        };
        if let Err(e) = self.controller_state.publish(msg) {
            self.hub.logger.warn(&format!("controller_state: {e:?}"));
        }
    }
}

impl Companion<PositionInput> for Follow {
    fn before(&mut self, stamp: StampNs, input: &PositionInput) -> Before<PositionInput> {
        // stamps are below 2^63 ns (year 2262)
        let t = stamp as i64;
        match *input {
            PositionInput::Joints(JointFeedback {
                q_load_rad,
                qd_load_rad_s,
                ..
            }) => {
                let actual = JointSample {
                    position_rad: q_load_rad,
                    velocity_rad_s: qd_load_rad_s,
                    acceleration_rad_s2: 0.0,
                };
                let hub = self.hub.clone();
                let mut s = hub.lock();
                s.state = Some((t, actual));
                let sample = s.executor.sample(t, actual);
                let mut first = None;
                if let Some(sample) = &sample {
                    // the reference leads the trajectory by the loop's own lag (0: JTC's sampling)
                    let ahead = s.executor.query(t + self.lead_ns).unwrap_or(sample.desired);
                    first = Some(PositionInput::Reference {
                        position_rad: ahead.position_rad,
                    });
                    self.last_desired = Some(sample.desired);
                    let ended = match &sample.progress {
                        Progress::Running => false,
                        Progress::Succeeded => s.end_current(
                            GoalStatus::STATUS_SUCCEEDED,
                            codes::SUCCESSFUL,
                            "reached the last point within the goal tolerance",
                        ),
                        Progress::Aborted(o) => {
                            hub.logger
                                .warn(&format!("trajectory aborted: {}", o.reason));
                            s.end_current(GoalStatus::STATUS_ABORTED, o.code, &o.reason)
                        }
                    };
                    if let Some(id) = s.current {
                        if t >= self.next_feedback_ns {
                            self.next_feedback_ns = t + self.feedback_period_ns;
                            let start = s.executor.plan().map_or(t, |p| p.start_ns());
                            let fb = FollowJointTrajectoryFeedback {
                                header: Header::new(Time::from_nanos(t), ""),
                                joint_names: vec![hub.joint.clone()],
                                desired: point(sample.desired, t - start),
                                actual: point(actual, t - start),
                                error: point(sample.error(), t - start),
                                ..Default::default()
                            };
                            if let Err(e) =
                                self.feedback.publish(FollowJointTrajectoryFeedbackMessage {
                                    goal_id: id,
                                    feedback: fb,
                                })
                            {
                                hub.logger
                                    .warn(&format!("follow_joint_trajectory feedback: {e:?}"));
                            }
                        }
                    } else {
                        self.next_feedback_ns = t;
                    }
                    if ended {
                        hub.changed(&s);
                    }
                } else {
                    self.last_desired = None;
                }
                drop(s);
                if self.state_period_ns > 0 && t >= self.next_state_ns {
                    self.next_state_ns = t + self.state_period_ns;
                    self.publish_state(t, self.last_desired, actual);
                }
                Before { first, pass: true }
            }
            PositionInput::Reference { .. } => {
                if self.hub.lock().executor.owns_reference() {
                    Before {
                        first: None,
                        pass: false,
                    }
                } else {
                    Before::pass()
                }
            }
            PositionInput::InnerAnswer { .. } => Before::pass(),
        }
    }

    fn answered(&mut self, _t: StampNs, armed: bool, why: &str) {
        if !armed && self.hub.lock().executor.following() {
            self.abort_current(&format!("the controller gives the safe output: {why}"));
        }
    }

    fn estop(&mut self, pressed: bool) {
        if pressed {
            self.abort_current("e-stop pressed");
        }
    }

    fn active(&mut self, active: bool) {
        self.hub.lock().active = active;
        if !active {
            self.abort_current("the controller stopped answering (lifecycle)");
        }
    }

    fn reset(&mut self) {
        self.abort_current("~/reset");
    }
}

fn send_goal(
    hub: &Hub,
    req: &FollowJointTrajectorySendGoalRequest,
) -> FollowJointTrajectorySendGoalResponse {
    let mut s = hub.lock();
    let now_ns = s.state.map_or(0, |(t, _)| t);
    let stamp = Time::from_nanos(now_ns);
    if s.goals.iter().any(|g| g.id == req.goal_id) {
        hub.logger
            .warn("follow_joint_trajectory: a goal id sent twice; refused");
        return FollowJointTrajectorySendGoalResponse {
            accepted: false,
            stamp,
        };
    }
    let started =
        action_goal_spec(&req.goal).and_then(|spec| hub.start(&mut s, &spec, "a newer goal"));
    let (status, result) = match started {
        Ok(()) => {
            s.current = Some(req.goal_id);
            hub.logger.info(&format!(
                "follow_joint_trajectory: goal accepted ({} points)",
                req.goal.trajectory.points.len()
            ));
            (
                GoalStatus::STATUS_EXECUTING,
                FollowJointTrajectoryResult::default(),
            )
        }
        Err((code, reason)) => {
            // accepted and ended at once: the result carries the code and the reason
            hub.logger
                .warn(&format!("follow_joint_trajectory: goal refused: {reason}"));
            (
                GoalStatus::STATUS_ABORTED,
                FollowJointTrajectoryResult {
                    error_code: code,
                    error_string: reason,
                },
            )
        }
    };
    s.add(GoalRecord {
        id: req.goal_id,
        stamp,
        status,
        result,
    });
    hub.changed(&s);
    FollowJointTrajectorySendGoalResponse {
        accepted: true,
        stamp,
    }
}

fn cancel_goal(hub: &Hub, req: &CancelGoalRequest) -> CancelGoalResponse {
    let mut s = hub.lock();
    let info = req.goal_info;
    let all = info.goal_id.is_zero();
    let stamp_bound = info.stamp.to_nanos();
    let wanted: Vec<GoalRecord> = s
        .goals
        .iter()
        .filter(|g| !terminal(g.status))
        .filter(|g| {
            if all {
                stamp_bound == 0 || g.stamp.to_nanos() <= stamp_bound
            } else {
                g.id == info.goal_id || (stamp_bound != 0 && g.stamp.to_nanos() <= stamp_bound)
            }
        })
        .cloned()
        .collect();
    if wanted.is_empty() {
        let known = s.goals.iter().any(|g| g.id == info.goal_id);
        return CancelGoalResponse {
            return_code: if all {
                CancelGoalResponse::ERROR_REJECTED
            } else if known {
                CancelGoalResponse::ERROR_GOAL_TERMINATED
            } else {
                CancelGoalResponse::ERROR_UNKNOWN_GOAL_ID
            },
            goals_canceling: Vec::new(),
        };
    }
    let held = s.state.map(|(_, a)| a);
    for g in &wanted {
        if s.current == Some(g.id) {
            if let Some(actual) = held {
                s.executor.hold(actual);
            }
        }
        let at = held.map_or(String::new(), |a| format!(" at {:.4} rad", a.position_rad));
        s.end(
            g.id,
            GoalStatus::STATUS_CANCELED,
            codes::SUCCESSFUL,
            &format!("canceled: holding the position{at}"),
        );
    }
    hub.logger
        .info("follow_joint_trajectory: goal canceled, holding");
    hub.changed(&s);
    CancelGoalResponse {
        return_code: CancelGoalResponse::ERROR_NONE,
        goals_canceling: wanted
            .iter()
            .map(|g| GoalInfo {
                goal_id: g.id,
                stamp: g.stamp,
            })
            .collect(),
    }
}

fn get_result(
    hub: &Hub,
    req: &FollowJointTrajectoryGetResultRequest,
) -> FollowJointTrajectoryGetResultResponse {
    let mut s = hub.lock();
    loop {
        match s.goals.iter().find(|g| g.id == req.goal_id) {
            None => {
                return FollowJointTrajectoryGetResultResponse {
                    status: GoalStatus::STATUS_UNKNOWN,
                    result: FollowJointTrajectoryResult::default(),
                }
            }
            Some(g) if terminal(g.status) => {
                return FollowJointTrajectoryGetResultResponse {
                    status: g.status,
                    result: g.result.clone(),
                }
            }
            Some(_) if s.closing => {
                return FollowJointTrajectoryGetResultResponse {
                    status: GoalStatus::STATUS_ABORTED,
                    result: FollowJointTrajectoryResult {
                        error_code: codes::INVALID_GOAL,
                        error_string: "the controller shut down".into(),
                    },
                }
            }
            Some(_) => {}
        }
        s = hub
            .changed
            .wait_timeout(s, StdDuration::from_millis(200))
            .unwrap_or_else(|e| e.into_inner())
            .0;
    }
}

fn query_state(hub: &Hub, req: &QueryTrajectoryStateRequest) -> QueryTrajectoryStateResponse {
    let s = hub.lock();
    match s.executor.query(req.time.to_nanos()) {
        Some(d) => QueryTrajectoryStateResponse {
            success: true,
            message: String::new(),
            name: vec![hub.joint.clone()],
            position: vec![d.position_rad],
            velocity: vec![d.velocity_rad_s],
            acceleration: vec![d.acceleration_rad_s2],
        },
        None => QueryTrajectoryStateResponse {
            success: false,
            message: "no trajectory is active".into(),
            ..Default::default()
        },
    }
}

/// `~/joint_trajectory`: a new trajectory replaces what runs; an empty one holds the position.
fn topic_trajectory(hub: &Hub, msg: &JointTrajectory) {
    let mut s = hub.lock();
    if msg.points.is_empty() {
        if let Some((_, actual)) = s.state {
            if s.executor.owns_reference() {
                s.executor.hold(actual);
            }
        }
        if s.end_current(
            GoalStatus::STATUS_ABORTED,
            codes::INVALID_GOAL,
            "stopped by an empty trajectory on ~/joint_trajectory",
        ) {
            hub.changed(&s);
        }
        return;
    }
    let spec = goal_spec(msg);
    let had_goal = s.current.is_some();
    match hub.start(&mut s, &spec, "a trajectory on ~/joint_trajectory") {
        Ok(()) => {
            if had_goal {
                hub.changed(&s);
            }
        }
        Err((code, reason)) => hub.logger.warn(&format!(
            "~/joint_trajectory refused (error code {code}): {reason}"
        )),
    }
}

/// `~/joint_commands` (topic_based_ros2_control): the position for our joint becomes the held
/// reference at once (the upstream trajectory controller interpolates).
fn joint_command(hub: &Hub, msg: &JointState) {
    let Some(i) = msg.name.iter().position(|n| *n == hub.joint) else {
        return;
    };
    let Some(&q) = msg.position.get(i) else {
        hub.logger
            .warn("~/joint_commands: no position for this joint; ignored");
        return;
    };
    let mut s = hub.lock();
    let limit = hub.params.f64(p::POSITION_MAX).unwrap_or(0.0);
    if !q.is_finite() || q.abs() > limit {
        hub.logger.warn(&format!(
            "~/joint_commands: position {q} rad is not within the end stops ±{limit} rad; ignored"
        ));
        return;
    }
    if !s.active || s.state.is_none() {
        return;
    }
    s.executor.hold(JointSample {
        position_rad: q,
        ..Default::default()
    });
    if s.end_current(
        GoalStatus::STATUS_ABORTED,
        codes::INVALID_GOAL,
        "replaced by ~/joint_commands",
    ) {
        hub.changed(&s);
    }
}

fn setup(e: impl std::fmt::Display, what: &'static str) -> RunnerError {
    RunnerError::Setup {
        what,
        reason: e.to_string(),
    }
}

/// The trajectory side of the position controller: the companion in the loop and the task that
/// serves its topics (its services run on their own threads).
pub fn companion(
    shell: &mut Shell,
) -> Result<(Box<dyn Companion<PositionInput>>, CompanionTask), RunnerError> {
    let joint = limbact_node::convert::JointNames::with_prefix(&shell.params.str("joint_prefix")?)
        .0[1]
        .clone();
    let action = shell.node.resolve("~/follow_joint_trajectory")?;
    let status = shell.node.publisher::<GoalStatusArray>(
        "~/follow_joint_trajectory/_action/status",
        TopicQos::Latched,
    )?;
    let feedback = shell
        .node
        .publisher::<FollowJointTrajectoryFeedbackMessage>(
            "~/follow_joint_trajectory/_action/feedback",
            TopicQos::Events,
        )?;
    let controller_state = shell.node.publisher::<JointTrajectoryControllerState>(
        "~/controller_state",
        shell.time_mode.stream_publisher_qos(),
    )?;
    let trajectories = shell
        .node
        .subscription::<JointTrajectory>("~/joint_trajectory", TopicQos::Events)?;
    let commands = shell
        .node
        .subscription::<JointState>("~/joint_commands", TopicQos::ControlSubscription)?;
    let rate = |name: &str| -> Result<i64, RunnerError> {
        let hz = shell.params.f64(name)?;
        Ok(if hz > 0.0 { (1e9 / hz) as i64 } else { 0 })
    };
    let feedback_period_ns = rate(p::ACTION_MONITOR_RATE)?.max(1);
    let state_period_ns = rate(p::STATE_PUBLISH_RATE)?;
    let lead_ns = (shell.params.f64(p::REFERENCE_LEAD)? * 1e9).round() as i64;
    let hub = Arc::new(Hub {
        shared: Mutex::new(Shared {
            executor: Executor::new(Settings {
                joint: joint.clone(),
                limits: Limits {
                    position_max_rad: 0.0,
                    velocity_max_rad_s: 0.0,
                },
                constraints: Constraints {
                    path: Tolerance::default(),
                    goal: Tolerance::default(),
                    goal_time_s: 0.0,
                },
                allow_nonzero_velocity_at_trajectory_end: false,
            }),
            active: false,
            state: None,
            goals: Vec::new(),
            current: None,
            status,
            closing: false,
        }),
        changed: Condvar::new(),
        logger: shell.logger.clone(),
        params: shell.params.clone(),
        joint,
    });
    hub.settings()
        .map_err(|e| setup(e, "trajectory parameters"))?;
    // send_goal, cancel_goal and query_state on one thread; get_result (which waits) on its own
    let (h1, h2, h3, h4) = (hub.clone(), hub.clone(), hub.clone(), hub.clone());
    let goal_server: ServiceServer = shell.node.serve(vec![
        ServiceDef::new(format!("{action}/_action/send_goal"), move |r| {
            send_goal(&h1, r)
        }),
        ServiceDef::new(format!("{action}/_action/cancel_goal"), move |r| {
            cancel_goal(&h2, r)
        }),
        ServiceDef::new(shell.node.resolve("~/query_state")?, move |r| {
            query_state(&h3, r)
        }),
    ])?;
    let result_server: ServiceServer = shell.node.serve(vec![ServiceDef::new(
        format!("{action}/_action/get_result"),
        move |r| get_result(&h4, r),
    )])?;
    let follow = Follow {
        hub: hub.clone(),
        feedback,
        controller_state,
        feedback_period_ns,
        state_period_ns,
        lead_ns,
        next_feedback_ns: 0,
        next_state_ns: 0,
        last_desired: None,
    };
    let task: CompanionTask = Box::pin(async move {
        let _servers = (goal_server, result_server);
        let _closing = Closing(hub.clone());
        hub.lock().publish_status(&hub.logger);
        loop {
            tokio::select! {
                r = trajectories.async_take() => match r {
                    Ok((m, _)) => topic_trajectory(&hub, &m),
                    Err(e) => hub.logger.warn(&format!("~/joint_trajectory: {e:?}")),
                },
                r = commands.async_take() => match r {
                    Ok((m, _)) => joint_command(&hub, &m),
                    Err(e) => hub.logger.warn(&format!("~/joint_commands: {e:?}")),
                },
            }
        }
    });
    Ok((Box::new(follow), task))
}

/// Lets waiting `get_result` requests go when the node's loop ends.
struct Closing(Arc<Hub>);

impl Drop for Closing {
    fn drop(&mut self) {
        self.0.lock().closing = true;
        self.0.changed.notify_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use limbact_msgs::std_msgs::Header;
    use limbact_msgs::trajectory_msgs::MultiDOFJointTrajectory;

    #[test]
    fn the_cores_error_codes_are_control_msgs_result_codes() {
        // limbact_trajectory (no DDS) keeps its own copy of the codes: they must be the message's
        type R = FollowJointTrajectoryResult;
        assert_eq!(codes::SUCCESSFUL, R::SUCCESSFUL);
        assert_eq!(codes::INVALID_GOAL, R::INVALID_GOAL);
        assert_eq!(codes::INVALID_JOINTS, R::INVALID_JOINTS);
        assert_eq!(codes::OLD_HEADER_TIMESTAMP, R::OLD_HEADER_TIMESTAMP);
        assert_eq!(codes::PATH_TOLERANCE_VIOLATED, R::PATH_TOLERANCE_VIOLATED);
        assert_eq!(codes::GOAL_TOLERANCE_VIOLATED, R::GOAL_TOLERANCE_VIOLATED);
    }

    fn trajectory() -> JointTrajectory {
        JointTrajectory {
            header: Header::new(
                Time {
                    sec: 2,
                    nanosec: 500,
                },
                "",
            ),
            joint_names: vec!["elbow_load".into()],
            points: vec![JointTrajectoryPoint {
                positions: vec![0.5],
                velocities: vec![0.0],
                accelerations: vec![],
                effort: vec![],
                time_from_start: Duration {
                    sec: 1,
                    nanosec: 250_000_000,
                },
            }],
        }
    }

    #[test]
    fn a_trajectory_message_becomes_the_executors_goal() {
        let g = goal_spec(&trajectory());
        assert_eq!(g.stamp_ns, 2_000_000_500);
        assert_eq!(g.joint_names, ["elbow_load"]);
        assert_eq!(g.points[0].time_from_start_ns, 1_250_000_000);
        assert_eq!(g.points[0].velocities, [0.0]);
        assert!(g.points[0].accelerations.is_empty());
    }

    #[test]
    fn an_action_goal_brings_its_tolerances_and_refuses_multi_dof() {
        let goal = FollowJointTrajectoryGoal {
            trajectory: trajectory(),
            path_tolerance: vec![JointTolerance {
                name: "elbow_load".into(),
                position: 0.1,
                velocity: -1.0,
                acceleration: 0.0,
            }],
            goal_time_tolerance: Duration { sec: 0, nanosec: 5 },
            ..Default::default()
        };
        let g = action_goal_spec(&goal).unwrap();
        assert_eq!(g.path_tolerance[0].position, 0.1);
        assert_eq!(g.path_tolerance[0].velocity, -1.0);
        assert_eq!(g.goal_time_tolerance_ns, 5);
        let multi = FollowJointTrajectoryGoal {
            multi_dof_trajectory: MultiDOFJointTrajectory {
                joint_names: vec!["base".into()],
                ..Default::default()
            },
            ..goal
        };
        let (code, reason) = action_goal_spec(&multi).unwrap_err();
        assert_eq!(code, codes::INVALID_JOINTS);
        assert!(reason.contains("multi_dof"));
    }

    #[test]
    fn feedback_points_carry_the_time_from_the_start() {
        let p = point(
            JointSample {
                position_rad: 0.1,
                velocity_rad_s: 0.2,
                acceleration_rad_s2: 0.3,
            },
            1_500_000_000,
        );
        assert_eq!(p.positions, [0.1]);
        assert_eq!(
            p.time_from_start,
            Duration {
                sec: 1,
                nanosec: 500_000_000
            }
        );
        assert_eq!(
            point(JointSample::default(), -5).time_from_start,
            Duration::default()
        );
    }

    #[test]
    fn the_spec_declares_the_trajectory_parameters() {
        let spec = crate::spec().unwrap();
        for name in [
            p::ACTION_MONITOR_RATE,
            p::GOAL,
            p::PATH,
            p::GOAL_TIME,
            p::STOPPED_VELOCITY,
            p::REFERENCE_LEAD,
        ] {
            assert!(spec.get(name).is_some(), "{name}");
        }
    }
}
