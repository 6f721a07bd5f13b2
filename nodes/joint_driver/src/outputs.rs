//! One cycle's reading on the state topics of `plant_sim`'s contract: first as the plant's signals
//! ([`TorqueModel::signals`], plain Rust), then as the messages ([`Outputs::publish`]).

use crate::core::Reading;
use crate::error::OrMsg;
use limbact_hydraulics::{Measurement, PlantOutputs};
use limbact_msgs::builtin_interfaces::Time;
use limbact_msgs::limbact_interfaces::HydraulicState;
use limbact_msgs::sensor_msgs::{FluidPressure, JointState};
use limbact_node::convert::{self, JointNames};
use limbact_node::topics;
use limbact_node::TimeMode;
use limbact_ros::RosNode;
use ros2_client::Publisher;

/// How the torques follow from what the bus measures (the `actuator.*`, `spring.*` and
/// `mechanics` parameters).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueModel {
    pub displacement_m3_per_rad: f64,
    pub stiffness_nm_per_rad: f64,
    pub rigid: bool,
}

/// A reading as the plant's signals: what `joint_states` and `hydraulic_state` carry (NaN for
/// what the bus does not measure).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateSignals {
    pub measurement: Measurement,
    pub truth: PlantOutputs,
    pub torque_act_nm: f64,
    pub load_torque_nm: f64,
}

impl TorqueModel {
    /// The signals of reading `r` at `time_s`, with the command `u_v` that went out with it.
    pub fn signals(&self, r: &Reading, u_v: f64, time_s: f64) -> StateSignals {
        // V_r·(p_A − p_B) (eq. 11); the load sees k·(q_act − q_load) (eq. 14), or all of it when rigid
        let torque_act =
            self.displacement_m3_per_rad * (r.chamber_pressure_a_pa - r.chamber_pressure_b_pa);
        let load_torque = if self.rigid {
            torque_act
        } else {
            self.stiffness_nm_per_rad * (r.q_act_rad - r.q_load_rad)
        };
        let spring = if self.rigid { 0.0 } else { load_torque };
        let measurement = Measurement {
            time_s,
            q_act_rad: r.q_act_rad,
            q_load_rad: r.q_load_rad,
            qd_act_rad_s: r.qd_act_rad_s,
            qd_load_rad_s: r.qd_load_rad_s,
            chamber_pressure_a_pa: r.chamber_pressure_a_pa,
            chamber_pressure_b_pa: r.chamber_pressure_b_pa,
            supply_pressure_pa: r.supply_pressure_pa,
            torque_spring_nm: spring,
        };
        let truth = PlantOutputs {
            time_s,
            u_v,
            spool_position_m: r.spool_position_m.unwrap_or(f64::NAN),
            spool_velocity_m_s: f64::NAN,
            valve_flow_a_m3_s: f64::NAN,
            valve_flow_b_m3_s: f64::NAN,
            port_pressure_a_pa: f64::NAN,
            port_pressure_b_pa: f64::NAN,
            chamber_pressure_a_pa: r.chamber_pressure_a_pa,
            chamber_pressure_b_pa: r.chamber_pressure_b_pa,
            supply_pressure_pa: r.supply_pressure_pa,
            q_act_rad: r.q_act_rad,
            qd_act_rad_s: r.qd_act_rad_s,
            q_load_rad: r.q_load_rad,
            qd_load_rad_s: r.qd_load_rad_s,
            torque_act_nm: torque_act,
            torque_spring_nm: spring,
            // what the transducers see: the lower chamber; below 0 gauge it cavitates
            // for certain (the driver does not know the tank line's pressure)
            min_pressure_pa: r.chamber_pressure_a_pa.min(r.chamber_pressure_b_pa),
            cavitation: r.chamber_pressure_a_pa.min(r.chamber_pressure_b_pa) < 0.0,
            actuator_stuck: false,
            load_stuck: false,
        };
        StateSignals {
            measurement,
            truth,
            torque_act_nm: torque_act,
            load_torque_nm: load_torque,
        }
    }
}

/// The state topics.
pub struct Outputs {
    joints: Publisher<JointState>,
    chamber_a: Publisher<FluidPressure>,
    chamber_b: Publisher<FluidPressure>,
    supply: Publisher<FluidPressure>,
    hydraulic: Publisher<HydraulicState>,
}

