//! `diagnostic_controller`: the diagnostic measurement's controller (issue 16) as a ROS 2 node.
//!
//! ```text
//! diagnostic_controller --ros-args --params-file params/diagnostic_controller.yaml [-r __ns:=/elbow] [-p family:=seha]
//! ```
//!
//! Takes `joint_states`, `chamber_a/pressure`, `chamber_b/pressure`, `interaction_torque` (the cuff
//! sensor of the plant's `load: arm`) and `diagnostic_command` (transparent, or a position to track
//! with its point τ_lead ahead); publishes `valve_command` stamped with the state it answers and its
//! state on `~/state` (`limbact_interfaces/DiagnosticControllerState`). The outer laws and the
//! family's torque loop are `limbact_control::DiagnosticController`, the same code as the
//! in-process study (`limbact-sim diagnostic`). Same gate, e-stop, `~/reset`, lockstep and realtime
//! behaviour as the other controllers: without a `diagnostic_command` of the period it never
//! answers, so it runs next to torque_controller and position_controller without a conflict.

use limbact_control::DiagnosticControllerParams;
use limbact_cores::controller::position_gate_defaults;
use limbact_cores::diagnostic::DiagnosticLaw;
use limbact_node::runner;
use limbact_node::spec::{spec_for, FieldMeta};
use limbact_node::time_mode_spec;
use limbact_ros::spec::{ParamSpec, ParamSpecSet};
use limbact_safety::GateParams;
use std::process::ExitCode;

fn spec() -> Result<ParamSpecSet, String> {
    let set = spec_for(
        &DiagnosticControllerParams::default(),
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
        |p: &DiagnosticControllerParams| p.validate().map_err(|e| e.to_string()),
    )?;
    Ok(set.rule("safety parameters consistent", |v| {
        v.deserialize_group::<GateParams>("safety")?
            .validate()
            .map_err(|e| e.to_string())
    }))
}

fn main() -> ExitCode {
    let result = runner::run_controller::<DiagnosticLaw>(spec());
    runner::exit_code("diagnostic_controller", result)
}
