//! `joint_driver`: the EtherCAT hardware driver of the elbow (issue 14, docs/decisions/0009).
//! `bus` is the ethercrab MainDevice side; `core` the per-cycle behaviour without DDS; `cycle` the
//! 1 kHz thread around them; `spec` the parameters; `outputs` a reading on the state topics; `node` the ROS side (what
//! `main.rs` runs).

pub mod bus;
pub mod core;
pub mod cycle;
mod error;
pub mod node;
pub mod outputs;
pub mod socket;
pub mod spec;
pub mod status;