impl Outputs {
    pub fn advertise(node: &mut RosNode) -> anyhow::Result<Self> {
        let qos = TimeMode::Realtime.stream_publisher_qos();
        Ok(Self {
            joints: node.publisher(topics::JOINT_STATES, qos).or_msg()?,
            chamber_a: node.publisher(topics::CHAMBER_A_PRESSURE, qos).or_msg()?,
            chamber_b: node.publisher(topics::CHAMBER_B_PRESSURE, qos).or_msg()?,
            supply: node.publisher(topics::SUPPLY_PRESSURE, qos).or_msg()?,
            hydraulic: node.publisher(topics::HYDRAULIC_STATE, qos).or_msg()?,
        })
    }

    /// One cycle's signals, stamped `stamp` (a sample DDS does not take is dropped: the next
    /// cycle's follows within a period).
    pub fn publish(&self, s: &StateSignals, names: &JointNames, stamp: Time) {
        let m = &s.measurement;
        let _ = self.chamber_a.publish(convert::fluid_pressure(
            m.chamber_pressure_a_pa,
            0.0,
            "chamber_a",
            stamp,
        ));
        let _ = self.chamber_b.publish(convert::fluid_pressure(
            m.chamber_pressure_b_pa,
            0.0,
            "chamber_b",
            stamp,
        ));
        let _ = self.joints.publish(convert::joint_state(
            m,
            s.torque_act_nm,
            s.load_torque_nm,
            names,
            stamp,
        ));
        let _ = self
            .hydraulic
            .publish(convert::hydraulic_state(&s.truth, stamp));
        let _ = self.supply.publish(convert::fluid_pressure(
            m.supply_pressure_pa,
            0.0,
            "supply",
            stamp,
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reading() -> Reading {
        Reading {
            q_act_rad: 0.11,
            q_load_rad: 0.1,
            qd_act_rad_s: 1.0,
            qd_load_rad_s: 0.5,
            chamber_pressure_a_pa: 3.0e6,
            chamber_pressure_b_pa: 1.0e6,
            supply_pressure_pa: 1.0e7,
            spool_position_m: None,
        }
    }

    #[test]
    fn seha_torques_come_from_the_pressures_and_the_spring() {
        let model = TorqueModel {
            displacement_m3_per_rad: 1.0e-5,
            stiffness_nm_per_rad: 250.0,
            rigid: false,
        };
        let s = model.signals(&reading(), 1.5, 2.0);
        assert!((s.torque_act_nm - 20.0).abs() < 1e-9, "{}", s.torque_act_nm);
        assert!(
            (s.load_torque_nm - 2.5).abs() < 1e-9,
            "{}",
            s.load_torque_nm
        );
        assert_eq!(s.measurement.torque_spring_nm, s.load_torque_nm);
        assert_eq!(s.truth.torque_spring_nm, s.load_torque_nm);
        assert_eq!(
            (s.truth.u_v, s.truth.time_s, s.measurement.time_s),
            (1.5, 2.0, 2.0)
        );
        assert!(s.truth.spool_position_m.is_nan() && s.truth.valve_flow_a_m3_s.is_nan());
        assert_eq!(s.truth.min_pressure_pa, 1.0e6);
        assert!(!s.truth.cavitation);
    }

    #[test]
    fn rigid_mechanics_put_the_actuator_torque_on_the_load_and_no_spring() {
        let model = TorqueModel {
            displacement_m3_per_rad: 1.0e-5,
            stiffness_nm_per_rad: 250.0,
            rigid: true,
        };
        let r = Reading {
            chamber_pressure_b_pa: -1.0e5,
            spool_position_m: Some(1e-4),
            ..reading()
        };
        let s = model.signals(&r, 0.0, 0.0);
        assert_eq!(s.load_torque_nm, s.torque_act_nm);
        assert_eq!(s.measurement.torque_spring_nm, 0.0);
        assert_eq!(s.truth.spool_position_m, 1e-4);
        assert!(
            s.truth.cavitation,
            "below 0 gauge the lower chamber cavitates"
        );
    }
}
