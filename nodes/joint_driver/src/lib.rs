//! `joint_driver`: the EtherCAT hardware driver of the elbow (issue 14, docs/decisions/0009).
//! `bus` is the ethercrab MainDevice side; `core` the per-cycle behaviour without DDS.

pub mod bus;
pub mod core;
pub mod socket;
