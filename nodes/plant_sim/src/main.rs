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

use limbact_hydraulics::PlantParams;
use limbact_node::runner;
use limbact_node::spec::{spec_for, FieldMeta};
use limbact_node::time_mode_spec;
use limbact_ros::spec::{ParamSpec, ParamSpecSet};
use limbact_safety::GuardParams;
use std::process::ExitCode;

fn spec() -> Result<ParamSpecSet, String> {
    let mut extra =
        limbact_node::spec::group_specs("safety", &GuardParams::default(), &FieldMeta::default())?;
    extra.push(ParamSpec::bool("autostart", true).read_only().describe("configure and activate (arm) at start and re-arm on ~/reset; false: wait for `ros2 lifecycle set … activate`"));
    let set = spec_for(
        &PlantParams::default(),
        vec![
            time_mode_spec(),
            limbact_node::realtime::thread_priority_spec(),
            ParamSpec::double("period_s", 1.0e-3).unit("s").range(1.0e-4, 0.1).read_only().describe("controller period T: one state sample per period"),
            ParamSpec::string("joint_prefix", "elbow_").read_only().describe("joint names in joint_states are <prefix>actuator and <prefix>load"),
            ParamSpec::double("lockstep_republish_s", 0.05)
                .unit("s")
                .range(0.001, 10.0)
                .live()
                .describe("lockstep: while waiting for the current period's command, re-publish the state this often"),
        ]
        .into_iter()
        .chain(extra)
        .collect(),
        |p: &PlantParams| p.validate().map_err(|e| e.to_string()),
    )?;
    Ok(set.rule("safety limits consistent", |v| {
        v.deserialize_group::<GuardParams>("safety")?
            .validate()
            .map_err(|e| e.to_string())
    }))
}

fn main() -> ExitCode {
    runner::exit_code("plant_sim", runner::run_plant(spec()))
}
