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

use limbact_cores::diagnostic::DiagnosticLaw;
use limbact_node::runner;
use std::process::ExitCode;

fn main() -> ExitCode {
    runner::exit_code(
        "diagnostic_controller",
        runner::run_controller::<DiagnosticLaw>(diagnostic_controller::spec()),
    )
}
