//! Between the libraries' types and ROS messages. Incoming messages are checked (names, lengths,
//! finite values): a bad one is an error that says what was wrong, never a panic.

use limbact_control::{
    JointFeedback, LoopState, PositionController, PositionMode, TorqueController, TorqueMode,
};
use limbact_hydraulics::{Measurement, PlantOutputs};
use limbact_msgs::builtin_interfaces::Time;
use limbact_msgs::limbact_interfaces::{
    HydraulicState, PositionControllerState, TorqueControllerState,
};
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

/// The plant's true state. The valve law counts Q_B out of line B (eq. 2); the message counts both
/// port flows into their hose, so B changes sign here (and back when `limbact_recording` reads the message).
pub fn hydraulic_state(o: &PlantOutputs, stamp: Time) -> HydraulicState {
    HydraulicState {
        header: Header::new(stamp, ""),
        spool_position_m: o.spool_position_m,
        spool_velocity_m_s: o.spool_velocity_m_s,
        valve_port_flow_a_m3_s: o.valve_flow_a_m3_s,
        valve_port_flow_b_m3_s: -o.valve_flow_b_m3_s,
        valve_port_pressure_a_pa: o.port_pressure_a_pa,
        valve_port_pressure_b_pa: o.port_pressure_b_pa,
        chamber_pressure_a_pa: o.chamber_pressure_a_pa,
        chamber_pressure_b_pa: o.chamber_pressure_b_pa,
        supply_pressure_pa: o.supply_pressure_pa,
        actuator_torque_nm: o.torque_act_nm,
        spring_torque_nm: o.torque_spring_nm,
        valve_command_v: o.u_v,
        min_pressure_pa: o.min_pressure_pa,
        cavitation: o.cavitation,
    }
}

/// The mode names as in the `mode` parameter, and the loop state of the torque controller's safe
/// output: with the controller core.
pub use limbact_cores::controller::{position_mode_name, torque_hold_loop_state, torque_mode_name};

/// V_r of the model the running MB mode inverts, m³/rad.
fn mb_displacement_m3_per_rad(c: &TorqueController) -> f64 {
    let p = c.params();
    match c.mode() {
        TorqueMode::MbFeedforward => p.mb_feedforward.model.displacement_m3_per_rad,
        _ => p.mb.model.displacement_m3_per_rad,
    }
}

/// `torque_controller/state` from the loop state of `c`'s mode (N·m and V for `seha_pi`; Pa and
/// Pa/s for the MB modes, eqs. 17–19): every field in its one unit, NaN where the mode has no
/// such term.
pub fn torque_controller_state(
    c: &TorqueController,
    s: &LoopState,
    stamp: Time,
) -> TorqueControllerState {
    let nan = f64::NAN;
    let common = TorqueControllerState {
        header: Header::new(stamp, ""),
        mode: torque_mode_name(c.mode()).to_string(),
        valve_command_v: s.output,
        saturated: s.saturated,
        saturation_direction: s.saturation_direction,
        ..Default::default()
    };
    match c.mode() {
        TorqueMode::SehaPi => TorqueControllerState {
            torque_reference_nm: s.reference,
            torque_feedback_nm: s.feedback,
            torque_error_nm: s.error,
            pressure_difference_reference_pa: nan,
            pressure_difference_feedback_pa: nan,
            pressure_difference_error_pa: nan,
            p_term_pa_s: nan,
            i_term_pa_s: nan,
            feedforward_pa_s: nan,
            p_term_v: s.p_term,
            i_term_v: s.i_term,
            ..common
        },
        TorqueMode::Mb | TorqueMode::MbFeedforward => {
            let vr = mb_displacement_m3_per_rad(c);
            TorqueControllerState {
                torque_reference_nm: vr * s.reference,
                torque_feedback_nm: vr * s.feedback,
                torque_error_nm: vr * s.error,
                pressure_difference_reference_pa: s.reference,
                pressure_difference_feedback_pa: s.feedback,
                pressure_difference_error_pa: s.error,
                p_term_pa_s: s.p_term,
                i_term_pa_s: s.i_term,
                feedforward_pa_s: s.feedforward,
                p_term_v: nan,
                i_term_v: nan,
                ..common
            }
        }
    }
}

