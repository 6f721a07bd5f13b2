//! `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` keeps a node's DDS traffic on loopback.
//!
//! The test runs in its own namespace holding a second interface (a veth pair, both ends inside
//! the namespace, so nothing can leave it) and counts the packets sent on that interface: none
//! from a node restricted by the variable, while an unrestricted participant sends discovery
//! there at once (which shows that the count would see leaked traffic).

mod common;

use limbact_msgs::sensor_msgs::JointState;
use limbact_ros::args::RosArgs;
use limbact_ros::env::DdsEnv;
use limbact_ros::qos::TopicQos;
use limbact_ros::spec::ParamSpecSet;
use limbact_ros::RosNode;
use std::time::{Duration, Instant};

const SETUP: &[&[&str]] = &[
    // no IPv6: its neighbour discovery would add packets of its own
    &["sysctl", "-qw", "net.ipv6.conf.all.disable_ipv6=1"],
    &["sysctl", "-qw", "net.ipv6.conf.default.disable_ipv6=1"],
    &[
        "ip", "link", "add", "v0", "type", "veth", "peer", "name", "v1",
    ],
    &["ip", "addr", "add", "10.77.0.1/24", "dev", "v0"],
    &["ip", "link", "set", "v0", "multicast", "on"],
    &["ip", "link", "set", "v0", "up"],
    &["ip", "link", "set", "v1", "up"],
];

fn tx_packets() -> u64 {
    let text = std::fs::read_to_string("/sys/class/net/v0/statistics/tx_packets")
        .expect("v0 exists in the test namespace");
    text.trim().parse().expect("a packet count")
}

/// Runs `run` every 20 ms for `period`.
fn keep_running(period: Duration, mut run: impl FnMut()) {
    let start = Instant::now();
    while start.elapsed() < period {
        run();
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn localhost_range_sends_nothing_on_other_interfaces() {
    if !common::isolate_with("localhost_range_sends_nothing_on_other_interfaces", SETUP) {
        return;
    }
    let env = DdsEnv::from_lookup(|k| {
        (k == "ROS_AUTOMATIC_DISCOVERY_RANGE").then(|| "LOCALHOST".to_string())
    })
    .expect("env");
    assert!(env.localhost_only());
    std::thread::sleep(Duration::from_millis(300)); // let the interfaces settle
    let before = tx_packets(); // counted from before the participant exists
    let (args, _) = RosArgs::parse(Vec::<String>::new()).expect("args");
    let mut node = RosNode::new(
        "quiet",
        "/",
        ParamSpecSet::new(),
        args,
        DdsEnv {
            domain_id: 51,
            ..env
        },
    )
    .expect("node");
    let publisher = node
        .publisher::<JointState>("joint_states", TopicQos::StatePublisher)
        .expect("publisher");
    keep_running(Duration::from_secs(3), || {
        let _ = publisher.publish(JointState {
            name: vec!["elbow".into()],
            position: vec![0.1],
            ..Default::default()
        });
        node.logger().debug("tick");
    });
    let restricted = tx_packets() - before;
    assert_eq!(
        restricted, 0,
        "a LOCALHOST node sent {restricted} packets on v0"
    );
    drop(publisher);
    drop(node);

    // control: without the restriction the same count sees discovery traffic on v0
    let before = tx_packets();
    let open = DdsEnv::from_lookup(|_| None)
        .expect("env")
        .build_participant()
        .expect("participant");
    keep_running(Duration::from_secs(3), || {});
    let leaked = tx_packets() - before;
    drop(open);
    assert!(
        leaked > 0,
        "the unrestricted participant should have sent discovery on v0 (the check would be blind)"
    );
}

#[test]
fn ros_localhost_only_is_honoured_too() {
    if !common::isolate_with("ros_localhost_only_is_honoured_too", SETUP) {
        return;
    }
    let env =
        DdsEnv::from_lookup(|k| (k == "ROS_LOCALHOST_ONLY").then(|| "1".to_string())).expect("env");
    std::thread::sleep(Duration::from_millis(300));
    let before = tx_packets();
    let dp = DdsEnv {
        domain_id: 52,
        ..env
    }
    .build_participant()
    .expect("participant");
    keep_running(Duration::from_secs(2), || {});
    assert_eq!(tx_packets() - before, 0);
    drop(dp);
}
