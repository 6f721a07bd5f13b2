//! Benchmark of the trajectory interface (issue 26, "Figures"). Not a timed test: nothing fails on
//! a number; every graph figure is printed next to a baseline measured in the same run.
//!
//! ```text
//! scripts/build.sh
//! cargo bench -p limbact_tests --bench trajectory [-- --quick]
//! ```
//!
//! 1. tracking of the 1 rad / 2 s minimum-jerk move (one quintic FollowJointTrajectory point from
//!    rest), lockstep, in-process (the nodes' cores, `limbact_experiments::ClosedLoop`, with the
//!    position controller's trajectory executor `limbact_trajectory` giving each period's
//!    reference as on the graph), for SEHA (`seha_pi` on the SEHA plant), MB (`mb_cascade`) and
//!    MBFF (`mb_trajectory` + `mb_feedforward`) with params/*.yaml: RMS and max error of q_load
//!    against the desired position over the move, the executor's outcome and the time after the
//!    move's end at which the error stays within the goal tolerance (0.02 rad, and 5 mrad);
//!    deterministic (simulated time);
//! 2. realtime graph (plant_sim + torque_controller + position_controller, mb_cascade) in a
//!    loopback-only namespace: goal accept latency (send_goal round trip of ros2-client's action
//!    client) next to the `~/query_state` round trip of the same server thread (baseline), and the
//!    feedback rate by stamps next to `action_monitor_rate` and the `joint_states` rate.

use limbact_control::{PositionMode, TorqueMode};
use limbact_experiments::{ClosedLoop, LoopKind, Setup};
use limbact_hydraulics::{LoadCondition, Mechanics};
use limbact_msgs::control_msgs::{QueryTrajectoryStateRequest, QueryTrajectoryStateResponse};
use limbact_node::TimeMode;
use limbact_tests::follow::{min_jerk_goal, Follower};
use limbact_tests::{isolate_process, Graph, Isolation, Probe};
use limbact_trajectory::{
    Constraints, Executor, GoalSpec, JointSample, Limits, PointSpec, Progress, Settings, Tolerance,
};
use std::process::ExitCode;
use std::time::{Duration, Instant};

const S: i64 = 1_000_000_000;

fn setup() -> Setup {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../params");
    let files: Vec<_> = ["plant_sim", "torque_controller", "position_controller"]
        .iter()
        .map(|n| limbact_params::ParamsFile::load(dir.join(format!("{n}.yaml"))).expect("params"))
        .collect();
    Setup::load(&files).expect("params/*.yaml make a setup")
}

fn settings(goal_tol_rad: f64) -> Settings {
    Settings {
        joint: "elbow_load".into(),
        limits: Limits {
            position_max_rad: 1.4,
            velocity_max_rad_s: 10.0,
        },
        constraints: Constraints {
            path: Tolerance::default(),
            goal: Tolerance {
                position_rad: goal_tol_rad,
                velocity_rad_s: 0.01,
                acceleration_rad_s2: 0.0,
            },
            goal_time_s: 3.0,
        },
        allow_nonzero_velocity_at_trajectory_end: false,
    }
}

struct Tracking {
    rms_mrad: f64,
    max_mrad: f64,
    outcome: String,
    settle_20_s: Option<f64>,
    settle_5_s: Option<f64>,
}