/// `position_controller/state` from the loop state of `c`'s mode (rad in; N·m out in the cascade
/// modes, V out in `seha_pi`): every field in its one unit, NaN where the mode has no such term.
/// The safe-output branch passes a loop state with zero terms and output.
pub fn position_controller_state(
    c: &PositionController,
    s: &LoopState,
    stamp: Time,
) -> PositionControllerState {
    let nan = f64::NAN;
    let common = PositionControllerState {
        header: Header::new(stamp, ""),
        mode: position_mode_name(c.mode()).to_string(),
        position_reference_rad: s.reference,
        position_feedback_rad: s.feedback,
        position_error_rad: s.error,
        saturated: s.saturated,
        ..Default::default()
    };
    match c.mode() {
        PositionMode::SehaPi => PositionControllerState {
            p_term_nm: nan,
            i_term_nm: nan,
            d_term_nm: nan,
            feedforward_nm: nan,
            torque_reference_nm: nan,
            p_term_v: s.p_term,
            i_term_v: s.i_term,
            d_term_v: s.d_term,
            valve_command_v: s.output,
            ..common
        },
        PositionMode::SehaCascade | PositionMode::MbCascade | PositionMode::MbTrajectory => {
            PositionControllerState {
                p_term_nm: s.p_term,
                i_term_nm: s.i_term,
                d_term_nm: s.d_term,
                feedforward_nm: s.feedforward,
                torque_reference_nm: s.output,
                p_term_v: nan,
                i_term_v: nan,
                d_term_v: nan,
                valve_command_v: nan,
                ..common
            }
        }
    }
}

/// A received message the controllers cannot use; each names the topic and field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConvertError {
    #[error("joint_states must carry 2 joints with position, velocity and effort; got {names} names, {positions}/{velocities}/{efforts} values")]
    JointCount {
        names: usize,
        positions: usize,
        velocities: usize,
        efforts: usize,
    },
    #[error("joint_states names {got:?}, expected {expected:?}")]
    JointNames {
        got: Vec<String>,
        expected: Vec<String>,
    },
    #[error("{what} is {value}")]
    NotFinite { what: String, value: f64 },
}

fn finite(what: &str, v: f64) -> Result<f64, ConvertError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ConvertError::NotFinite {
            what: what.to_string(),
            value: v,
        })
    }
}

