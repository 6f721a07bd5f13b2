//! `/clock` drives `use_sim_time` nodes; `/rosout` and `/diagnostics` carry what the node says.

mod common;

use limbact_msgs::builtin_interfaces::Time;
use limbact_msgs::diagnostic_msgs::DiagnosticArray;
use limbact_msgs::rcl_interfaces::Log;
use limbact_msgs::rosgraph_msgs::Clock;
use limbact_ros::args::RosArgs;
use limbact_ros::diagnostics::{Level, Status};
use limbact_ros::qos::TopicQos;
use limbact_ros::spec::{ParamSpecSet, ParamValue, ValueSource};
use limbact_ros::RosNode;
use std::time::{Duration, Instant};

fn node(name: &str, domain: u16, args: &str) -> RosNode {
    let (args, _) = RosArgs::parse(args.split_whitespace()).expect("args");
    RosNode::new(
        name,
        "/t",
        ParamSpecSet::new(),
        args,
        common::loopback_env(domain),
    )
    .expect("node")
}

#[test]
fn sim_time_follows_clock_and_can_be_switched_live() {
    if !common::isolate("sim_time_follows_clock_and_can_be_switched_live") {
        return;
    }
    let mut sim = node("sim", 61, "");
    let follower = node("follower", 61, "--ros-args -p use_sim_time:=true");
    assert_eq!(
        follower.now(),
        Time::default(),
        "simulation time is 0 before the first /clock"
    );
    let clock = sim.clock_publisher().expect("clock publisher");
    let sim_time = Time {
        sec: 42,
        nanosec: 500_000_000,
    };
    let start = Instant::now();
    while follower.now() != sim_time && start.elapsed() < Duration::from_secs(10) {
        clock.publish(Clock { clock: sim_time }).expect("publish");
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(follower.now(), sim_time);
    follower
        .params()
        .set(
            &[("use_sim_time".into(), ParamValue::Bool(false))],
            ValueSource::Service,
        )
        .expect("set");
    assert!(follower.now().sec > 1_600_000_000, "back on the wall clock");
}

#[test]
fn rosout_and_diagnostics_are_published() {
    if !common::isolate("rosout_and_diagnostics_are_published") {
        return;
    }
    let mut talker = node("talker", 62, "--ros-args --log-level warn");
    let mut listener = node("listener", 62, "");
    let rosout = listener
        .subscription::<Log>("/rosout", TopicQos::Rosout)
        .expect("sub");
    let diag_sub = listener
        .subscription::<DiagnosticArray>("/diagnostics", TopicQos::Diagnostics)
        .expect("sub");
    let diagnostics = talker.diagnostics().expect("diagnostics");
    talker
        .install_log_backend()
        .expect("first log backend of this process");
    let start = Instant::now();
    let (mut log, mut diag, mut bridged) = (None, None, false);
    while (log.is_none() || diag.is_none() || !bridged) && start.elapsed() < Duration::from_secs(10)
    {
        talker.logger().info("below --log-level: not published");
        talker.logger().warn("valve saturated");
        log::error!(target: "limbact_test", "through the log crate");
        diagnostics
            .publish([Status::new(Level::Warn, "loop", "2 overruns").value("overruns", 2)])
            .expect("diag");
        std::thread::sleep(Duration::from_millis(50));
        while let Ok(Some((m, _))) = rosout.take() {
            if m.name == "t.talker" {
                assert_ne!(m.msg, "below --log-level: not published");
                if m.msg == "through the log crate" {
                    assert_eq!(m.level, Log::LEVEL_ERROR);
                    bridged = true;
                } else {
                    log = Some(m);
                }
            }
        }
        while let Ok(Some((m, _))) = diag_sub.take() {
            diag = Some(m);
        }
    }
    assert!(bridged, "a `log` record reached /rosout");
    let log = log.expect("a /rosout line");
    assert_eq!(
        (log.level, log.msg.as_str()),
        (Log::LEVEL_WARN, "valve saturated")
    );
    let diag = diag.expect("a /diagnostics message");
    assert_eq!(diag.status[0].name, "talker: loop");
    assert_eq!(diag.status[0].level, 1);
    assert_eq!(diag.status[0].values[0].value, "2");
}
