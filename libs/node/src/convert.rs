//! Between the libraries' types and ROS messages. Incoming messages are checked (names, lengths,
//! finite values): a bad one is an error that says what was wrong, never a panic.

use limbact_control::{JointFeedback, LoopState};
use limbact_hydraulics::{Measurement, PlantOutputs};
use limbact_msgs::builtin_interfaces::Time;
use limbact_msgs::limbact_interfaces::{ControllerState, HydraulicState};
use limbact_msgs::sensor_msgs::{FluidPressure, JointState};
use limbact_msgs::std_msgs::Header;

/// Names of the two joints in `joint_states`, [actuator, load].
#[derive(Debug, Clone, PartialEq)]
pub struct JointNames(pub [String; 2]);

impl JointNames {
    pub fn with_prefix(prefix: &str) -> Self {
        Self([
            format!("{prefix}{}", crate::topics::ACTUATOR_JOINT),
            format!("{prefix}{}", crate::topics::LOAD_JOINT),
        ])
    }
}

/// `sensor_msgs/JointState` of the measured joint: positions from the encoders, velocities by
/// difference, efforts [actuator torque V_r·ΔP from the pressure sensors, torque on the load (the
/// spring torque k·(q_act − q_load) for SEHA, V_r·ΔP for rigid mechanics)].
pub fn joint_state(
    m: &Measurement,
    actuator_torque_nm: f64,
    load_torque_nm: f64,
    names: &JointNames,
    stamp: Time,
) -> JointState {
    JointState {
        header: Header::new(stamp, ""),
        name: names.0.to_vec(),
        position: vec![m.q_act_rad, m.q_load_rad],
        velocity: vec![m.qd_act_rad_s, m.qd_load_rad_s],
        effort: vec![actuator_torque_nm, load_torque_nm],
    }
}

pub fn fluid_pressure(
    pressure_pa: f64,
    variance_pa2: f64,
    frame: &str,
    stamp: Time,
) -> FluidPressure {
    FluidPressure {
        header: Header::new(stamp, frame),
        fluid_pressure: pressure_pa,
        variance: variance_pa2,
    }
}

pub fn hydraulic_state(o: &PlantOutputs, stamp: Time) -> HydraulicState {
    HydraulicState {
        header: Header::new(stamp, ""),
        spool_position_m: o.spool_position_m,
        spool_velocity_m_s: o.spool_velocity_m_s,
        valve_flow_a_m3_s: o.valve_flow_a_m3_s,
        valve_flow_b_m3_s: o.valve_flow_b_m3_s,
        valve_port_pressure_a_pa: o.port_pressure_a_pa,
        valve_port_pressure_b_pa: o.port_pressure_b_pa,
        chamber_pressure_a_pa: o.chamber_pressure_a_pa,
        chamber_pressure_b_pa: o.chamber_pressure_b_pa,
        supply_pressure_pa: o.supply_pressure_pa,
        actuator_torque_nm: o.torque_act_nm,
        spring_torque_nm: o.torque_spring_nm,
        valve_command_v: o.u_v,
    }
}

pub fn controller_state(mode: &str, s: &LoopState, stamp: Time) -> ControllerState {
    ControllerState {
        header: Header::new(stamp, ""),
        mode: mode.to_string(),
        reference: s.reference,
        feedback: s.feedback,
        error: s.error,
        p_term: s.p_term,
        i_term: s.i_term,
        d_term: s.d_term,
        feedforward: s.feedforward,
        output: s.output,
        saturated: s.saturated,
    }
}

fn finite(what: &str, v: f64) -> Result<f64, String> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("{what} is {v}"))
    }
}

/// The joint part of the controllers' feedback from a `joint_states` message.
pub fn joint_feedback(js: &JointState, names: &JointNames) -> Result<JointFeedback, String> {
    if js.name.len() != 2
        || js.position.len() != 2
        || js.velocity.len() != 2
        || js.effort.len() != 2
    {
        return Err(format!(
            "joint_states must carry 2 joints with position, velocity and effort; got {} names, {}/{}/{} values",
            js.name.len(),
            js.position.len(),
            js.velocity.len(),
            js.effort.len()
        ));
    }
    if js.name[..] != names.0[..] {
        return Err(format!(
            "joint_states names {:?}, expected {:?}",
            js.name, names.0
        ));
    }
    Ok(JointFeedback {
        q_act_rad: finite("joint_states position[actuator]", js.position[0])?,
        q_load_rad: finite("joint_states position[load]", js.position[1])?,
        qd_act_rad_s: finite("joint_states velocity[actuator]", js.velocity[0])?,
        qd_load_rad_s: finite("joint_states velocity[load]", js.velocity[1])?,
        torque_spring_nm: finite("joint_states effort[load]", js.effort[1])?,
        chamber_pressure_a_pa: 0.0,
        chamber_pressure_b_pa: 0.0,
    })
}

/// A pressure reading, checked.
pub fn pressure_pa(p: &FluidPressure, what: &str) -> Result<f64, String> {
    finite(what, p.fluid_pressure)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_state_round_trip_and_bad_messages() {
        let names = JointNames::with_prefix("elbow_");
        let m = Measurement {
            q_act_rad: 0.1,
            q_load_rad: 0.09,
            qd_act_rad_s: 1.0,
            qd_load_rad_s: 0.5,
            torque_spring_nm: 2.5,
            ..Default::default()
        };
        let js = joint_state(&m, 3.0, 2.5, &names, Time { sec: 1, nanosec: 2 });
        assert_eq!(js.name, ["elbow_actuator", "elbow_load"]);
        let fb = joint_feedback(&js, &names).unwrap();
        assert_eq!(
            (
                fb.q_act_rad,
                fb.q_load_rad,
                fb.qd_act_rad_s,
                fb.torque_spring_nm
            ),
            (0.1, 0.09, 1.0, 2.5)
        );
        let mut bad = js.clone();
        bad.position[1] = f64::NAN;
        assert!(joint_feedback(&bad, &names)
            .unwrap_err()
            .contains("position[load]"));
        let mut bad = js.clone();
        bad.effort.pop();
        assert!(joint_feedback(&bad, &names).is_err());
        assert!(joint_feedback(&js, &JointNames::with_prefix("shoulder_"))
            .unwrap_err()
            .contains("names"));
    }
}
