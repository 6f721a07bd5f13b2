//! `sensor_msgs`: JointState and FluidPressure.

use crate::std_msgs::Header;
use serde::{Deserialize, Serialize};

/// `sensor_msgs/msg/JointState`: positions in rad (or m), velocities in rad/s (or m/s), efforts
/// in N·m (or N); each array is either empty or as long as `name`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

/// `sensor_msgs/msg/FluidPressure`: absolute pressure in Pa, variance in Pa² (0 = unknown).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FluidPressure {
    pub header: Header,
    pub fluid_pressure: f64,
    pub variance: f64,
}

crate::ros_message! {
    JointState => "sensor_msgs/msg/JointState",
    FluidPressure => "sensor_msgs/msg/FluidPressure",
}
