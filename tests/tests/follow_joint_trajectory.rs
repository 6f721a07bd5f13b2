//! The position controller as a joint trajectory controller (issue 26 item 1, decision 0024): a
//! FollowJointTrajectory client (ros2-client's, an independent peer) drives the realtime graph of
//! the real node processes in the test's loopback-only namespace: a 1 rad minimum-jerk move in
//! 2 s succeeds with feedback at `action_monitor_rate` and holds its end; wrong joint names and a
//! point past the end stop end with their error codes and reasons; a new goal aborts the active
//! one; a cancel holds the position; the e-stop aborts the goal.

use limbact_msgs::control_msgs::FollowJointTrajectoryResult as R;
use limbact_node::TimeMode;
use limbact_tests::follow::{min_jerk_goal, points_goal, Follower};
use limbact_tests::{isolate, Graph, Probe};
use ros2_client::action::GoalStatusEnum;
use std::time::Duration;

const NS: &str = "/t";
const JOINT: &str = "elbow_load";

fn last_q(samples: &[(u64, f64)]) -> f64 {
    samples.last().expect("joint_states while watching").1
}

/// The rigid plant with a free load (what the scenario sets for position moves), the torque and
/// the position controller in `mode`, a probe and a FollowJointTrajectory client whose server is
/// up.
fn trajectory_graph(name: &str, mode: TimeMode) -> (Graph, Probe, Follower) {
    let mut graph = Graph::new(name);
    let time_mode = mode.to_string();
    let time_mode = time_mode.as_str();
    graph.start_node(
        "plant_sim",
        NS,
        &[
            ("time_mode", time_mode),
            ("mechanics", "rigid"),
            ("load", "free"),
        ],
    );
    for n in ["torque_controller", "position_controller"] {
        graph.start_node(n, NS, &[("time_mode", time_mode)]);
    }
    let mut probe = Probe::new(NS, mode);
    let follower = Follower::new(
        &mut probe,
        &format!("{NS}/position_controller/follow_joint_trajectory"),
    );
    probe.wait_for_plant(Duration::from_secs(30));
    follower.wait_for_server(&probe, Duration::from_secs(30));
    (graph, probe, follower)
}

