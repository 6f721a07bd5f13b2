//! `position_controller`: position control of q_load as a ROS 2 node.
//!
//! ```text
//! position_controller --ros-args --params-file params/position_controller.yaml [-r __ns:=/elbow] [-p mode:=seha_pi]
//! ```
//!
//! Takes `joint_states` and `position_reference`; publishes `torque_reference` (cascade modes, into
//! the torque controller) or, for the paper's direct SEHA PI (`mode: seha_pi`), `valve_command`,
//! stamped with the state it answers, and its loop state on `~/state`. Gains are live parameters.
//! Reads `torque_controller/state` for the torque loop's saturation (anti-windup across the
//! cascade, decision 0013).

use limbact_control::PositionControllerParams;
use limbact_cores::controller::{position_gate_defaults, PositionLaw};
use limbact_node::runner;
use limbact_node::spec::{spec_for, FieldMeta};
use limbact_node::time_mode_spec;
use limbact_ros::spec::{ParamSpec, ParamSpecSet};
use limbact_safety::GateParams;
use std::process::ExitCode;

fn spec() -> Result<ParamSpecSet, String> {
    let set = spec_for(
        &PositionControllerParams::default(),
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
            &FieldMeta::default().leaf("rearm_window", FieldMeta::default().with_unit("rad")),
        )?)
        .collect(),
        |p: &PositionControllerParams| p.validate().map_err(|e| e.to_string()),
    )?;
    Ok(set.rule("safety parameters consistent", |v| {
        v.deserialize_group::<GateParams>("safety")?
            .validate()
            .map_err(|e| e.to_string())
    }))
}

fn main() -> ExitCode {
    let result = runner::run_controller::<PositionLaw>(spec());
    runner::exit_code("position_controller", result)
}
