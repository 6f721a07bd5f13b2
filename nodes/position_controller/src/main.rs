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
//! cascade, decision 0013). Also a joint trajectory controller: `~/follow_joint_trajectory`,
//! `~/joint_trajectory`, `~/joint_commands`, `~/controller_state`, `~/query_state` (decision 0024).

use limbact_cores::controller::PositionLaw;
use limbact_node::runner;
use std::process::ExitCode;

fn main() -> ExitCode {
    runner::exit_code(
        "position_controller",
        runner::run_controller_with::<PositionLaw>(
            position_controller::spec(),
            position_controller::companion(),
        ),
    )
}
