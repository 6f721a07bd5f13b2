//! `limbact_interfaces`: the project's own messages. The ROS IDL is in
//! `msgs/limbact_interfaces/msg/*.msg`; a test checks that these structs have the same fields, in
//! the same order, with the same types. Units are SI and are part of each field name.

use crate::std_msgs::Header;
use serde::{Deserialize, Serialize};

/// `limbact_interfaces/msg/ValveCommand`: servo-valve command voltage.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ValveCommand {
    pub header: Header,
    /// Valve command, V.
    pub u_v: f64,
}

/// `limbact_interfaces/msg/TorqueReference`: joint torque set-point.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TorqueReference {
    pub header: Header,
    /// N·m.
    pub torque_nm: f64,
    /// N·m/s, time derivative of the set-point (0 when unknown); used by feed-forward.
    pub torque_rate_nm_s: f64,
}

/// `limbact_interfaces/msg/PositionReference`: joint position set-point with its derivatives.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PositionReference {
    pub header: Header,
    pub position_rad: f64,
    pub velocity_rad_s: f64,
    pub acceleration_rad_s2: f64,
}

/// `limbact_interfaces/msg/HydraulicState`: the plant's internal state, one sample.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct HydraulicState {
    pub header: Header,
    pub spool_position_m: f64,
    pub spool_velocity_m_s: f64,
    /// Flow through the valve into chamber A, m³/s (negative = out of A).
    pub valve_flow_a_m3_s: f64,
    /// Flow through the valve into chamber B, m³/s (negative = out of B).
    pub valve_flow_b_m3_s: f64,
    pub valve_port_pressure_a_pa: f64,
    pub valve_port_pressure_b_pa: f64,
    pub chamber_pressure_a_pa: f64,
    pub chamber_pressure_b_pa: f64,
    pub supply_pressure_pa: f64,
    pub actuator_torque_nm: f64,
    pub spring_torque_nm: f64,
    /// The valve command the plant applied in this step, V.
    pub valve_command_v: f64,
}

/// `limbact_interfaces/msg/ControllerState`: one controller step, with the contribution of each
/// term so that every log shows why the output is what it is. Values are in the unit of the
/// controlled quantity (N·m for torque, rad for position); `output` in the unit of the command (V).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ControllerState {
    pub header: Header,
    /// Controller mode, e.g. `pi`, `pid`, `seha`, `mb`, `idle`.
    pub mode: String,
    pub reference: f64,
    pub feedback: f64,
    /// reference − feedback.
    pub error: f64,
    pub p_term: f64,
    pub i_term: f64,
    pub d_term: f64,
    pub feedforward: f64,
    /// Command after saturation.
    pub output: f64,
    /// True when the output was clamped in this step.
    pub saturated: bool,
}

crate::ros_message! {
    ValveCommand => "limbact_interfaces/msg/ValveCommand",
    TorqueReference => "limbact_interfaces/msg/TorqueReference",
    PositionReference => "limbact_interfaces/msg/PositionReference",
    HydraulicState => "limbact_interfaces/msg/HydraulicState",
    ControllerState => "limbact_interfaces/msg/ControllerState",
}