#[test]
fn follow_joint_trajectory_moves_holds_refuses_preempts_and_cancels() {
    if !isolate("follow_joint_trajectory_moves_holds_refuses_preempts_and_cancels") {
        return;
    }
    let (mut graph, mut probe, follower) =
        trajectory_graph("follow-joint-trajectory", TimeMode::Realtime);
    let q0 = last_q(&probe.watch_load(Duration::from_millis(200)));
    assert!(q0.abs() < 0.3, "the arm rests near 0 rad ({q0})");

    // 1 rad in 2 s, minimum jerk (one quintic point from rest)
    let target = q0 + 1.0;
    let (id, accepted, latency) = follower.send(min_jerk_goal(JOINT, target, 2.0));
    assert!(accepted);
    eprintln!("goal accepted after {latency:?}");
    let during = probe.watch_load(Duration::from_millis(2300));
    let (status, result) = follower.result(id, Duration::from_secs(20));
    if status != GoalStatusEnum::Succeeded {
        eprintln!("{}", graph.logs());
    }
    assert_eq!(status, GoalStatusEnum::Succeeded, "{result:?}");
    assert_eq!(result.error_code, R::SUCCESSFUL, "{result:?}");
    let feedback = follower.feedback(id);
    // 20 Hz over the 2 s move (node time): about 40 messages
    assert!(
        (25..=60).contains(&feedback.len()),
        "{} feedback messages for a 2 s goal at 20 Hz",
        feedback.len()
    );
    let fb_times: Vec<f64> = feedback
        .iter()
        .map(|f| f.header.stamp.sec as f64 + f.header.stamp.nanosec as f64 * 1e-9)
        .collect();
    let span = fb_times.last().unwrap() - fb_times.first().unwrap();
    let rate = (fb_times.len() - 1) as f64 / span;
    eprintln!(
        "feedback: {} messages, {rate:.1} Hz by their stamps",
        feedback.len()
    );
    assert!(
        (15.0..=25.0).contains(&rate),
        "feedback at {rate} Hz by stamp"
    );
    let f = &feedback[feedback.len() / 2];
    assert_eq!(f.joint_names, [JOINT]);
    let e = f.desired.positions[0] - f.actual.positions[0];
    assert!(
        (f.error.positions[0] - e).abs() < 1e-12,
        "error = desired - actual"
    );
    let peak = during.iter().map(|s| s.1).fold(f64::MIN, f64::max);
    assert!(peak > q0 + 0.9, "the joint moved ({q0} → peak {peak})");
    // the end is held
    let held = probe.watch_load(Duration::from_millis(1000));
    let worst = held
        .iter()
        .map(|s| (s.1 - target).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "held: {} samples, at most {worst:.4} rad from the target",
        held.len()
    );
    assert!(
        !held.is_empty() && worst < 0.03,
        "held at {target}: {worst} rad off"
    );

    // refused goals: accepted, then aborted at once with the code and the reason
    let (id, _, _) = follower.send(min_jerk_goal("shoulder_load", 0.0, 2.0));
    let (status, result) = follower.result(id, Duration::from_secs(10));
    assert_eq!(
        (status, result.error_code),
        (GoalStatusEnum::Aborted, R::INVALID_JOINTS),
        "{result:?}"
    );
    assert!(result.error_string.contains("shoulder_load"), "{result:?}");
    let (id, _, _) = follower.send(points_goal(JOINT, &[(1.6, None, None, 2.0)]));
    let (status, result) = follower.result(id, Duration::from_secs(10));
    assert_eq!(
        (status, result.error_code),
        (GoalStatusEnum::Aborted, R::INVALID_GOAL),
        "{result:?}"
    );
    assert!(result.error_string.contains("end stops"), "{result:?}");
    let (id, _, _) = follower.send(points_goal(JOINT, &[(0.5, Some(0.2), None, 2.0)]));
    let (_, result) = follower.result(id, Duration::from_secs(10));
    assert!(
        result
            .error_string
            .contains("allow_nonzero_velocity_at_trajectory_end"),
        "{result:?}"
    );
    // the refusals left the hold alone
    let q = last_q(&probe.watch_load(Duration::from_millis(200)));
    assert!((q - target).abs() < 0.03, "still held at {target}: {q}");

    // preemption: a new goal aborts the active one and runs from where the first one was
    let (first, ..) = follower.send(min_jerk_goal(JOINT, q0, 2.0));
    probe.watch_load(Duration::from_millis(500));
    let (second, accepted, _) = follower.send(min_jerk_goal(JOINT, q0 + 0.5, 1.5));
    assert!(accepted);
    let (status, result) = follower.result(first, Duration::from_secs(10));
    assert_eq!(status, GoalStatusEnum::Aborted, "{result:?}");
    assert!(result.error_string.contains("replaced"), "{result:?}");
    let (status, result) = follower.result(second, Duration::from_secs(20));
    assert_eq!(status, GoalStatusEnum::Succeeded, "{result:?}");

    // cancel: the position where it was is held
    let (id, ..) = follower.send(min_jerk_goal(JOINT, q0 - 0.3, 3.0));
    probe.watch_load(Duration::from_millis(1000));
    let canceling = follower.cancel(id);
    assert_eq!(canceling, [id]);
    let (status, result) = follower.result(id, Duration::from_secs(10));
    assert_eq!(status, GoalStatusEnum::Canceled, "{result:?}");
    probe.watch_load(Duration::from_millis(300));
    let after = probe.watch_load(Duration::from_millis(1000));
    let (lo, hi) = after.iter().fold((f64::MAX, f64::MIN), |(lo, hi), s| {
        (lo.min(s.1), hi.max(s.1))
    });
    eprintln!("after cancel: {lo:.4} .. {hi:.4} rad");
    assert!(hi - lo < 0.02, "held after the cancel: {lo} .. {hi}");
    assert!(
        lo > q0 - 0.3 + 0.02 && hi < q0 + 0.5,
        "stopped part-way: {lo} .. {hi}"
    );

    // the e-stop aborts the active goal with its reason; a goal while it is latched ends at its
    // first period with the gate's reason (the safe output)
    let estop = probe.estop_publisher();
    let (id, ..) = follower.send(min_jerk_goal(JOINT, q0, 2.0));
    probe.watch_load(Duration::from_millis(500));
    estop
        .publish(limbact_msgs::std_msgs::Bool { data: true })
        .expect("estop");
    let (status, result) = follower.result(id, Duration::from_secs(10));
    assert_eq!(status, GoalStatusEnum::Aborted, "{result:?}");
    assert!(result.error_string.contains("e-stop"), "{result:?}");
    let (id, accepted, _) = follower.send(min_jerk_goal(JOINT, q0, 2.0));
    assert!(accepted);
    let (status, result) = follower.result(id, Duration::from_secs(10));
    assert_eq!(status, GoalStatusEnum::Aborted, "{result:?}");
    assert!(result.error_string.contains("safe output"), "{result:?}");
    graph.check_alive().unwrap();
}

