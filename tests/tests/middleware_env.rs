//! What every node executable does with the middleware variables it cannot honour (decision 0025):
//! `RMW_IMPLEMENTATION=rmw_zenoh_cpp` is refused before any participant is made (the node exits
//! with a status other than 0 and says why), `ROS_STATIC_PEERS` starts the node with a warning.

use limbact_tests::deadline::run_with_deadline;
use limbact_tests::graph::{node_exe, params_file};
use limbact_tests::{isolate, Graph};
use std::process::Command;
use std::time::Duration;

/// Every executable that hosts a node, with the arguments it needs to get as far as its node.
fn every_node_program() -> Vec<(&'static str, Vec<String>)> {
    let out = std::env::temp_dir().join(format!("limbact-mwenv-{}", std::process::id()));
    let ros = |exe: &str| {
        vec![
            "--ros-args".into(),
            "--params-file".into(),
            params_file(exe),
        ]
    };
    vec![
        ("plant_sim", ros("plant_sim.yaml")),
        ("torque_controller", ros("torque_controller.yaml")),
        ("position_controller", ros("position_controller.yaml")),
        ("diagnostic_controller", ros("diagnostic_controller.yaml")),
        ("joint_driver", ros("joint_driver.yaml")),
        ("scenario", {
            let mut v = vec!["--out".into(), out.display().to_string(), "--quick".into()];
            for f in [
                "plant_sim.yaml",
                "torque_controller.yaml",
                "position_controller.yaml",
            ] {
                v.push("--params".into());
                v.push(params_file(f));
            }
            v
        }),
        (
            "limbact_container",
            vec![
                "--nodes".into(),
                "plant_sim,torque_controller,position_controller".into(),
            ],
        ),
    ]
}

#[test]
fn every_node_refuses_rmw_zenoh_and_says_why() {
    // inside a loopback-only namespace: a node that did not refuse would start DDS
    if !isolate("every_node_refuses_rmw_zenoh_and_says_why") {
        return;
    }
    for (exe, args) in every_node_program() {
        let done = run_with_deadline(
            Command::new(node_exe(exe))
                .args(&args)
                .env("RMW_IMPLEMENTATION", "rmw_zenoh_cpp"),
            Duration::from_secs(30),
        )
        .unwrap_or_else(|e| panic!("{exe} did not refuse rmw_zenoh_cpp: {e}"));
        assert!(
            !done.status.success(),
            "{exe} ran with RMW_IMPLEMENTATION=rmw_zenoh_cpp: {}",
            done.stderr
        );
        assert!(
            done.stderr.contains("RMW_IMPLEMENTATION='rmw_zenoh_cpp'")
                && done.stderr.contains("0025"),
            "{exe}: {}",
            done.stderr
        );
    }
}

#[test]
fn a_node_warns_that_ros_static_peers_is_not_honoured() {
    if !isolate("a_node_warns_that_ros_static_peers_is_not_honoured") {
        return;
    }
    std::env::set_var("ROS_STATIC_PEERS", "10.232.0.2;robot-pc");
    std::env::set_var("RMW_IMPLEMENTATION", "rmw_cyclonedds_cpp");
    let mut graph = Graph::new("static-peers");
    graph.start_node("plant_sim", "/t", &[]);
    let warning = "ROS_STATIC_PEERS=10.232.0.2;robot-pc is not honoured";
    assert!(
        graph.wait_for_log(0, warning, Duration::from_secs(30)),
        "no '{warning}' in the log:\n{}",
        graph.logs()
    );
    // and it runs (a DDS rmw name is DDS)
    graph.check_alive().unwrap();
}
