//! The node-graph benchmark (`benches/graph.rs`, built also as the example `graph_bench`) runs in
//! quick mode and prints every figure with its baseline. No timing assertions: the numbers belong to
//! the benchmark, not to the tests.

use limbact_tests::deadline::{run_with_deadline, Finished};
use limbact_tests::graph::bin_dir;
use limbact_tests::isolate;
use std::process::Command;
use std::time::Duration;

/// The quick benchmark takes about a minute here; five times that means it stalled
/// (`LIMBACT_BENCH_SMOKE_DEADLINE_S` sets another, for a slower machine).
fn deadline() -> Duration {
    std::env::var("LIMBACT_BENCH_SMOKE_DEADLINE_S")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s > 0.0)
        .map_or(Duration::from_secs(300), Duration::from_secs_f64)
}

/// Runs the quick benchmark under [`deadline`]; returns what it printed and whether it ran on the
/// normal scheduler only. A stall is reported in full (every thread's state, scheduling policy
/// and stack, and what the benchmark had printed) and the benchmark is run once more, with
/// `--priority 0` so that the second run also tells whether real-time scheduling was the cause. One
/// CI run stalled in this test and the stall has not been reproduced since (docs/benchmarks.md,
/// "Stalls"). A second stall fails the test; a benchmark that ends with an error is not retried.
fn run_quick_benchmark(exe: &std::path::Path) -> (Finished, bool) {
    let attempt = |extra: &[&str]| {
        run_with_deadline(
            Command::new(exe)
                .env("LIMBACT_BENCH_QUICK", "1")
                .args(extra),
            deadline(),
        )
    };
    match attempt(&[]) {
        Ok(done) => (done, false),
        Err(stalled) => {
            // the test runs with --nocapture inside its namespace: this reaches the CI log
            eprintln!(
                "STALL of graph_bench (first run); running it once more with --priority 0:\n{stalled}"
            );
            let done = attempt(&["--priority", "0"])
                .unwrap_or_else(|again| panic!("graph_bench stalled twice: {again}"));
            eprintln!("graph_bench with --priority 0 ended: {}", done.status);
            (done, true)
        }
    }
}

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
    let (out, normal_scheduler_only) = run_quick_benchmark(&exe);
    let (stdout, stderr) = (&out.stdout, &out.stderr);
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
        "lockstep cascade as 3 processes + recorder",
        "lockstep cascade in limbact_container",
    ] {
        assert!(
            stdout.contains(figure),
            "'{figure}' missing from the benchmark output:\n{stdout}\n{stderr}"
        );
    }
    // every row has a baseline column and no part failed
    assert!(!stdout.contains("FAILED"), "{stdout}\n{stderr}");
    // the extra subscribers of part 5 really received the streams (a QoS mismatch would leave
    // them empty and the figure meaningless); on a loaded VM a starved observer process takes
    // fewer than the 1000/s published (95/s seen at load 12), so the bar is "clearly not empty"
    for took in stdout.split("each subscription took ").skip(1) {
        let rate: f64 = took
            .split_whitespace()
            .next()
            .and_then(|n| n.parse().ok())
            .unwrap_or(0.0);
        assert!(
            rate > 10.0,
            "an extra subscriber took {rate} joint_states/s:\n{stdout}"
        );
        let valve: f64 = took
            .split(", ")
            .nth(1)
            .and_then(|v| v.split_whitespace().next())
            .and_then(|n| n.parse().ok())
            .unwrap_or(0.0);
        assert!(
            valve > 10.0,
            "an extra subscriber took {valve} valve_command/s:\n{stdout}"
        );
    }
    // two layouts on SCHED_FIFO and one on the normal scheduler; two in all with --priority 0
    assert_eq!(
        stdout.matches("each subscription took ").count(),
        if normal_scheduler_only { 2 } else { 3 },
        "{stdout}"
    );
    assert!(stdout.contains("| part | figure | measured | baseline (same run) | target |"));
}
