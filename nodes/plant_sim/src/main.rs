//! `plant_sim`: the simulated hydraulic elbow as a ROS 2 node.
//!
//! ```text
//! plant_sim --ros-args --params-file params/plant_sim.yaml [-r __ns:=/elbow] [-p time_mode:=realtime]
//! ```
//!
//! Publishes `joint_states`, `chamber_a/pressure`, `chamber_b/pressure`, `supply/pressure`,
//! `hydraulic_state` (true internal state, for recording) and, in lockstep, `/clock`; takes
//! `valve_command`; serves `~/reset`. In lockstep it advances one period only when the
//! `valve_command` stamped with the current period has arrived (re-publishing the current state while
//! it waits, so a late subscriber or a lost sample cannot stall the graph); in realtime it ticks at
//! 1/period on the wall clock, applies the latest command and reports the state-to-command latency and
//! missed periods on `/diagnostics`.
//!
//! Safety (docs/decisions/0007-safe-state.md): every command goes through the actuator guard of
//! `limbact_safety` (stamp age against the plant's clock, limits, latched faults, e-stop). The node is
//! a managed (lifecycle) node: `active` = armed; any other state, a latched fault or the latched
//! `estop` topic (std_msgs/Bool, transient local) applies the safe state u = 0 V. `~/reset` returns the
//! plant to its initial state, clears a latched fault (once the e-stop is released) and, with
//! `autostart`, re-arms; commands stamped before the re-arm are never applied.

use limbact_node::runner;
use std::process::ExitCode;

fn main() -> ExitCode {
    runner::exit_code("plant_sim", runner::run_plant(plant_sim::spec()))
}