/// Issue 26 items 2 and 3 under a `joint_prefix`: plant_sim publishes `robot_description` when
/// asked (latched: the probe subscribes after it was sent), with the joint names of its
/// `joint_states` and the plant's end stops and velocity limit; the position controller follows
/// `~/joint_commands` for its `left_load` as topic_based_ros2_control writes them (JointState,
/// position), and ignores other joints' commands and positions past the end stops.
#[test]
fn robot_description_and_joint_commands_under_a_joint_prefix() {
    if !isolate("robot_description_and_joint_commands_under_a_joint_prefix") {
        return;
    }
    use limbact_msgs::sensor_msgs::JointState;
    use limbact_msgs::std_msgs::{Header, StringMsg};
    use limbact_ros::qos::TopicQos;
    let mut graph = Graph::new("joint-commands");
    let prefix = ("joint_prefix", "left_");
    graph.start_node(
        "plant_sim",
        NS,
        &[
            ("time_mode", "realtime"),
            ("mechanics", "rigid"),
            ("load", "free"),
            ("publish_robot_description", "true"),
            prefix,
        ],
    );
    for n in ["torque_controller", "position_controller"] {
        graph.start_node(n, NS, &[("time_mode", "realtime"), prefix]);
    }
    let mut probe = Probe::new(NS, TimeMode::Realtime);
    probe.wait_for_plant(Duration::from_secs(30));
    let description = probe
        .node
        .subscription::<StringMsg>("robot_description", TopicQos::Latched)
        .expect("robot_description subscription");
    let mut urdf = None;
    for _ in 0..1000 {
        if let Ok(Some((m, _))) = description.take() {
            urdf = Some(m.data);
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let urdf = urdf.expect("robot_description (latched) within 10 s");
    let robot = urdf_rs::read_from_string(&urdf).expect("the published URDF parses");
    let joints: Vec<&str> = robot.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(joints, ["left_actuator", "left_load"], "{urdf}");
    let load = &robot.joints[1];
    assert_eq!(
        (load.limit.lower, load.limit.upper),
        (-1.4, 1.4),
        "the plant's end stops"
    );
    assert_eq!(load.limit.velocity, 10.0, "safety.velocity_limit_rad_s");
    let names = probe.joint_names(Duration::from_secs(5));
    assert_eq!(names, joints, "joint_states names are the URDF's");

    // ~/joint_commands as topic_based_ros2_control publishes them (absolute positions)
    let commands = probe
        .node
        .publisher::<JointState>("position_controller/joint_commands", TopicQos::Events)
        .expect("joint_commands publisher");
    let q0 = last_q(&probe.watch_load(Duration::from_millis(200)));
    let target = q0 + 0.3;
    let command = |name: &str, q: f64| JointState {
        header: Header::default(),
        name: vec![name.into()],
        position: vec![q],
        ..Default::default()
    };
    // wait for the match, then command at 100 Hz as an upstream JTC does: from the measured
    // position (the gate arms only near it, decision 0007) to the target in 1 s, then the target
    // for 1 s; another joint's command and one past the end stop in between are ignored
    std::thread::sleep(Duration::from_millis(1000));
    for k in 0..200 {
        let q = q0 + (target - q0) * (k as f64 / 100.0).min(1.0);
        let m = match k % 10 {
            3 => command("right_load", -1.0),
            7 => command("left_load", 2.0),
            _ => command("left_load", q),
        };
        commands.publish(m).expect("publish joint_commands");
        std::thread::sleep(Duration::from_millis(10));
    }
    let after = probe.watch_load(Duration::from_millis(500));
    let worst = after
        .iter()
        .map(|s| (s.1 - target).abs())
        .fold(0.0, f64::max);
    eprintln!("joint_commands: at most {worst:.4} rad from {target:.4} over the last 0.5 s");
    if worst >= 0.03 {
        eprintln!("{}", graph.logs());
    }
    assert!(
        !after.is_empty() && worst < 0.03,
        "followed joint_commands to {target}: {worst} rad off"
    );
    graph.check_alive().unwrap();
}

/// Lockstep (simulated time): the loop waits for the position controller, which answers only
/// once a trajectory gives it references; a goal starts the loop, succeeds, and its feedback comes
/// at `action_monitor_rate` of simulated time (by the stamps).
#[test]
fn follow_joint_trajectory_in_lockstep() {
    if !isolate("follow_joint_trajectory_in_lockstep") {
        return;
    }
    let (mut graph, mut probe, follower) =
        trajectory_graph("follow-joint-trajectory-lockstep", TimeMode::Lockstep);
    let before = probe.watch_load(Duration::from_millis(300));
    let q0 = last_q(&before);
    let (id, accepted, _) = follower.send(min_jerk_goal(JOINT, q0 + 1.0, 2.0));
    assert!(accepted);
    let (status, result) = follower.result(id, Duration::from_secs(60));
    if status != GoalStatusEnum::Succeeded {
        eprintln!("{}", graph.logs());
    }
    assert_eq!(status, GoalStatusEnum::Succeeded, "{result:?}");
    let feedback = follower.feedback(id);
    let stamps: Vec<i64> = feedback
        .iter()
        .map(|f| f.header.stamp.sec as i64 * 1_000_000_000 + f.header.stamp.nanosec as i64)
        .collect();
    // simulated time: exactly one feedback per 50 ms of stamps (the first at the goal's start)
    assert!(
        (38..=42).contains(&stamps.len()),
        "{} feedback messages",
        stamps.len()
    );
    for w in stamps.windows(2) {
        assert_eq!(
            w[1] - w[0],
            50_000_000,
            "feedback every 50 ms of simulated time"
        );
    }
    let after = probe.watch_load(Duration::from_millis(300));
    assert!(
        after.iter().all(|s| (s.1 - (q0 + 1.0)).abs() < 0.03),
        "held at the end"
    );
    graph.check_alive().unwrap();
}
