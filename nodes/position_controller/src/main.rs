//! `position_controller`: position control of q_load as a ROS 2 node.
//!
//! ```text
//! position_controller --ros-args --params-file params/position_controller.yaml [-r __ns:=/elbow] [-p mode:=seha_pi]
//! ```
//!
//! Takes `joint_states` and `position_reference`; publishes `torque_reference` (cascade modes, into
//! the torque controller) or, for the paper's direct SEHA PI (`mode: seha_pi`), `valve_command`,
//! stamped with the state it answers, and its loop state on `~/state`. Gains are live parameters.

use limbact_control::PositionControllerParams;
use limbact_cores::controller::{position_gate_defaults, PositionLaw};
use limbact_node::runner;
use limbact_node::spec::{doc, spec_for, Change, Doc};
use limbact_node::time_mode_spec;
use limbact_ros::spec::{ParamSpec, ParamSpecSet};
use limbact_safety::GateParams;
use std::process::ExitCode;

const DOCS: &[Doc] = &[
    doc("mode", "seha_pi (the paper's PI to the valve), seha_cascade, mb_cascade (into the torque controller) or a mode beyond the paper (docs/); a switch resets the integrator", Change::Live),
    doc("period_s", "controller period T", Change::ReadOnly),
    doc("seha_pi.", "direct SEHA PI (V per rad of error)", Change::Live),
    doc("seha_cascade.", "PID giving the SEHA torque reference (N·m per rad)", Change::Live),
    doc("mb_cascade.", "PI (+ D on the measurement) giving the MB torque reference (N·m per rad)", Change::Live),
];

const SAFETY_DOCS: &[Doc] = &[
    doc("safety.command_timeout_s", "a reference older than this (its stamp against the state's) is not followed: safe output, integrators cleared", Change::Live),
    doc("safety.rearm_window", "after start, reset, timeout or e-stop: the first reference followed must be within this of the measured value (rad)", Change::Live),
];

fn spec() -> Result<ParamSpecSet, String> {
    let aw: &[&str] = &["none", "conditional_integration", "back_calculation"];
    let set = spec_for(
        &PositionControllerParams::default(),
        DOCS,
        &[
            ("seha_pi.antiwindup_strategy", aw),
            ("seha_cascade.antiwindup_strategy", aw),
            ("mb_cascade.antiwindup_strategy", aw),
        ],
        vec![
            time_mode_spec(),
            limbact_node::realtime::thread_priority_spec(),
            ParamSpec::string("joint_prefix", "elbow_")
                .read_only()
                .describe("expected joint names: <prefix>actuator, <prefix>load"),
        ]
        .into_iter()
        .chain(limbact_node::spec::group_specs(
            "safety",
            &position_gate_defaults(),
            SAFETY_DOCS,
        )?)
        .collect(),
        |p: &PositionControllerParams| p.validate().map_err(|e| e.to_string()),
    )?;
    Ok(set.rule("safety parameters consistent", |v| {
        v.deserialize_group::<GateParams>("safety")?.validate()
    }))
}

fn main() -> ExitCode {
    let result = runner::run_controller::<PositionLaw>(spec());
    runner::exit_code("position_controller", result)
}
