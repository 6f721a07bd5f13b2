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

use limbact_cores::controller::TorqueLaw;
use limbact_node::runner;
use std::process::ExitCode;

fn main() -> ExitCode {
    runner::exit_code(
        "torque_controller",
        runner::run_controller::<TorqueLaw>(torque_controller::spec()),
    )
}