/// The 1 rad / 2 s move of `family` in the in-process lockstep loop: 1 s at rest (the gate arms
/// on the executor's hold), then the goal, then 3 s.
fn track(family: &str, lead_s: f64) -> Tracking {
    let mut s = setup();
    s.plant.load = LoadCondition::Free;
    match family {
        "SEHA" => {
            s.plant.mechanics = Mechanics::Seha;
            s.torque.mode = TorqueMode::SehaPi;
            s.position.mode = PositionMode::SehaPi;
        }
        "MB" => {
            s.plant.mechanics = Mechanics::Rigid;
            s.torque.mode = TorqueMode::Mb;
            s.position.mode = PositionMode::MbCascade;
        }
        _ => {
            s.plant.mechanics = Mechanics::Rigid;
            s.torque.mode = TorqueMode::MbFeedforward;
            s.position.mode = PositionMode::MbTrajectory;
        }
    }
    let mut cl = ClosedLoop::new(&s, LoopKind::Position).expect("closed loop");
    let period_ns = (cl.period_s() * 1e9).round() as i64;
    let mut x = Executor::new(settings(0.02));
    let q_start = cl.plant().outputs().q_load_rad;
    x.hold(JointSample {
        position_rad: q_start,
        ..Default::default()
    });
    let (mut sum2, mut n, mut max) = (0.0, 0usize, 0.0f64);
    let mut outcome = String::from("running");
    let mut last_out_20 = None;
    let mut last_out_5 = None;
    let (goal_at, end_at, stop_at) = (S, 3 * S, 6 * S);
    let mut t = 0i64;
    while t <= stop_at {
        let q = cl.plant().outputs().q_load_rad;
        let qd = cl.plant().outputs().qd_load_rad_s;
        let actual = JointSample {
            position_rad: q,
            velocity_rad_s: qd,
            acceleration_rad_s2: 0.0,
        };
        if t == goal_at {
            let goal = GoalSpec {
                joint_names: vec!["elbow_load".into()],
                points: vec![PointSpec {
                    positions: vec![q_start + 1.0],
                    velocities: vec![0.0],
                    accelerations: vec![0.0],
                    time_from_start_ns: 2 * S,
                }],
                ..Default::default()
            };
            x.start(&goal, t, actual).expect("the goal is valid");
        }
        let sample = x
            .sample(t, actual)
            .expect("the executor owns the reference");
        if t >= goal_at && outcome == "running" {
            match &sample.progress {
                Progress::Succeeded => {
                    outcome = format!("succeeded at {:.3} s", (t - end_at) as f64 / 1e9)
                }
                Progress::Aborted(o) => outcome = format!("aborted: {}", o.reason),
                Progress::Running => {}
            }
        }
        let e = sample.desired.position_rad - q;
        if (goal_at..=end_at).contains(&t) {
            sum2 += e * e;
            n += 1;
            max = max.max(e.abs());
        }
        let target = q_start + 1.0;
        if t >= end_at {
            if (q - target).abs() > 0.02 {
                last_out_20 = Some(t);
            }
            if (q - target).abs() > 0.005 {
                last_out_5 = Some(t);
            }
        }
        // the reference is the trajectory `lead_s` ahead (the node's `trajectory_reference_lead_s`)
        let lead_ns = (lead_s * 1e9).round() as i64;
        let ahead = x.query(t + lead_ns).unwrap_or(sample.desired);
        cl.step(ahead.position_rad, ahead.velocity_rad_s)
            .expect("a period");
        t += period_ns;
    }
    let settle = |last: Option<i64>| match last {
        None => Some(0.0),
        Some(l) if l + period_ns > stop_at => None,
        Some(l) => Some((l + period_ns - end_at) as f64 / 1e9),
    };
    Tracking {
        rms_mrad: (sum2 / n as f64).sqrt() * 1e3,
        max_mrad: max * 1e3,
        outcome,
        settle_20_s: settle(last_out_20),
        settle_5_s: settle(last_out_5),
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or("not within 3 s".into(), |s| format!("{s:.3}"))
}

fn graph_part(quick: bool) {
    let mut graph = Graph::new("bench-trajectory");
    graph.start_node(
        "plant_sim",
        "/b",
        &[
            ("time_mode", "realtime"),
            ("mechanics", "rigid"),
            ("load", "free"),
        ],
    );
    for n in ["torque_controller", "position_controller"] {
        graph.start_node(n, "/b", &[("time_mode", "realtime")]);
    }
    let mut probe = Probe::new("/b", TimeMode::Realtime);
    let follower = Follower::new(&mut probe, "/b/position_controller/follow_joint_trajectory");
    probe.wait_for_plant(Duration::from_secs(30));
    follower.wait_for_server(&probe, Duration::from_secs(30));
    // the baseline: a client made once (as the action client is), asked after each goal
    let qos = limbact_ros::qos::TopicQos::Events.profile();
    let query = probe
        .node
        .ros2_client_node()
        .create_client::<QueryTrajectoryStateRequest, QueryTrajectoryStateResponse>(
            ros2_client::ServiceMapping::Enhanced,
            &ros2_client::Name::new("/b/position_controller", "query_state").expect("name"),
            &ros2_client::ServiceTypeName::new("control_msgs", "QueryTrajectoryState"),
            qos.clone(),
            qos,
        )
        .expect("query_state client");
    let goals = if quick { 3 } else { 10 };
    let mut accept_ms = Vec::new();
    let mut query_ms = Vec::new();
    let mut rates = Vec::new();
    let mut state_rates = Vec::new();
    for k in 0..goals {
        let q0 = probe
            .watch_load(Duration::from_millis(100))
            .last()
            .map_or(0.0, |s| s.1);
        let target = if k % 2 == 0 { q0 + 0.2 } else { q0 - 0.2 };
        let (id, _, latency) = follower.send(min_jerk_goal("elbow_load", target, 1.0));
        accept_ms.push(latency.as_secs_f64() * 1e3);
        let states = probe.watch_load(Duration::from_millis(1100));
        let (status, _) = follower.result(id, Duration::from_secs(10));
        let fb = follower.feedback(id);
        let stamps: Vec<f64> = fb
            .iter()
            .map(|f| f.header.stamp.sec as f64 + f.header.stamp.nanosec as f64 * 1e-9)
            .collect();
        if stamps.len() > 2 {
            rates.push((stamps.len() - 1) as f64 / (stamps[stamps.len() - 1] - stamps[0]));
        }
        if states.len() > 2 {
            let span = (states[states.len() - 1].0 - states[0].0) as f64 * 1e-9;
            state_rates.push((states.len() - 1) as f64 / span);
        }
        let t0 = Instant::now();
        let req = query
            .send_request(QueryTrajectoryStateRequest::default())
            .expect("query_state request");
        loop {
            match query.receive_response() {
                Ok(Some((rid, _))) if rid == req => break,
                Ok(_) => std::thread::sleep(Duration::from_micros(200)),
                Err(e) => panic!("query_state: {e:?}"),
            }
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "no query_state answer"
            );
        }
        query_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        eprintln!("goal {k}: {status:?}");
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let (a, q) = (med(&mut accept_ms), med(&mut query_ms));
    println!(
        "goal accept latency (send_goal round trip), median of {goals}: {a:.2} ms; baseline ~/query_state round trip: {q:.2} ms; ratio {:.2}",
        a / q
    );
    let (f, j) = (med(&mut rates), med(&mut state_rates));
    println!(
        "feedback rate by stamps, median of {goals} goals: {f:.2} Hz (action_monitor_rate 20 Hz: ratio {:.3}); joint_states received {j:.0} Hz",
        f / 20.0
    );
    graph.check_alive().expect("the graph ran through");
}

pub fn main() -> ExitCode {
    let quick = std::env::args().any(|a| a == "--quick")
        || std::env::var("LIMBACT_BENCH_QUICK").as_deref() == Ok("1");
    match isolate_process("bench-trajectory") {
        Ok(Isolation::Inside) => {
            for lead_s in [0.0, 0.03] {
                println!(
                    "trajectory_reference_lead_s = {lead_s} s{}",
                    if lead_s == 0.0 {
                        " (JTC's plain sampling)"
                    } else {
                        " (the default)"
                    }
                );
                println!("| family | position mode | RMS error (mrad) | max error (mrad) | executor | settle within 20 mrad after the end (s) | within 5 mrad (s) |");
                println!("| --- | --- | --- | --- | --- | --- | --- |");
                for (family, mode) in [
                    ("SEHA", "seha_pi"),
                    ("MB", "mb_cascade"),
                    ("MBFF", "mb_trajectory"),
                ] {
                    let r = track(family, lead_s);
                    println!(
                        "| {family} | {mode} | {:.2} | {:.2} | {} | {} | {} |",
                        r.rms_mrad,
                        r.max_mrad,
                        r.outcome,
                        opt(r.settle_20_s),
                        opt(r.settle_5_s)
                    );
                }
            }
            graph_part(quick);
            ExitCode::SUCCESS
        }
        Ok(Isolation::RanInChild(status)) => {
            if status.success() {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }
        Err(e) => {
            eprintln!("cannot isolate: {e}");
            ExitCode::FAILURE
        }
    }
}