/// The joint part of the controllers' feedback from a `joint_states` message.
pub fn joint_feedback(js: &JointState, names: &JointNames) -> Result<JointFeedback, ConvertError> {
    if js.name.len() != 2
        || js.position.len() != 2
        || js.velocity.len() != 2
        || js.effort.len() != 2
    {
        return Err(ConvertError::JointCount {
            names: js.name.len(),
            positions: js.position.len(),
            velocities: js.velocity.len(),
            efforts: js.effort.len(),
        });
    }
    if js.name[..] != names.0[..] {
        return Err(ConvertError::JointNames {
            got: js.name.clone(),
            expected: names.0.to_vec(),
        });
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
pub fn pressure_pa(p: &FluidPressure, what: &str) -> Result<f64, ConvertError> {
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
            .to_string()
            .contains("position[load]"));
        let mut bad = js.clone();
        bad.effort.pop();
        assert!(joint_feedback(&bad, &names).is_err());
        assert!(joint_feedback(&js, &JointNames::with_prefix("shoulder_"))
            .unwrap_err()
            .to_string()
            .contains("names"));
    }

    #[test]
    fn hydraulic_state_counts_both_port_flows_into_their_hose_and_carries_cavitation() {
        // the valve law: Q_A into line A, Q_B out of line B (eqs. 1–2); open towards A gives both
        // positive, i.e. oil into hose A and out of hose B
        let o = PlantOutputs {
            valve_flow_a_m3_s: 2.0e-5,
            valve_flow_b_m3_s: 1.5e-5,
            min_pressure_pa: -3.0e4,
            cavitation: true,
            ..Default::default()
        };
        let h = hydraulic_state(&o, Time::default());
        assert_eq!(h.valve_port_flow_a_m3_s, 2.0e-5);
        assert_eq!(
            h.valve_port_flow_b_m3_s, -1.5e-5,
            "out of hose B is negative"
        );
        assert_eq!((h.min_pressure_pa, h.cavitation), (-3.0e4, true));
    }

    fn torque_controller(mode: TorqueMode) -> TorqueController {
        TorqueController::new(limbact_control::TorqueControllerParams {
            mode,
            ..Default::default()
        })
        .unwrap()
    }

    fn feedback() -> JointFeedback {
        JointFeedback {
            torque_spring_nm: 4.0,
            chamber_pressure_a_pa: 30.0e5,
            chamber_pressure_b_pa: 10.0e5,
            ..Default::default()
        }
    }

    /// Issue 12: the same stream must carry the same unit in every mode and in the hold branch.
    #[test]
    fn torque_state_fields_keep_their_unit_in_every_mode_and_while_holding() {
        let fb = feedback();
        for mode in [
            TorqueMode::SehaPi,
            TorqueMode::Mb,
            TorqueMode::MbFeedforward,
        ] {
            let mut c = torque_controller(mode);
            let vr = mb_displacement_m3_per_rad(&c);
            let dp = fb.chamber_pressure_a_pa - fb.chamber_pressure_b_pa;
            let held = torque_controller_state(
                &c,
                &torque_hold_loop_state(&c, 10.0, &fb),
                Time::default(),
            );
            let (_, s) = c.update(10.0, 0.0, &fb);
            let running = torque_controller_state(&c, &s, Time::default());
            for m in [&held, &running] {
                assert_eq!(m.mode, torque_mode_name(mode));
                let expected_feedback = match mode {
                    TorqueMode::SehaPi => fb.torque_spring_nm,
                    _ => vr * dp,
                };
                assert!(
                    (m.torque_feedback_nm - expected_feedback).abs() < 1e-9,
                    "{m:?}"
                );
                assert!(
                    (m.torque_error_nm - (m.torque_reference_nm - m.torque_feedback_nm)).abs()
                        < 1e-9
                );
                match mode {
                    TorqueMode::SehaPi => {
                        assert_eq!(m.torque_reference_nm, 10.0);
                        assert!(
                            m.pressure_difference_reference_pa.is_nan() && m.p_term_pa_s.is_nan()
                        );
                        assert!(m.p_term_v.is_finite() && m.i_term_v.is_finite());
                    }
                    _ => {
                        assert!((m.torque_reference_nm - 10.0).abs() < 1e-9, "{m:?}");
                        assert!((m.pressure_difference_reference_pa - 10.0 / vr).abs() < 1e-6);
                        assert_eq!(m.pressure_difference_feedback_pa, dp);
                        assert!(m.p_term_pa_s.is_finite() && m.p_term_v.is_nan());
                    }
                }
            }
            assert_eq!((held.valve_command_v, held.saturated), (0.0, false));
        }
    }

    #[test]
    fn position_state_names_the_unit_of_what_the_mode_sends() {
        let fb = JointFeedback {
            q_load_rad: 0.01,
            ..Default::default()
        };
        for mode in [
            PositionMode::SehaPi,
            PositionMode::SehaCascade,
            PositionMode::MbCascade,
            PositionMode::MbTrajectory,
        ] {
            let mut c = PositionController::new(limbact_control::PositionControllerParams {
                mode,
                ..Default::default()
            })
            .unwrap();
            let (_, s) = c.update(0.05, &fb);
            let m = position_controller_state(&c, &s, Time::default());
            assert_eq!(m.mode, position_mode_name(mode));
            assert_eq!(m.position_feedback_rad, 0.01);
            if mode == PositionMode::SehaPi {
                assert_eq!(m.valve_command_v, s.output);
                assert!(m.torque_reference_nm.is_nan() && m.p_term_nm.is_nan());
            } else {
                assert_eq!(m.torque_reference_nm, s.output);
                assert!(m.valve_command_v.is_nan() && m.p_term_v.is_nan());
            }
        }
    }
}
