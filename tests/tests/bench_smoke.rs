//! The node-graph benchmark (`benches/graph.rs`, built also as the example `graph_bench`) runs in
//! quick mode and prints every figure with its baseline. No timing assertions: the numbers belong to
//! the benchmark, not to the tests.

use limbact_system_tests::graph::bin_dir;
use limbact_system_tests::isolate;
use std::process::Command;

#[test]
fn the_graph_benchmark_runs_in_quick_mode_and_prints_every_figure() {
    if !isolate("the_graph_benchmark_runs_in_quick_mode_and_prints_every_figure") {
        return;
    }
    let exe = bin_dir().join("examples").join("graph_bench");
    assert!(
        exe.exists(),
        "{} not built: run `cargo build --release --workspace --bins --examples` first (scripts/test.sh does)",
        exe.display()
    );
    // inside this test's namespace the benchmark runs in place (it makes its own namespace only
    // when started outside one)
    let out = Command::new(&exe)
        .env("LIMBACT_BENCH_QUICK", "1")
        .output()
        .expect("run graph_bench");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "graph_bench failed ({}):\n{stdout}\n{stderr}",
        out.status
    );
    for figure in [
        "QUICK",
        "ping-pong reliable, flat out",
        "round trips/s",
        "ping-pong reliable, 1 kHz",
        "ping-pong best-effort reader, 1 kHz",
        "lockstep 3-node graph",
        "× real time",
        "realtime state-to-command latency (plant /diagnostics",
        "realtime state-to-command latency (probe",
        "realtime plant tick-to-tick interval",
        "realtime missed periods",
        "lockstep scaling, 1 joint",
        "lockstep scaling, 2 joints",
        "lockstep scaling, 4 joints",
        "memory plant_sim (realtime cascade",
        "memory torque_controller (realtime cascade",
        "memory position_controller (realtime cascade",
        "VmHWM",
        "10 extra subscribers on every topic: 10 subscriptions per topic in one observer participant",
        "10 extra subscribers on every topic: 10 observer participants",
        "plant SCHED_",
    ] {
        assert!(
            stdout.contains(figure),
            "'{figure}' missing from the benchmark output:\n{stdout}\n{stderr}"
        );
    }
    // every row has a baseline column and no part failed
    assert!(!stdout.contains("FAILED"), "{stdout}\n{stderr}");
    // the extra subscribers of part 5 really received the streams (a QoS mismatch would leave
    // them empty and the figure meaningless)
    for took in stdout.split("each subscription took ").skip(1) {
        let rate: f64 = took
            .split_whitespace()
            .next()
            .and_then(|n| n.parse().ok())
            .unwrap_or(0.0);
        assert!(
            rate > 100.0,
            "an extra subscriber took {rate} joint_states/s:\n{stdout}"
        );
        let valve: f64 = took
            .split(", ")
            .nth(1)
            .and_then(|v| v.split_whitespace().next())
            .and_then(|n| n.parse().ok())
            .unwrap_or(0.0);
        assert!(
            valve > 100.0,
            "an extra subscriber took {valve} valve_command/s:\n{stdout}"
        );
    }
    assert_eq!(
        stdout.matches("each subscription took ").count(),
        3,
        "{stdout}"
    );
    assert!(stdout.contains("| part | figure | measured | baseline (same run) | target |"));
}
