//! Harness for process-level tests: keeps every DDS participant inside a loopback-only network
//! namespace, starts the real node executables, and gives the test a ROS node of its own (a probe)
//! that publishes references, records topics and calls services the way `ros2` and rclpy do.
//!
//! The node executables must be built first (`cargo build --release --workspace`, which
//! `scripts/test.sh` does); a missing one fails the test with that instruction.

pub mod deadline;
pub mod diagnostics_log;
pub mod ethercat;
pub mod follow;
pub mod graph;
pub mod hosts;
pub mod link;
pub mod lockstep;
pub mod loop_cpu;
pub mod managed;
pub mod netns;
pub mod observers;
pub mod probe;
pub mod security;
pub mod timer_baseline;

pub use graph::Graph;
pub use netns::{isolate, isolate_process, Isolation};
pub use probe::Probe;

/// The `signals.csv` of each run `ids` in a scenario's output folder `out` (`runs/<id>/`), as
/// `(id, text)`; panics naming a missing file.
pub fn run_signals(out: &std::path::Path, ids: &[&str]) -> Vec<(String, String)> {
    ids.iter()
        .map(|id| {
            let csv = out.join("runs").join(id).join("signals.csv");
            let text =
                std::fs::read_to_string(&csv).unwrap_or_else(|e| panic!("{}: {e}", csv.display()));
            (id.to_string(), text)
        })
        .collect()
}
