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

/// `limbact_interfaces/msg/HydraulicState`: the plant's internal state, one sample. Pressures are
/// gauge.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct HydraulicState {
    pub header: Header,
    pub spool_position_m: f64,
    pub spool_velocity_m_s: f64,
    /// Flow at the valve's port A into hose A (towards chamber A), m³/s (negative: from hose A back
    /// into the valve); Q_A of eq. 1. It reaches chamber A one hose delay L/c later (≈ 8 ms on the
    /// reference plant), smoothed by the hose: it is not the chamber's flow.
    pub valve_port_flow_a_m3_s: f64,
    /// Flow at the valve's port B into hose B (towards chamber B), m³/s (negative: from hose B back
    /// into the valve); −Q_B of eq. 2, which counts the flow out of line B. Like A, a port flow.
    pub valve_port_flow_b_m3_s: f64,
    pub valve_port_pressure_a_pa: f64,
    pub valve_port_pressure_b_pa: f64,
    pub chamber_pressure_a_pa: f64,
    pub chamber_pressure_b_pa: f64,
    pub supply_pressure_pa: f64,
    pub actuator_torque_nm: f64,
    pub spring_torque_nm: f64,
    /// The valve command the plant applied in this step, V.
    pub valve_command_v: f64,
    /// Lowest pressure anywhere in the circuit (every hose node and both chambers), Pa.
    pub min_pressure_pa: f64,
    /// `min_pressure_pa` is below the tank pressure: the oil would cavitate there, which the model
    /// does not represent, so the pressures of this sample are not physical.
    pub cavitation: bool,
}

/// `limbact_interfaces/msg/TorqueControllerState` (`torque_controller/state`): one step of the
/// torque loop with the contribution of each term. Every field has one unit, named in it, in every
/// mode; a field the running mode does not have is NaN (the SEHA PI has no pressure loop, the MB
/// modes no volt-valued PI terms). Decision 0011 (docs/decisions).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TorqueControllerState {
    pub header: Header,
    /// `seha_pi`, `mb` or `mb_feedforward`.
    pub mode: String,
    /// The torque reference the loop tracks in this step (`mb_feedforward`: the delayed one), N·m.
    pub torque_reference_nm: f64,
    /// The measured torque the mode closes on: k·(q_act − q_load) (`seha_pi`), V_r·(P_A − P_B)
    /// (MB modes), N·m.
    pub torque_feedback_nm: f64,
    /// torque_reference_nm − torque_feedback_nm, N·m.
    pub torque_error_nm: f64,
    /// MB modes: ΔP reference τ/V_r, measured P_A − P_B and their difference, Pa (eq. 17).
    pub pressure_difference_reference_pa: f64,
    pub pressure_difference_feedback_pa: f64,
    pub pressure_difference_error_pa: f64,
    /// MB modes: terms of the ΔṖ demand of the pressure PI (eqs. 17–18), Pa/s.
    pub p_term_pa_s: f64,
    pub i_term_pa_s: f64,
    pub feedforward_pa_s: f64,
    /// `seha_pi`: terms of the PI on the spring torque, V.
    pub p_term_v: f64,
    pub i_term_v: f64,
    /// The valve command sent, after saturation, V.
    pub valve_command_v: f64,
    /// True when the output was clamped in this step.
    pub saturated: bool,
    /// Which torque the loop could not deliver in this step: +1 more positive torque (valve command
    /// or ΔṖ demand at its upper limit, or the MB inverse flow-limited towards +), −1 more negative,
    /// 0 not saturated. The position controller holds its integrator against it (anti-windup across
    /// the cascade, decision 0013). Dimensionless.
    pub saturation_direction: f64,
}

/// `limbact_interfaces/msg/PositionControllerState` (`position_controller/state`): one step of the
/// position loop. Every field has one unit, named in it, in every mode; a field the running mode
/// does not have is NaN (the cascade modes send a torque reference, `seha_pi` a valve command).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PositionControllerState {
    pub header: Header,
    /// `seha_pi`, `seha_cascade`, `mb_cascade` or `mb_trajectory`.
    pub mode: String,
    /// The position reference the loop tracks in this step (`mb_trajectory`: the trajectory point
    /// it closes on), rad.
    pub position_reference_rad: f64,
    /// Measured q_load, rad.
    pub position_feedback_rad: f64,
    /// position_reference_rad − position_feedback_rad, rad.
    pub position_error_rad: f64,
    /// Cascade modes: the PID terms and the inverse-model feed-forward, N·m.
    pub p_term_nm: f64,
    pub i_term_nm: f64,
    pub d_term_nm: f64,
    pub feedforward_nm: f64,
    /// Cascade modes: the torque reference sent to the torque loop, after saturation, N·m.
    pub torque_reference_nm: f64,
    /// `seha_pi`: the PID terms, V.
    pub p_term_v: f64,
    pub i_term_v: f64,
    pub d_term_v: f64,
    /// `seha_pi`: the valve command sent, after saturation, V.
    pub valve_command_v: f64,
    /// True when the output was clamped in this step.
    pub saturated: bool,
}

