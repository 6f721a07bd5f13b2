//! `joint_driver`: the real elbow over EtherCAT, with `plant_sim`'s ROS contract (realtime only).
//!
//! ```text
//! joint_driver --ros-args --params-file params/joint_driver.yaml -r __ns:=/elbow -p interface:=eth1
//! ```
//!
//! Publishes `joint_states`, `chamber_a/pressure`, `chamber_b/pressure`, `supply/pressure`,
//! `hydraulic_state` (what is measured; NaN for what the bus does not carry) each 1 kHz cycle; takes
//! `valve_command` and the latched `estop`; serves `~/reset` and the lifecycle services; the
//! `safety.*` parameters feed the same `ActuatorGuard` as the simulator. The bus layout is the
//! read-only `bus.*` group (docs/decisions/0009). Lifecycle: configure = open the interface, scan,
//! compare identities, map the PDOs; activate = OP and arm; deactivate, a fault and shutdown =
//! 0 V and enable off first, then leave OP. A wrong working counter, a lost or late frame, or a
//! SubDevice out of OP latches a bus fault (0 V, enable off from the next frame), counted on
//! `/diagnostics`; `~/reset` re-scans and re-arms.

use std::process::ExitCode;

fn main() -> ExitCode {
    match joint_driver::node::run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("joint_driver: {e:#}");
            ExitCode::FAILURE
        }
    }
}
