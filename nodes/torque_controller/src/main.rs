//! `torque_controller`: the SEHA torque PI or the model-based controller (eqs. 17–19) as a ROS 2 node.
//!
//! ```text
//! torque_controller --ros-args --params-file params/torque_controller.yaml [-r __ns:=/elbow] [-p mode:=seha_pi]
//! ```
//!
//! Takes `joint_states`, `chamber_a/pressure`, `chamber_b/pressure` and `torque_reference`; publishes
//! `valve_command` stamped with the state it answers, and its loop state on `~/state`
//! (`limbact_interfaces/ControllerState`). Gains and the MB model are live parameters (`ros2 param set`
//! takes effect at the next sample; a mode switch resets the integrators). In lockstep it acts on a
//! period only when every input carries that period's stamp; in realtime on each `joint_states` with
//! the latest reference.

use limbact_control::TorqueControllerParams;
use limbact_cores::controller::{torque_gate_defaults, TorqueLaw};
use limbact_node::runner;
use limbact_node::spec::{doc, spec_for, Change, Doc};
use limbact_node::time_mode_spec;
use limbact_ros::spec::{ParamSpec, ParamSpecSet};
use limbact_safety::GateParams;
use std::process::ExitCode;

const DOCS: &[Doc] = &[
    doc("mode", "seha_pi (PI on the spring torque, Fig. 3), mb (model-based, eq. 19) or a mode beyond the paper (docs/); a switch resets the integrators", Change::Live),
    doc("period_s", "controller period T", Change::ReadOnly),
    doc("seha_pi.", "SEHA torque PI (V per N·m of error)", Change::Live),
    doc("mb.pressure_pi.", "MB: PI of Fig. 4 on ΔP giving the ΔṖ demand (p 1/s, i 1/s², clamps Pa/s)", Change::Live),
    doc("mb.reference_rate_feedforward", "MB: weight of the reference rate ΔṖ_r added to the ΔṖ demand (0 = the paper)", Change::Live),
    doc("mb.velocity_filter_time_constant_s", "MB: filter on the velocity of the 2·V_r·q̇ term", Change::Live),
    doc("mb.model.", "MB: the controller's own plant model", Change::Live),
];

const SAFETY_DOCS: &[Doc] = &[
    doc("safety.command_timeout_s", "a reference older than this (its stamp against the state's) is not followed: safe output, integrators cleared", Change::Live),
    doc("safety.rearm_window", "after start, reset, timeout or e-stop: the first reference followed must be within this of the measured value (N·m)", Change::Live),
];

fn spec() -> Result<ParamSpecSet, String> {
    let set = spec_for(
        &TorqueControllerParams::default(),
        DOCS,
        &[
            (
                "seha_pi.antiwindup_strategy",
                &["none", "conditional_integration", "back_calculation"],
            ),
            (
                "mb.pressure_pi.antiwindup_strategy",
                &["none", "conditional_integration", "back_calculation"],
            ),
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
            &torque_gate_defaults(),
            SAFETY_DOCS,
        )?)
        .collect(),
        |p: &TorqueControllerParams| p.validate().map_err(|e| e.to_string()),
    )?;
    Ok(set.rule("safety parameters consistent", |v| {
        v.deserialize_group::<GateParams>("safety")?.validate()
    }))
}

fn main() -> ExitCode {
    let result = runner::run_controller::<TorqueLaw>(spec());
    runner::exit_code("torque_controller", result)
}
