//! The parameters of `torque_controller`, shared by its `main.rs` and the container
//! (`limbact_container`), which hosts the same node.

use limbact_control::TorqueControllerParams;
use limbact_cores::controller::torque_gate_defaults;
use limbact_node::spec::{spec_for, FieldMeta};
use limbact_node::time_mode_spec;
use limbact_ros::spec::{ParamSpec, ParamSpecSet};
use limbact_safety::GateParams;

/// The node's parameter spec (with its validation rules).
pub fn spec() -> Result<ParamSpecSet, String> {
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
