//! The parameters of `torque_controller`, shared by its `main.rs` and the container
//! (`limbact_container`), which hosts the same node.

use limbact_control::TorqueControllerParams;
use limbact_cores::controller::torque_gate_defaults;
use limbact_node::spec::SpecError;
use limbact_ros::spec::ParamSpecSet;

/// The node's parameter spec (with its validation rules).
pub fn spec() -> Result<ParamSpecSet, SpecError> {
    limbact_node::spec::controller_spec(
        &TorqueControllerParams::default(),
        &torque_gate_defaults(),
        "N·m",
        |p: &TorqueControllerParams| p.validate(),
    )
}
