//! The parameters of `diagnostic_controller`, shared by its `main.rs` and the container
//! (`limbact_container`), which hosts the same node.

use limbact_control::DiagnosticControllerParams;
use limbact_cores::controller::position_gate_defaults;
use limbact_node::spec::SpecError;
use limbact_ros::spec::ParamSpecSet;

/// The node's parameter spec (with its validation rules): its reference is a position.
pub fn spec() -> Result<ParamSpecSet, SpecError> {
    limbact_node::spec::controller_spec(
        &DiagnosticControllerParams::default(),
        &position_gate_defaults(),
        "rad",
        |p: &DiagnosticControllerParams| p.validate(),
    )
}
