//! `torque_controller`: the SEHA torque PI or the model-based controller (eqs. 17–19) as a ROS 2 node.
//!
//! ```text
//! torque_controller --ros-args --params-file params/torque_controller.yaml [-r __ns:=/elbow] [-p mode:=seha_pi]
//! ```
//!
//! Takes `joint_states`, `chamber_a/pressure`, `chamber_b/pressure` and `torque_reference`; publishes
//! `valve_command` stamped with the state it answers, and its loop state on `~/state`
//! (`limbact_interfaces/TorqueControllerState`). Gains and the MB model are live parameters (`ros2 param set`
//! takes effect at the next sample; a mode switch resets the integrators). In lockstep it acts on a
//! period only when every input carries that period's stamp; in realtime on each `joint_states` with
//! the latest reference.

use limbact_control::TorqueControllerParams;
use limbact_cores::controller::{torque_gate_defaults, TorqueLaw};
use limbact_node::runner;
use limbact_node::spec::{spec_for, FieldMeta};
use limbact_node::time_mode_spec;
use limbact_ros::spec::{ParamSpec, ParamSpecSet};
use limbact_safety::GateParams;
use std::process::ExitCode;

fn spec() -> Result<ParamSpecSet, String> {
    let set = spec_for(
        &TorqueControllerParams::default(),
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
            &FieldMeta::default().leaf("rearm_window", FieldMeta::default().with_unit("N·m")),
        )?)
        .collect(),
        |p: &TorqueControllerParams| p.validate().map_err(|e| e.to_string()),
    )?;
    Ok(set.rule("safety parameters consistent", |v| {
        v.deserialize_group::<GateParams>("safety")?
            .validate()
            .map_err(|e| e.to_string())
    }))
}

fn main() -> ExitCode {
    let result = runner::run_controller::<TorqueLaw>(spec());
    runner::exit_code("torque_controller", result)
}
