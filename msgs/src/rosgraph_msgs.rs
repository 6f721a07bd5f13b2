//! `rosgraph_msgs`: the simulation clock published on `/clock`.

use crate::builtin_interfaces::Time;
use serde::{Deserialize, Serialize};

/// `rosgraph_msgs/msg/Clock`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    pub clock: Time,
}

crate::ros_message! {
    Clock => "rosgraph_msgs/msg/Clock",
}