/// `limbact_interfaces/msg/InteractionTorque` (`interaction_torque`): the torque the cuff sensor
/// between the exoskeleton's load and the subject's forearm measures, noise and quantisation
/// included (the plant's arm load, `load: arm`). Stamped with the state's period.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct InteractionTorque {
    pub header: Header,
    /// τ_int as measured: the torque of the cuff on the arm, N·m.
    pub torque_nm: f64,
}

/// `limbact_interfaces/msg/ArmState` (`arm_state`): the simulated forearm's true signals, for
/// recording and judging the identification (a real rig has none of these).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ArmState {
    pub header: Header,
    /// True joint angle of the arm (= q_load), rad.
    pub position_rad: f64,
    /// q_eq: the equilibrium the voluntary movement drives, rad.
    pub equilibrium_rad: f64,
    /// q̇_eq, rad/s.
    pub equilibrium_velocity_rad_s: f64,
    /// −K·(q − q_eq) − B·(q̇ − q̇_eq), N·m.
    pub intrinsic_torque_nm: f64,
    /// The delayed stretch reflex, N·m.
    pub reflex_torque_nm: f64,
    /// True τ_int, before the sensor, N·m.
    pub interaction_torque_nm: f64,
}

/// `limbact_interfaces/msg/DiagnosticCommand` (`diagnostic_command`): what the diagnostic
/// controller's outer law does in one period: transparent (`tracking` false: the interaction torque
/// to zero; the position fields are NaN) or position tracking of the reference point (`position_*`)
/// with the point τ_lead ahead (`ahead_*`) for the feed-forward. Stamped with the state's period.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticCommand {
    pub header: Header,
    pub tracking: bool,
    pub position_rad: f64,
    pub velocity_rad_s: f64,
    pub acceleration_rad_s2: f64,
    pub ahead_position_rad: f64,
    pub ahead_velocity_rad_s: f64,
    pub ahead_acceleration_rad_s2: f64,
}

/// `limbact_interfaces/msg/DiagnosticControllerState` (`diagnostic_controller/state`): one period
/// of the diagnostic controller's outer law and its torque loop.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticControllerState {
    pub header: Header,
    /// `seha`, `mb` or `mbff`.
    pub family: String,
    /// False: transparent; true: position tracking.
    pub tracking: bool,
    /// The torque reference T_r handed to the family's torque loop, N·m.
    pub torque_reference_nm: f64,
    /// The feed-forward of the exoskeleton's inertia and friction in T_r, N·m.
    pub compensation_nm: f64,
    /// The interaction-torque term of T_r (transparent: −PI on τ_int; tracking: w·τ_int), N·m.
    pub interaction_term_nm: f64,
    /// The PID on the tracking error (0 while transparent), N·m.
    pub feedback_nm: f64,
    /// The filtered load velocity, rad/s.
    pub velocity_estimate_rad_s: f64,
    /// Its filtered difference, rad/s².
    pub acceleration_estimate_rad_s2: f64,
    /// The valve command of the period, V.
    pub valve_command_v: f64,
}

crate::ros_message! {
    ValveCommand => "limbact_interfaces/msg/ValveCommand",
    TorqueReference => "limbact_interfaces/msg/TorqueReference",
    PositionReference => "limbact_interfaces/msg/PositionReference",
    HydraulicState => "limbact_interfaces/msg/HydraulicState",
    TorqueControllerState => "limbact_interfaces/msg/TorqueControllerState",
    PositionControllerState => "limbact_interfaces/msg/PositionControllerState",
    InteractionTorque => "limbact_interfaces/msg/InteractionTorque",
    ArmState => "limbact_interfaces/msg/ArmState",
    DiagnosticCommand => "limbact_interfaces/msg/DiagnosticCommand",
    DiagnosticControllerState => "limbact_interfaces/msg/DiagnosticControllerState",
}
