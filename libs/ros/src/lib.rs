//! ROS 2 glue shared by every limbact node (on ros2-client 0.12 / rustdds 0.15).
//!
//! * [`RosNode`] ([`node`]): builds a node from the command line and the environment.
//! * [`args`]: `--ros-args` parsing with rcl's rules.
//! * [`names`]: name validation, expansion (`~/`, relative) and remapping.
//! * [`spec`]: the declarative parameter spec (declaration, validation, describe, docs);
//!   [`params`]: the live parameters of a node and the six parameter services' logic.
//! * [`services`]: services answering both Fast-DDS-style and rmw_cyclonedds-style requests.
//! * [`env`]: `ROS_DOMAIN_ID`, `ROS_AUTOMATIC_DISCOVERY_RANGE`, `ROS_LOCALHOST_ONLY`.
//! * [`security`]: DDS Security from `ROS_SECURITY_*` and `--enclave` (SROS2 enclaves).
//! * [`qos`]: the project's QoS table. [`clock`]: `/clock` and `use_sim_time`.
//! * [`participant`]: one DDS participant for the nodes hosted in one process.
//! * [`rosout`]: logging to `/rosout`. [`diagnostics`]: `/diagnostics` helper.
pub mod args;
pub mod clock;
pub mod convert;
pub mod diagnostics;
pub mod discovery;
pub mod env;
pub mod names;
pub mod node;
pub mod params;
pub mod participant;
pub mod qos;
pub mod rosout;
pub mod security;
pub mod services;
pub mod spec;
pub mod wire;

pub use limbact_msgs as msgs;
pub use node::{NodeError, ReaderWatch, RosNode};
